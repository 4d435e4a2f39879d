"""Exact rows of the stranded terms for fitted dynamics (``ExactRows``).

The exact analysis forces each term no Gram product reaches to vanish. For
fitted dynamics the scaled condition's float coefficients are roundings
(fit coefficients times 981/100, halfwidths that are not dyadic), so the
rows must be computed in Fractions: otherwise the certificate's exact W
leaves about 1e-35 on such a term (PVTOL: ``phi^7 vx y1 y3``), which the
verifier cannot absorb. Here every exact row of the true pendulum's B-perp
condition agrees with the float row of the program's own condition to
rounding, and differs from it exactly.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import sympy

from sosccm.ccm import CCMOptions, System
from sosccm.ccm.exact_basis import ExactRows, Layout
from sosccm.ccm.program import CCMProgram
from sosccm.certificate.domains import Box
from sosccm.sos.program import quadratic_form

TH, W = sympy.symbols("theta omega")
TRUE_F = [W, sympy.Rational(981, 100) * sympy.sin(TH) - sympy.Rational(1, 10) * W]
BOX = Box([TH, W], [Fraction(-5, 2), -3], [Fraction(5, 2), 3])


def test_exact_rows_match_the_float_condition():
    system = System([TH, W], ["u"], TRUE_F, [[0], [1]], domain=BOX, fit_degree=8)
    options = CCMOptions(
        degree=2, depends_on=("theta",), form="bperp", lam=0.5, max_condition=20,
        objective="feasibility", extensions={"remainder": {"rate_shift": 0.02}},
    )  # fmt: skip
    program = CCMProgram(system, options)
    layout = Layout.of(system.states, ("theta",), 2, None, 0)
    exact = program.exact_rows(layout)[program.form.condition]
    assert isinstance(exact, ExactRows)
    assert exact.rate == Fraction(1, 2) + Fraction(1, 50)
    Wz, _ = program.to_scaled(*layout.symbolic())
    G = program.form.matrix(program, Wz, None)
    qf = quadratic_form(G, ("_y0",))
    coeffs = qf.coeffs.toarray() if hasattr(qf.coeffs, "toarray") else np.asarray(qf.coeffs)
    checked = inexact = 0
    for t, e in enumerate(qf.exponents):
        row = exact.row(tuple(int(v) for v in e))
        floats = coeffs[t, 1:]
        for k in np.flatnonzero(floats):
            value = row.get(int(k), Fraction(0))
            assert abs(float(value) - floats[k]) <= 1e-12 * max(1.0, abs(floats[k]))
            checked += 1
            inexact += Fraction(float(floats[k])) != value
        assert set(row) <= {int(k) for k in np.flatnonzero(floats)}
    assert checked >= 8
    assert inexact > 0  # the float rows are roundings: the exact ones differ
