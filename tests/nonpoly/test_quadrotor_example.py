"""``examples/systems/quadrotor.yaml``: RobustMP's quadrotor proved for the TRUE sin and cos.

``sosccm synth`` on the shipped file must give a verified certificate whose
claim is lambda 1.29 with condition number <= 150 for the true dynamics on
|roll|, |pitch| <= pi/12 and thrust in [g/2, 2 g] (remainder bounds
re-derived by the verifier, rate shift 0.05), a module whose ``f`` is the
true model, and a closed loop on the true plant whose Riemannian energy
stays under ``E(0) exp(-2 lambda t)`` (up to the zero-order hold). About a
minute on two cores, so ``slow``. The CI-sized test checks the remainder
bounds that make the attitude box pi/12 rather than RobustMP's pi/3 (a few
seconds; no solve).
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from sosccm.runtime import Reference

EXAMPLE = Path(__file__).parents[2] / "examples" / "systems" / "quadrotor.yaml"
G = 9.8066


def true_drift(x: np.ndarray) -> np.ndarray:
    """RobustMP's quadrotor: p' = v, v' = g e3 - t b(r, p), t' = r' = p' = 0."""
    t, r, p = x[6], x[7], x[8]
    b = np.array([np.sin(p), -np.cos(p) * np.sin(r), np.cos(p) * np.cos(r)])
    return np.concatenate([x[3:6], np.array([0.0, 0.0, G]) - t * b, np.zeros(3)])


@pytest.mark.slow
def test_quadrotor_true_model_is_proved_and_tracks_a_hover(proved_example, tracks_under_envelope):
    cert, module = proved_example(EXAMPLE, "quadrotor")
    assert cert.form == "bperp" and float(cert.lam) == 1.29
    assert cert.alpha2 / cert.alpha1 <= 150
    fields = cert.extensions["remainder"]
    # d: the vy row (t cos p sin r, a joint fit of total degree 4) dominates;
    # D_norm over the six B-perp rows; margin eps + D_norm^2 alpha2 / (2 s).
    assert fields["fit_degree"] == 4 and fields["rate_shift"] == Fraction(1, 20)
    assert 4e-4 < max(fields["d"]) < 5e-4
    assert 0.016 < fields["D_norm"] < 0.019
    margin = next(c.margin for c in cert.constraints if c.condition == "contraction")
    assert 0.5 < margin < 0.6  # eps 0.1 + 0.45 + sum d_k g_k (0.005: W is constant)
    assert module.VERIFIED is True and module.CONTROLLER_MODES == ("min_norm",)
    x = np.array([0.3, -0.2, 0.1, 1.0, -0.5, 0.2, 1.3 * G, 0.2, -0.25])
    assert np.allclose(module.f(x), true_drift(x), rtol=0, atol=1e-13)
    # Hover displaced by 0.5 m in x and z to hover at the origin, on the true
    # plant, min-norm law with a 2 ms hold (the law meets the rate exactly at
    # each sample only).
    dt = 0.002
    tp = np.arange(0.0, 4.0 + dt / 2, dt)
    hover = np.zeros(9)
    hover[6] = G
    ref = Reference(tp, np.tile(hover, (tp.size, 1)), np.zeros((tp.size, 3)))
    x0 = hover.copy()
    x0[0], x0[2] = 0.5, -0.5
    tracks_under_envelope(module, ref, x0, tp)


def _bperp_d_norm(model) -> float:
    """Frobenius norm of the Jacobian remainder bounds over the six B-perp rows."""
    D = np.array([[float(v) for v in row] for row in model.D])
    return float(np.linalg.norm(D[:6], "fro"))


def test_quadrotor_fits_explain_the_reduced_attitude_box(tmp_path):
    # The shipped box: fit degree 4 leaves d <= 4.4e-4 (the vy row) and
    # D_norm 0.0173, a rate-shift margin of D_norm^2 150 / 0.1 = 0.45.
    from sosccm.systemfile import load_system_file

    model = load_system_file(EXAMPLE).to_system().model
    assert model.degree == 4
    assert all(float(v) == 0 for v in model.d[:3] + model.d[6:])  # polynomial rows
    assert 4e-4 < max(float(v) for v in model.d) < 5e-4
    assert 0.016 < _bperp_d_norm(model) < 0.019
    # RobustMP's box |r|, |p| <= pi/3 at the same degree: the joint fit of
    # t cos p sin r is off by 0.37 and D_norm is 3.67, a margin of about
    # 337 alpha2 at s = 0.02 (degree 8 is needed there: D_norm 0.0050).
    text = EXAMPLE.read_text().replace("[-pi/12, pi/12]", "[-pi/3, pi/3]")
    wide = tmp_path / "quadrotor_wide.yaml"
    wide.write_text(text)
    model = load_system_file(wide).to_system().model
    assert 0.35 < max(float(v) for v in model.d) < 0.4
    assert 3.5 < _bperp_d_norm(model) < 3.9
