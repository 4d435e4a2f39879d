"""SOSSolution.blended: a convex combination of two points of one program.

The known answer: ``x^4 + x + 5 - g`` is SOS for ``g <= 4.5275`` (its global
minimum, at ``x = -(1/4)^(1/3)``). The optimum ``g*`` lies on the boundary
(a singular Gram matrix); a point with a Gram margin, found after a bound
``g >= g* - 1`` was added (a new variable, after the optimum's), blends
with it to a point whose ``g`` and Gram matrix are exactly the weighted
averages, and whose smallest Gram eigenvalue is at least their average.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from sosccm import SOSProgram
from sosccm.errors import ArgumentError

X = sp.Symbol("x")
G_STAR = 5 - 0.75 * 0.25 ** (1 / 3)  # min of x^4 + x + 5


def optimum_and_interior():
    prog = SOSProgram([X])
    g = prog.new_scalar("g")
    c = prog.add_sos(X**4 + X + 5 - g)
    prog.maximize(g)
    opt = prog.solve()
    prog.add_sos(g - (opt[g] - 1.0))  # appends a variable: the anchor has fewer
    prog.maximize_gram_margin(1.0)
    inner = prog.solve()
    return prog, g, c, opt, inner


def test_blend_is_the_weighted_average_of_both_points():
    prog, g, c, opt, inner = optimum_and_interior()
    assert opt[g] == pytest.approx(G_STAR, abs=1e-6)
    assert inner.conic.program_columns == opt.conic.program_columns + 1
    w = 0.01
    blend = inner.blended(opt, w)
    assert blend[g] == pytest.approx((1 - w) * opt[g] + w * inner[g], rel=1e-12)
    Q = blend.gram(c).Q
    expected = (1 - w) * opt.gram(c).Q + w * inner.gram(c).Q
    assert np.allclose(Q, expected, atol=1e-12)
    lo = np.linalg.eigvalsh(Q).min()
    assert (
        lo
        >= (1 - w) * np.linalg.eigvalsh(opt.gram(c).Q).min() + w * inner.info["gram_margin"] - 1e-12
    )
    assert blend.info["blend_weight"] == w
    assert "gram_margin" not in blend.info
    assert blend.info["min_gram_eigenvalue"] == pytest.approx(lo, abs=1e-12)
    assert blend.status == inner.status


@pytest.mark.parametrize("w", [-0.1, 1.5])
def test_blend_weight_outside_the_unit_interval_is_refused(w):
    _, _, _, opt, inner = optimum_and_interior()
    with pytest.raises(ArgumentError, match="weight must lie in"):
        inner.blended(opt, w)


def test_an_anchor_with_more_variables_is_refused():
    _, _, _, opt, inner = optimum_and_interior()
    with pytest.raises(ArgumentError, match="more variables"):
        opt.blended(inner, 0.5)
