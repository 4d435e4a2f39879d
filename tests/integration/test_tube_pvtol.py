"""The PVTOL tube of RobustMP, proved for the TRUE model and the TRUE body-axis Bw (slow).

``examples/systems/pvtol_tube.yaml``: PVTOL with the true sin and cos (B-perp
metric W(phi, vx) of degree 4, lambda 0.6, condition 250) and ``Bw = (0, 0,
0, cos phi, -sin phi, 0)``, fitted at degree 4 with rigorous remainders. The
certificate proves beta (derived for the true Bw) and the W-diagonal bounds,
and claims no control bound (form bperp has no rho). Known answers: the
certified beta is an upper bound of the dense-sampled supremum of
``Bw' M Bw`` for the true Bw over the (phi, vx) box (W depends on those only,
Bw on phi) and within 10% of it (measured 1.0051), every s_i within 0.2%
(measured at most 1.0010); the min-norm law with the true plant under the
greedy adversary stays inside the tube (measured d / d_bar 0.26).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sosccm.ccm import synthesize
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.runtime import CCMController, Reference
from sosccm.runtime.tube import simulate_in_tube
from sosccm.systemfile import load_system_file
from sosccm.tube_report import default_disturbance_bound, hold_margin
from sosccm.verify import check

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "systems" / "pvtol_tube.yaml"


def sampled_suprema(module, points: int) -> tuple[float, np.ndarray]:
    """Grid suprema over (phi, vx) of the true ``Bw' M Bw`` and of ``W_ii`` (other states 0)."""
    lo, hi = np.asarray(module.DOMAIN_BOX, float)
    phi, vx = np.meshgrid(np.linspace(lo[2], hi[2], points), np.linspace(lo[3], hi[3], points))
    x = np.zeros((phi.size, 6))
    x[:, 2], x[:, 3] = phi.ravel(), vx.ravel()
    W, Bw = module.W(x), module.Bw(x)
    gain = np.linalg.eigvalsh(np.swapaxes(Bw, 1, 2) @ np.linalg.inv(W) @ Bw).max()
    return float(gain), W[:, np.arange(6), np.arange(6)].max(axis=0)


@pytest.mark.slow
def test_pvtol_tube_is_proved_tight_and_holds(tmp_path):
    spec = load_system_file(EXAMPLE)
    result = synthesize(spec.to_system(), spec.to_options())
    assert result.verified, result.message
    cert = result.certificate
    fields = cert.extensions["tube"]
    assert cert.form == "bperp" and "kappa" not in fields
    names = {c.name for c in result.verification.constraints}
    assert "tube_disturbance" in names and "tube_control" not in names
    assert all(c.proved for c in result.verification.constraints)
    report = check(cert)
    assert report.proved
    module = load_metric_module(write_metric_module(cert, tmp_path, report))
    # The module's Bw is the TRUE one (cos, sin by numpy).
    phi = 0.9
    assert module.Bw(np.array([0, 0, phi, 0, 0, 0])).ravel()[3:5] == pytest.approx(
        [np.cos(phi), -np.sin(phi)], abs=1e-15
    )
    gain, diag = sampled_suprema(module, 201)
    assert 1.0 <= module.W_BW_GAIN / gain < 1.10  # measured 1.0051
    assert np.all(np.asarray(module.W_DIAGONAL_BOUNDS) / diag >= 1.0)
    assert np.all(np.asarray(module.W_DIAGONAL_BOUNDS) / diag < 1.002)
    # Hover (the origin with u = m g / 2 each), true plant, min-norm law at
    # rate LAMBDA, greedy adversary with a w_max whose per-state tube is a
    # quarter of the box (0.0208).
    w = default_disturbance_bound(module)
    dt = 0.01
    tp = np.arange(0.0, 6.0 + dt / 2, dt)
    u0 = np.full(2, 0.486 * 9.81 / 2)
    ref = Reference(tp, np.zeros((tp.size, 6)), np.tile(u0, (tp.size, 1)))
    run = simulate_in_tube(
        module, CCMController(module, mode="min_norm"), ref, np.zeros(6), tp, w,
        kind="adversarial", substeps=2, hold_margin=hold_margin(module, dt),
    )  # fmt: skip
    assert run.inside and run.control_bound is None
    d_bar = np.sqrt(module.W_BW_GAIN) * w / module.LAMBDA
    # Measured: d reaches 0.26 of d_bar, the error 0.11 of the ball radius.
    assert 0.2 < run.distance.max() / d_bar <= 1.0
    assert 0.05 < run.error_fraction <= 1.0
