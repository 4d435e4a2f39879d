"""Extension tube on a B-perp metric: the disturbance tube without a control bound.

Form ``bperp`` has no multiplier rho, so the certificate proves the
disturbance gain ``beta`` and the W-diagonal bounds ``s_i`` (hence the tube,
for the min-norm law, which enforces ``dE/dt <= -2 lambda E``) and claims no
``kappa``. Known answer: on ``x1' = -x1 + x2, x2' = -x1^3 - x2`` with ``B =
e2`` the B-perp condition for ``W = I`` is ``2 (lambda - 1) < 0``, and the
metric found is ``W = I`` to 1e-5, so ``Bw' M Bw = 1`` for ``Bw = e2``: the
certified beta is 1 within the re-solve's slack. A bperp certificate that
claims a kappa, or a smaller beta, is refused (exit 1).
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
from sosccm.tube_report import run_tube_checks, tube_lines
from sosccm.verify import check

X1, X2 = sp.symbols("x1 x2")


def _small() -> System:
    return System(
        [X1, X2], ["u"], [-X1 + X2, -(X1**3) - X2], [[0], [1]], Bw=[[0], [1]],
        domain=Box([X1, X2], [-1, -1], [1, 1]), name="small_bperp",
    )  # fmt: skip


@pytest.fixture(scope="module")
def bperp(tmp_path_factory):
    result = synthesize(_small(), degree=2, form="bperp", extensions={"tube": {}})
    assert result.verified, result.message
    out = tmp_path_factory.mktemp("small_bperp")
    module = load_metric_module(
        write_metric_module(result.certificate, out, check(result.certificate))
    )
    save_certificate(result.certificate, out / "small_bperp.cert.json")
    return result, module, out


def test_bperp_tube_is_proved_without_kappa(bperp):
    result, module, _ = bperp
    fields = result.certificate.extensions["tube"]
    assert result.certificate.form == "bperp"
    assert "kappa" not in fields
    assert float(fields["beta"]) == pytest.approx(1.0, rel=2e-3)  # W = I, |Bw| = 1
    names = {c.name for c in result.verification.constraints}
    assert {"tube_disturbance", "tube_state_0", "tube_state_1"} <= names
    assert "tube_control" not in names
    assert all(c.proved for c in result.verification.constraints)
    # The module exports the tube and no control bound (none is claimed).
    assert not hasattr(module, "CONTROL_GAIN") and not hasattr(module, "control_bound")
    assert "control_bound" not in module.__all__ and "tube_radius" in module.__all__
    d_bar = np.sqrt(module.W_BW_GAIN) * 0.3 / module.LAMBDA
    assert module.tube_radius(0.3) == pytest.approx(np.sqrt(module.ALPHA2) * d_bar, rel=1e-9)
    assert "no control bound" in module.__doc__
    # Sampled supremum of Bw' M Bw on a 201 x 201 grid: certified within 0.2%.
    axis = np.linspace(-1.0, 1.0, 201)
    x = np.stack(np.meshgrid(axis, axis), -1).reshape(-1, 2)
    Bw = module.Bw(x)
    sampled = np.linalg.eigvalsh(np.swapaxes(Bw, 1, 2) @ np.linalg.inv(module.W(x)) @ Bw).max()
    assert 1.0 <= module.W_BW_GAIN / sampled < 1.002


def test_min_norm_adversary_stays_inside_the_bperp_tube(bperp):
    _, module, _ = bperp
    dt, w = 0.002, 0.3
    tp = np.arange(0.0, 5.0 + dt / 2, dt)
    ref = Reference(tp, np.zeros((tp.size, 2)), np.zeros((tp.size, 1)))
    run = simulate_in_tube(
        module, CCMController(module, mode="min_norm"), ref, np.zeros(2), tp, w,
        kind="adversarial", substeps=2,
    )  # fmt: skip
    assert run.control_bound is None  # no kappa: the feedback is not bounded by the certificate
    assert run.inside
    # Not vacuous: the greedy push uses more than half of the radius.
    assert 0.5 < run.error_fraction <= 1.0
    lines = "\n".join(tube_lines(module, [run], None))
    assert "no control bound" in lines and "CONTROL_GAIN" not in lines


def _resealed(doc: dict, out: Path, name: str) -> Path:
    doc.pop("sha256")
    doc["sha256"] = hash_document(doc)  # re-sealed: only the proof can refuse it
    path = out / f"{name}.cert.json"
    path.write_text(json.dumps(doc))
    return path


def test_bperp_certificate_claiming_kappa_or_smaller_beta_is_refused(bperp, capsys):
    result, _, out = bperp
    assert main(["verify", str(out / "small_bperp.cert.json")]) == 0
    doc = json.loads((out / "small_bperp.cert.json").read_text())
    doc["extensions"]["tube"]["kappa"] = "1"
    assert main(["verify", str(_resealed(doc, out, "kappa"))]) == 1
    assert "has no rho" in capsys.readouterr().out
    doc = json.loads((out / "small_bperp.cert.json").read_text())
    doc["extensions"]["tube"]["beta"] = repr(0.5 * float(doc["extensions"]["tube"]["beta"]))
    assert main(["verify", str(_resealed(doc, out, "beta"))]) == 1
    assert "NOT PROVED" in capsys.readouterr().out


def test_cli_simulate_bperp_tube(bperp, capsys):
    _, _, out = bperp
    path = next(out.glob("*_metric.py"))
    args = ["simulate", str(path), "--disturbance-bound", "0.3", "--horizon", "2"]
    # No --mode: a B-perp module's only tube mode, min_norm, is the default.
    assert main([*args, "--dt", "0.004", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mode"] == "min_norm" and summary["control_bound"] is None
    assert all(r["inside"] for r in summary["runs"])


def test_report_section_runs_min_norm(bperp):
    # The synthesis report's tube section (run_tube_checks, default mode).
    _, module, _ = bperp
    checks, failures = run_tube_checks(module, 0.3, horizon=2.0, dt=0.004)
    assert not failures and [c.kind for c in checks] == ["adversarial", "random"]
    assert all(c.inside and c.control_bound is None for c in checks)


def test_control_weight_needs_rho():
    with pytest.raises(OptionError, match="no rho"):
        synthesize(
            _small(), degree=2, form="bperp", objective="tube",
            extensions={"tube": {"control_weight": 1e-3}},
        )  # fmt: skip
