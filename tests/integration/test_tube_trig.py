"""Extension tube with a TRIGONOMETRIC disturbance matrix: the gain is proved for the true Bw.

The pendulum of ``examples/systems/pendulum_true.yaml`` (true ``sin``, fit of
degree 8) with ``Bw = (0, cos theta)`` fitted at degree 4 on the box. The
certificate proves ``beta_fit`` for the fit by SOS and derives the true gain
``(sqrt(beta_fit) + ||e||_F / sqrt(alpha1))^2`` from the rigorous remainder
``|cos - p| <= e``; the verifier re-derives ``e`` from the stored tree with
its own ball arithmetic and the gain exactly. Known answers: the certified
gain is an upper bound of the dense-sampled supremum of ``Bw' M Bw`` for the
TRUE Bw and within 10% of it (measured 1.078; the fit's own gain 1.001), and
tampering with e, the fit, the norm or beta makes the verifier refuse.
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction

import numpy as np
import pytest

from sosccm.ccm import synthesize
from sosccm.certificate import save_certificate
from sosccm.certificate.model import hash_document
from sosccm.cli import main
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.runtime import CCMController, Reference
from sosccm.runtime.tube import simulate_in_tube
from sosccm.systemfile import parse_system_dict
from sosccm.verify import check

PENDULUM = {
    "name": "pendulum_tube",
    "states": ["theta", "omega"],
    "inputs": ["u"],
    "parameters": {"g": 9.81, "b": 0.1},
    "fit_degree": 8,
    "disturbance_fit_degree": 4,
    "dynamics": {"theta": "omega", "omega": "g*sin(theta) - b*omega"},
    "input_matrix": [[0], [1]],
    "disturbance_matrix": [[0], ["cos(theta)"]],
    "domain": {"box": {"theta": [-2.5, 2.5], "omega": [-3, 3]}},
    "metric": {"degree": 2, "rho_degree": 2, "lambda": 0.5, "extensions": {"tube": {}}},
    "solver": {"name": "clarabel", "max_iter": 500},
}


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    spec = parse_system_dict(PENDULUM)
    system = spec.to_system()
    result = synthesize(system, spec.to_options())
    assert result.verified, result.message
    out = tmp_path_factory.mktemp("pendulum_tube")
    report = check(result.certificate)
    module = load_metric_module(write_metric_module(result.certificate, out, report))
    save_certificate(result.certificate, out / "pendulum_tube.cert.json")
    return system, result, report, module, out


def _grid(module, points: int) -> np.ndarray:
    lo, hi = np.asarray(module.DOMAIN_BOX, float)
    axes = [np.linspace(lo[i], hi[i], points) for i in range(lo.size)]
    return np.stack(np.meshgrid(*axes), -1).reshape(-1, lo.size)


def test_fit_and_remainder(pendulum):
    system, result, _, _, _ = pendulum
    model = system.Bw_model
    assert model.degree == 4 and model.bounds[0][0] == 0  # the 0 entry is exact
    e = model.bounds[1][0]
    theta = np.linspace(-2.5, 2.5, 20001)
    points = np.stack([theta, 0 * theta], 1)
    fit = np.asarray(system.Bw.entries[1, 0].evaluate(points)).reshape(-1)
    sampled = np.abs(np.cos(theta) - fit).max()
    # Rigorous and not loose: the stored bound is the enclosure * 1.125, rounded up.
    assert sampled <= float(e) <= 1.2 * sampled
    fields = result.certificate.extensions["tube"]["disturbance_fit"]
    assert fields["bounds"] == model.bounds and fields["fit_degree"] == 4
    assert fields["norm"] ** 2 >= e**2


def test_true_gain_is_proved_and_tight(pendulum):
    _, result, report, module, _ = pendulum
    names = {c.name: c for c in report.checks}
    for name in ("tube.Bw_remainder", "tube.Bw_norm", "tube.true_gain"):
        assert names[name].ok, names[name].message
    fields = result.certificate.extensions["tube"]
    fit = fields["disturbance_fit"]
    alpha1 = result.certificate.alpha1
    derived = (np.sqrt(float(fit["beta_fit"])) + float(fit["norm"]) / np.sqrt(float(alpha1))) ** 2
    assert float(fields["beta"]) >= derived
    assert float(fields["beta"]) == pytest.approx(derived, rel=1e-6)
    # The module's Bw is the TRUE one; the sampled supremum of Bw' M Bw for it.
    x = _grid(module, 401)
    Bw = module.Bw(x)
    assert np.allclose(Bw[:, 1, 0], np.cos(x[:, 0]))
    M = np.linalg.inv(module.W(x))
    sampled = np.linalg.eigvalsh(np.swapaxes(Bw, 1, 2) @ M @ Bw).max()
    ratio = module.W_BW_GAIN / sampled
    assert 1.0 <= ratio <= 1.10, ratio  # measured 1.078
    assert float(fit["beta_fit"]) / sampled < 1.01  # the fit's own gain: measured 1.001


def _tampered(result, edit) -> dict:
    doc = copy.deepcopy(result.certificate.to_dict())
    edit(doc["extensions"]["tube"])
    doc.pop("sha256")
    doc["sha256"] = hash_document(doc)  # re-sealed: only the mathematics can refuse it
    return doc


def _failed(doc) -> set[str]:
    report = check(doc)
    assert not report.proved
    return {c.name for c in report.checks if not c.ok}


def test_tampering_is_refused(pendulum):
    _, result, _, _, _ = pendulum
    fit = result.certificate.extensions["tube"]["disturbance_fit"]
    beta_fit = fit["beta_fit"]

    def bounds(t):
        t["disturbance_fit"]["bounds"][1][0] = str(fit["bounds"][1][0] / 4)

    def norm(t):
        t["disturbance_fit"]["norm"] = str(fit["norm"] / 2)

    def beta(t):  # the fit's gain is not the true one
        t["beta"] = str(beta_fit)

    def gain(t):  # beta_fit larger than the SOS proved: the derived beta no longer holds
        t["disturbance_fit"]["beta_fit"] = str(
            Fraction(result.certificate.extensions["tube"]["beta"])
        )

    def tree(t):  # cos -> sin in the true Bw: the fit no longer approximates it
        t["disturbance_fit"]["true_Bw"][1]["op"] = "sin"

    assert "tube.Bw_remainder" in _failed(_tampered(result, bounds))
    assert "tube.Bw_norm" in _failed(_tampered(result, norm))
    assert "tube.true_gain" in _failed(_tampered(result, beta))
    assert "tube.true_gain" in _failed(_tampered(result, gain))
    assert "tube.Bw_remainder" in _failed(_tampered(result, tree))


def test_tampered_fit_coefficient_is_refused(pendulum):
    _, result, _, _, _ = pendulum
    doc = copy.deepcopy(result.certificate.to_dict())
    entry = doc["system"]["Bw"][1][0]
    # 1 -> 1.1: now |cos - p| = 0.1 > e at theta = 0 (a change within e only breaks the identity)
    entry["coefficients"][0] = str(Fraction(entry["coefficients"][0]) * Fraction(11, 10))
    doc.pop("sha256")
    doc["sha256"] = hash_document(doc)
    assert "tube.Bw_remainder" in _failed(doc)


def test_cli_verify_and_adversarial_run_inside_the_tube(pendulum, tmp_path, capsys):
    _, result, _, module, out = pendulum
    assert main(["verify", str(out / "pendulum_tube.cert.json")]) == 0
    doc = _tampered(result, lambda t: t.__setitem__("beta", str(t["disturbance_fit"]["beta_fit"])))
    path = tmp_path / "tampered.cert.json"
    path.write_text(json.dumps(doc))
    assert main(["verify", str(path)]) == 1
    capsys.readouterr()
    # The plant runs the TRUE Bw (module.Bw); the error stays in the certified tube
    # (measured with min_norm: d 0.58 of d_bar, greedy push).
    dt, w = 0.002, 0.3
    tp = np.arange(0.0, 6.0 + dt / 2, dt)
    ref = Reference(tp, np.zeros((tp.size, 2)), np.zeros((tp.size, 1)))
    run = simulate_in_tube(
        module, CCMController(module, mode="min_norm"), ref, np.zeros(2), tp, w,
        substeps=2, hold_margin=2 * module.LAMBDA * dt,
    )  # fmt: skip
    assert run.inside
    d_bar = np.sqrt(module.W_BW_GAIN) * w / module.LAMBDA
    assert 0.5 < run.distance.max() / d_bar <= 1.0
    assert run.control_deviation.max() <= module.control_bound(w)


def test_non_polynomial_bw_needs_a_box(tmp_path, capsys):
    data = copy.deepcopy(PENDULUM)
    data["dynamics"] = {"theta": "omega", "omega": "-theta - omega"}
    data["domain"] = {"ball": {"center": [0, 0], "radius": 2}}
    path = tmp_path / "ball.yaml"
    path.write_text(json.dumps(data))
    assert main(["synth", str(path), "-o", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "disturbance_matrix[1][0] uses cos" in err and "domain.box" in err
    assert not (tmp_path / "out").exists()
