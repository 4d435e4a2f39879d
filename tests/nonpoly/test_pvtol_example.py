"""``examples/systems/pvtol.yaml``: RobustMP's PVTOL proved for the TRUE sin and cos.

``sosccm synth`` on the shipped file must give a verified certificate whose
claim is lambda 0.7 with condition number <= 200 for the true dynamics
(remainder bounds re-derived by the verifier, rate shift 0.01), a module
whose ``f`` is the true model, and a closed loop on the true plant whose
Riemannian energy stays under ``E(0) exp(-2 lambda t)`` (up to the
zero-order hold). About two minutes on two cores, so ``slow``.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from sosccm.runtime import Reference

EXAMPLE = Path(__file__).parents[2] / "examples" / "systems" / "pvtol.yaml"
M, G = 0.486, 9.81


@pytest.mark.slow
def test_pvtol_true_model_is_proved_and_tracks_a_hover(proved_example, tracks_under_envelope):
    cert, module = proved_example(EXAMPLE, "pvtol")
    assert cert.form == "bperp" and float(cert.lam) == 0.7
    assert cert.alpha2 / cert.alpha1 <= 200
    fields = cert.extensions["remainder"]
    # d: the vx row (g sin phi) dominates; D: d(-g sin phi)/dphi (within 2% of
    # its sampled supremum); the margin eps + D_norm^2 alpha2 / (2 s) + ...
    assert fields["fit_degree"] == 6 and fields["rate_shift"] == Fraction(1, 100)
    assert 4e-5 < max(fields["d"]) < 5e-5
    assert 2.1e-3 < fields["D_norm"] < 2.3e-3
    margin = next(c.margin for c in cert.constraints if c.condition == "contraction")
    assert 0.09 < margin < 0.11  # eps 0.05 + 0.048 + d_vx g_vx
    assert module.VERIFIED is True and module.CONTROLLER_MODES == ("min_norm",)
    x = np.array([0.0, 0.0, 0.9, 1.5, -0.5, 0.3])
    true_f = [
        x[3] * np.cos(x[2]) - x[4] * np.sin(x[2]),
        x[3] * np.sin(x[2]) + x[4] * np.cos(x[2]),
        x[5],
        x[5] * x[4] - G * np.sin(x[2]),
        -x[5] * x[3] - G * np.cos(x[2]),
        0.0,
    ]
    assert np.allclose(module.f(x), true_f, rtol=0, atol=1e-13)
    # Hover at (-1.5, 0.8) to hover at the origin, on the true plant. The
    # min-norm law meets the rate exactly at each sample, so the hold must be
    # short: at 10 ms the energy lags its envelope by about 4x once small.
    dt = 0.002
    tp = np.arange(0.0, 6.0 + dt / 2, dt)
    hover = Reference(tp, np.zeros((tp.size, 6)), np.full((tp.size, 2), M * G / 2))
    tracks_under_envelope(module, hover, np.array([-1.5, 0.8, 0.0, 0.0, 0.0, 0.0]), tp)
