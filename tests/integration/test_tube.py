"""Extension tube: certified disturbance gain and control bound, proved and not vacuous.

Known answers: on the small cubic system the metric found is W = I (alpha1 = 1,
alpha2 = 1 + 8e-6), so ``Bw' M Bw = 1`` for Bw = (0, 1)' and the certified
beta must be 1 to within the re-solve's slack; every certified constant is
compared with a dense-sampling supremum of the same metric (it must be an
upper bound, and within 10%). Tampering with beta or kappa (hash re-sealed,
so only the mathematics can catch it) makes ``sosccm verify`` exit 1.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from sosccm import Box
from sosccm.ccm import System, synthesize
from sosccm.certificate import save_certificate
from sosccm.certificate.model import hash_document
from sosccm.cli import main
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.errors import OptionError
from sosccm.runtime import CCMController, Reference
from sosccm.runtime.tube import simulate_in_tube
from sosccm.systemfile import load_system_file
from sosccm.verify import check

X1, X2 = sp.symbols("x1 x2")
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "systems" / "tube_mpc.yaml"


def _small(Bw=((0,), (1,))) -> System:
    return System(
        [X1, X2], ["u"], [-X1 + X2, -(X1**3) - X2], [[0], [1]], Bw=[list(r) for r in Bw],
        domain=Box([X1, X2], [-1, -1], [1, 1]), name="small",
    )  # fmt: skip


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    result = synthesize(_small(), degree=2, extensions={"tube": {}})
    assert result.verified, result.message
    out = tmp_path_factory.mktemp("small")
    module = load_metric_module(
        write_metric_module(result.certificate, out, check(result.certificate))
    )
    return result, module, out


def sampled_constants(module, points: int) -> dict:
    """Dense-grid suprema of Bw' M Bw, rho^2 B' M B, W_ii and eig W for the module's metric."""
    lo, hi = np.asarray(module.DOMAIN_BOX, float)
    axes = [np.linspace(lo[i], hi[i], points) for i in range(lo.size)]
    x = np.stack(np.meshgrid(*axes), -1).reshape(-1, lo.size)
    W = module.W(x)
    M = np.linalg.inv(W)
    Bw, B = module.Bw(x), module.B(x)
    rho = np.asarray(module.rho(x)).reshape(-1)
    gain = np.linalg.eigvalsh(np.swapaxes(Bw, 1, 2) @ M @ Bw).max()
    control = (rho**2 * np.linalg.eigvalsh(np.swapaxes(B, 1, 2) @ M @ B).max(axis=1)).max()
    diag = W[:, np.arange(lo.size), np.arange(lo.size)].max(axis=0)
    return {"beta": gain, "kappa": control, "diag": diag, "alpha2": np.linalg.eigvalsh(W).max()}


def _assert_tight(module, sampled) -> None:
    ratios = [
        module.W_BW_GAIN / sampled["beta"],
        module.CONTROL_GAIN / sampled["kappa"],
        *(np.asarray(module.W_DIAGONAL_BOUNDS) / sampled["diag"]),
    ]
    # Sound (an upper bound of every sample) and useful (within 10%).
    assert all(1.0 <= r <= 1.10 for r in ratios), ratios


def test_small_system_constants_are_proved_and_tight(small):
    result, module, _ = small
    fields = result.certificate.extensions["tube"]
    assert float(fields["beta"]) == pytest.approx(1.0, rel=2e-3)  # W = I, |Bw| = 1
    assert fields["disturbances"] == 1
    names = {c.name for c in result.verification.constraints}
    assert {"tube_disturbance", "tube_control", "tube_state_0", "tube_state_1"} <= names
    assert all(c.proved for c in result.verification.constraints)
    _assert_tight(module, sampled_constants(module, 201))


def test_module_exports_the_tube(small):
    result, module, _ = small
    fields = result.certificate.extensions["tube"]
    assert module.W_BW_GAIN >= fields["beta"] and module.CONTROL_GAIN >= fields["kappa"]
    w = 0.3
    d_bar = np.sqrt(module.W_BW_GAIN) * w / module.LAMBDA
    assert module.tube_radius(w) == pytest.approx(np.sqrt(module.ALPHA2) * d_bar, rel=1e-9)
    assert module.tube_radius(w) >= np.sqrt(module.ALPHA2) * d_bar
    assert module.control_bound(w) == pytest.approx(0.5 * np.sqrt(module.CONTROL_GAIN) * d_bar)
    radii = module.state_tube_radii(w)
    assert radii == pytest.approx(np.sqrt(module.W_DIAGONAL_BOUNDS) * d_bar)
    t = np.array([0.0, 1.0, 50.0])
    assert module.riemannian_bound(t, 0.2, w) == pytest.approx(
        0.2 * np.exp(-module.LAMBDA * t) + d_bar * (1 - np.exp(-module.LAMBDA * t))
    )
    for name in ("W_BW_GAIN", "CONTROL_GAIN", "tube_radius", "control_bound"):
        assert name in module.__all__


def _tampered(out: Path, key: str, factor: float) -> Path:
    doc = json.loads(next(out.glob("*.cert.json")).read_text())
    value = float(doc["extensions"]["tube"][key]) * factor
    doc["extensions"]["tube"][key] = repr(value)
    doc.pop("sha256")
    doc["sha256"] = hash_document(doc)  # re-sealed: only the proof can refuse it
    path = out / f"tampered_{key}.cert.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("key", ["beta", "kappa"])
def test_tampered_constant_is_not_proved(small, key, capsys):
    result, _, out = small
    save_certificate(result.certificate, out / "small.cert.json")
    assert main(["verify", str(out / "small.cert.json")]) == 0
    assert main(["verify", str(_tampered(out, key, 0.5))]) == 1
    assert "NOT PROVED" in capsys.readouterr().out


def test_tampered_state_bound_is_not_proved(small):
    result, _, out = small
    doc = result.certificate.to_dict()
    doc["extensions"]["tube"]["state_bounds"][1] = "0.5"
    doc.pop("sha256")
    doc["sha256"] = hash_document(doc)
    report = check(doc)
    assert not report.proved
    failed = [c.name for c in report.constraints if not c.proved]
    assert failed == ["tube_state_1"]


def test_adversarial_disturbance_fills_the_tube(small):
    _, module, _ = small
    dt, w = 0.002, 0.3
    tp = np.arange(0.0, 5.0 + dt / 2, dt)
    ref = Reference(tp, np.zeros((tp.size, 2)), np.zeros((tp.size, 1)))
    check_ = simulate_in_tube(
        module, CCMController(module, mode="geodesic"), ref, np.zeros(2), tp, w,
        kind="adversarial", substeps=2,
    )  # fmt: skip
    assert check_.inside
    # Not vacuous: the Riemannian distance reaches the bound, the Euclidean
    # error more than half of the certified radius (measured 0.999 and 0.637).
    assert check_.fraction > 0.95
    assert 0.5 < check_.error_fraction <= 1.0
    assert check_.control_deviation.max() <= module.control_bound(w)
    random = simulate_in_tube(
        module, CCMController(module, mode="geodesic"), ref, np.zeros(2), tp, w, kind="random"
    )
    assert random.inside and random.fraction < check_.fraction


def test_options_are_checked():
    no_bw = System(
        [X1, X2], ["u"], [-X1 + X2, -X2], [[0], [1]], domain=Box([X1, X2], [-1, -1], [1, 1])
    )
    with pytest.raises(OptionError, match="disturbance matrix"):
        synthesize(no_bw, degree=2, extensions={"tube": {}})
    with pytest.raises(OptionError, match="extensions.tube.size"):
        synthesize(_small(), degree=2, extensions={"tube": {"size": 1}})
    with pytest.raises(OptionError, match="needs extension tube"):
        synthesize(_small(), degree=2, objective="tube")
    with pytest.raises(OptionError, match="only used with objective tube"):
        synthesize(_small(), degree=2, extensions={"tube": {"control_weight": 1e-3}})


def test_objective_tube_minimises_beta_at_fixed_alpha2():
    result = synthesize(_small(), degree=2, objective="tube", extensions={"tube": {}})
    assert result.verified, result.message
    assert result.optimum["quantity"] == "beta"
    cert = result.certificate
    assert float(cert.alpha2) == pytest.approx(100.0)  # DEFAULT_CONDITION_CAP * alpha1
    # The tube radius sqrt(alpha2 beta) / lambda is scale-invariant: no worse
    # than the condition objective's W = I (radius 1 / lambda per unit w).
    radius = np.sqrt(float(cert.alpha2) * float(cert.extensions["tube"]["beta"])) / float(cert.lam)
    assert radius <= 1.01 / float(cert.lam)


@pytest.mark.slow
def test_tube_mpc_example(tmp_path):
    # RobustMP TubeMPC with Bw = B: proved; certified constants within 0.2% of
    # the sampled suprema (measured 1.001 each).
    spec = load_system_file(EXAMPLE)
    result = synthesize(spec.to_system(), spec.to_options())
    assert result.verified, result.message
    module = load_metric_module(
        write_metric_module(result.certificate, tmp_path, check(result.certificate))
    )
    sampled = sampled_constants(module, 301)
    _assert_tight(module, sampled)
    assert module.W_BW_GAIN / sampled["beta"] < 1.002
    dt, w = 0.002, 1.0
    tp = np.arange(0.0, 3.0 + dt / 2, dt)
    ref = Reference(tp, np.zeros((tp.size, 2)), np.zeros((tp.size, 1)))
    check_ = simulate_in_tube(
        module, CCMController(module, mode="geodesic"), ref, np.zeros(2), tp, w,
        substeps=2, hold_margin=2 * module.LAMBDA * dt,
    )  # fmt: skip
    # Inside the tube, but the matched disturbance meets a high-gain loop
    # (rho up to 4e2): the Euclidean error uses 0.17 of the radius.
    assert check_.inside
    assert 0.1 < check_.error_fraction < 0.5
    # The min-norm law enforces only dE/dt <= -2 lambda E, the tube's premise,
    # with the least feedback: the same tube holds and the adversary fills it
    # (measured: greedy push 0.451 of the radius, d 0.570 of d_bar; switching
    # push 0.575 and 0.734). Its feedback stays below the rho-law's bound.
    d_bar = np.sqrt(module.W_BW_GAIN) * w / module.LAMBDA
    runs = {
        kind: simulate_in_tube(
            module,
            CCMController(module, mode="min_norm"),
            ref,
            np.zeros(2),
            tp,
            w,
            kind=kind,
            substeps=2,
            hold_margin=2 * module.LAMBDA * dt,
        )  # fmt: skip
        for kind in ("adversarial", "switching")
    }
    assert all(run.inside for run in runs.values())
    assert 0.40 < runs["adversarial"].error_fraction < 0.5
    assert runs["adversarial"].distance.max() / d_bar > 0.5
    assert 0.5 < runs["switching"].error_fraction <= 1.0
    assert runs["switching"].distance.max() / d_bar > 0.7
    assert max(r.control_deviation.max() for r in runs.values()) <= module.control_bound(w)
    with pytest.raises(ValueError, match="covers the modes geodesic, min_norm"):
        simulate_in_tube(module, CCMController(module, mode="line"), ref, np.zeros(2), tp, w)
    slow = CCMController(module, mode="min_norm", rate=0.5 * module.LAMBDA)
    with pytest.raises(ValueError, match="certified for the decrease at LAMBDA"):
        simulate_in_tube(module, slow, ref, np.zeros(2), tp, w)


def test_cli_simulate_with_disturbance_bound(small, capsys):
    _, module, out = small
    path = next(out.glob("*_metric.py"))
    args = ["simulate", str(path), "--disturbance-bound", "0.3", "--horizon", "2", "--dt", "0.004"]
    assert main([*args, "--json", "-o", str(out / "tube.png")]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert [r["kind"] for r in summary["runs"]] == ["adversarial", "random"]
    assert all(r["inside"] for r in summary["runs"])
    assert summary["tube_radius"] == pytest.approx(module.tube_radius(0.3))
    assert (out / "tube.png").stat().st_size > 0
    # min_norm enforces the geodesic energy decrease the tube needs; line does not.
    assert main([*args, "--mode", "min_norm", "--disturbance", "all", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mode"] == "min_norm"
    assert [r["kind"] for r in summary["runs"]] == ["adversarial", "random", "switching"]
    assert all(r["inside"] for r in summary["runs"])
    assert main([*args, "--mode", "line"]) == 2


@pytest.mark.slow
def test_tube_line_search_keeps_the_smallest_verified_tube():
    from sosccm.ccm.objectives.tube import tube_line_search, tube_radius_per_unit

    best = tube_line_search(_small(), degree=2, lower=0.3, upper=0.6, steps=2, refine=1)
    assert best.verified, best.message
    tried = best.search["tube_line_search"]
    assert len(tried) == 4  # two grid rates and the golden section's two interior rates
    radii = [t["radius_per_unit_w"] for t in tried]
    assert tube_radius_per_unit(best) == pytest.approx(min(radii))
    # W = I stays feasible at these rates: the radius sqrt(alpha2 beta) / lambda = 1 / lambda.
    assert float(best.certificate.lam) == pytest.approx(0.6)
    assert radii[0] == pytest.approx(1.0 / 0.3, rel=2e-3)


def test_lambda_search_from_the_options():
    # The line search as an option (metric.extensions.tube.lambda_search in files).
    search = {"lower": 0.3, "upper": 0.6, "steps": 2, "refine": 0}
    best = synthesize(
        _small(), degree=2, objective="tube", extensions={"tube": {"lambda_search": search}}
    )
    assert best.verified, best.message
    assert [t["lambda"] for t in best.search["tube_line_search"]] == [0.3, 0.6]
    assert float(best.certificate.lam) == pytest.approx(0.6)
    bad = {"lambda_search": {"lower": 0.9, "upper": 0.6}}
    with pytest.raises(OptionError, match="lower < upper"):
        synthesize(_small(), degree=2, objective="tube", extensions={"tube": bad})
    with pytest.raises(OptionError, match="only used with objective tube"):
        synthesize(_small(), degree=2, extensions={"tube": {"lambda_search": search}})
