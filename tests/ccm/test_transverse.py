"""Form ``transverse`` with extension ``invariant``: a certified, attracting limit cycle.

The Hopf oscillator ``x' = x - y - x r^2, y' = x + y - y r^2`` has the unit
circle as its limit cycle (period 2 pi). On the annulus ``0.64 <= r^2 <= 1.44``
the certificate proves transverse contraction and that the annulus is
compact, forward invariant and free of equilibria; the tests check the proof,
that tampering breaks it, and the conclusion by simulation.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from sosccm import SemialgebraicSet
from sosccm.ccm import System, synthesize
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import OptionError
from sosccm.verify import check

X, Y = sp.symbols("x y")
R2 = X**2 + Y**2
INNER, OUTER = sp.Rational(16, 25), sp.Rational(36, 25)


def _hopf(inner=INNER, outer=OUTER):
    domain = SemialgebraicSet([X, Y], [R2 - inner, outer - R2], center=[0, 0], halfwidth=[1.2, 1.2])
    return System([X, Y], [], [X - Y - X * R2, X + Y - Y * R2], [], domain=domain, name="hopf")


OPTIONS = {"form": "transverse", "degree": 0, "rho_degree": 0, "lam": 0.1, "multiplier_degree": 4}


@pytest.fixture(scope="module")
def proved():
    ext = {"invariant": {"V": R2, "inner": INNER, "outer": OUTER}}
    result = synthesize(_hopf(), extensions=ext, **OPTIONS)
    assert result.verified, result.message
    return result


def test_both_parts_are_proved(proved):
    report = check(proved.certificate)
    assert report.proved
    names = {c.condition for c in report.constraints}
    assert names == {
        "contraction",
        "metric_lower",
        "metric_upper",
        "invariant_outer",
        "invariant_inner",
        "flow_nonzero",
        "sublevel_bounded",
    }
    checks = {c.name: c.ok for c in report.checks}
    assert checks["invariant.domain"] and checks["invariant.bounded"]
    assert checks["transverse.autonomous"]
    fields = proved.certificate.extensions["invariant"]
    assert fields["inner"] == Fraction(16, 25) and fields["outer"] == Fraction(36, 25)


def test_tampering_breaks_the_proof(proved):
    cert = proved.certificate
    fields = dict(cert.extensions["invariant"])
    # A level set the flow leaves (r^2 = 1.44 is crossed inwards; claim r^2 = 0.81 instead).
    fields["outer"] = Fraction(81, 100)
    bad = dataclasses.replace(cert, extensions={"invariant": fields}, sha256="")
    assert not check(bad).proved
    # A domain that is not the claimed annulus.
    other = _hopf(inner=sp.Rational(1, 2))
    wrong = dataclasses.replace(cert, domain=other.domain, sha256="")
    report = check(wrong)
    assert not report.proved
    assert not {c.name: c.ok for c in report.checks}["invariant.domain"]
    # rho f f' changed to a smaller multiplier: the transverse condition fails.
    rho = ExactPolynomial.constant(Fraction(0), 2)
    assert not check(dataclasses.replace(cert, fields={"rho": rho}, sha256="")).proved


def _flow(t, s):
    x, y = s
    r2 = x * x + y * y
    return [x - y - x * r2, x + y - y * r2]


def test_orbit_in_region_and_convergence(proved):
    # The cycle: r = 1, period 2 pi, inside the certified annulus.
    sol = solve_ivp(_flow, (0, 2 * np.pi), [1.0, 0.0], rtol=1e-11, atol=1e-12)
    assert np.allclose(sol.y[:, -1], [1.0, 0.0], atol=1e-8)
    r2 = (sol.y**2).sum(axis=0)
    assert np.all((r2 > float(INNER)) & (r2 < float(OUTER)))
    # Every start in the region stays in it and converges to the cycle.
    rng = np.random.default_rng(0)
    for _ in range(8):
        radius = np.sqrt(rng.uniform(float(INNER), float(OUTER)))
        angle = rng.uniform(0, 2 * np.pi)
        s = solve_ivp(
            _flow,
            (0, 20),
            [radius * np.cos(angle), radius * np.sin(angle)],
            rtol=1e-10,
            atol=1e-12,
            dense_output=True,
        )
        rr = (s.sol(np.linspace(0, 20, 400)) ** 2).sum(axis=0)
        assert np.all((rr >= float(INNER) - 1e-9) & (rr <= float(OUTER) + 1e-9))
        assert abs(rr[-1] - 1.0) < 1e-6


def test_transverse_needs_an_autonomous_system():
    system = System([X, Y], ["u"], [Y, -X], [[0], [1]], domain=_hopf().domain, name="forced")
    with pytest.raises(OptionError, match="autonomous"):
        synthesize(system, form="transverse", degree=0)


def test_no_input_system_gets_no_gain_warning():
    from sosccm.ccm.advice import gain_warnings

    # Without inputs there is no controller: the warning names the
    # convergence bound's factor, not gains.
    (controlled,) = gain_warnings(1.0, 2.9e5, None)
    (autonomous,) = gain_warnings(1.0, 2.9e5, None, controlled=False)
    assert "gains are large" in controlled and "2.9e+05" in controlled
    assert "gain" not in autonomous and "sqrt(alpha2/alpha1)" in autonomous
