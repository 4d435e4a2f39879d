"""Direct tests of the exact parametrisation of (W, rho) (``sosccm.ccm.exact_basis``).

The null space is compared with sympy's (both are the canonical basis of
the reduced row echelon form), and the structural rows with conditions
whose solutions are known by hand.
"""

from __future__ import annotations

import random
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from sosccm import Box
from sosccm.ccm import System, synthesize
from sosccm.ccm.exact_basis import (
    Layout,
    MetricBasis,
    fixpoint,
    killing_rows,
    rational_null_space,
    rational_null_space_of_matrix,
    structural_rows,
    with_rho_corner,
)
from sosccm.ccm.forms.bperp import projected_killing_rows
from sosccm.poly import Polynomial


def _dense(vectors: list[dict[int, Fraction]], ncols: int) -> list[list[Fraction]]:
    return [[vec.get(k, Fraction(0)) for k in range(ncols)] for vec in vectors]


def _sympy_null_space(rows: list[dict[int, Fraction]], ncols: int) -> list[list[Fraction]]:
    M = sp.Matrix([[sp.Rational(str(r.get(k, 0))) for k in range(ncols)] for r in rows])
    return [[Fraction(str(v)) for v in vec] for vec in M.nullspace()]


def test_null_space_of_a_small_system_by_hand():
    # c0 = c1, c1 = 2 c2, c3 free: basis (2, 2, 1, 0) and (0, 0, 0, 1).
    rows = [{0: Fraction(1), 1: Fraction(-1)}, {1: Fraction(1), 2: Fraction(-2)}]
    basis = _dense(rational_null_space(rows, 4), 4)
    assert basis == [[2, 2, 1, 0], [0, 0, 0, 1]]


def test_forced_zeros_cascade_through_single_entry_rows():
    # c0 = 0 turns the second row into c1 = 0, which turns the third into c2 = 0.
    rows = [
        {0: Fraction(3)},
        {0: Fraction(1), 1: Fraction(5)},
        {1: Fraction(1), 2: Fraction(-7)},
        {3: Fraction(1), 4: Fraction(1)},
    ]
    basis = _dense(rational_null_space(rows, 5), 5)
    assert basis == [[0, 0, 0, -1, 1]]


@pytest.mark.parametrize("seed", range(8))
def test_null_space_is_sympys_canonical_basis(seed):
    rng = random.Random(seed)
    ncols = rng.randint(3, 9)
    rows = [
        {
            k: Fraction(rng.randint(-4, 4), rng.randint(1, 3))
            for k in rng.sample(range(ncols), rng.randint(1, ncols))
        }
        for _ in range(rng.randint(1, ncols))
    ]
    rows = [{k: v for k, v in r.items() if v} for r in rows]
    rows = [r for r in rows if r]
    assert _dense(rational_null_space(rows, ncols), ncols) == _sympy_null_space(rows, ncols)


def test_null_space_depends_on_the_row_space_only():
    rows = [
        {0: Fraction(1), 2: Fraction(1, 3)},
        {1: Fraction(2), 2: Fraction(-1), 4: Fraction(5)},
        {0: Fraction(1), 3: Fraction(1)},
    ]
    # Same row space: shuffled, scaled and with a combination added.
    combined = {k: rows[0].get(k, 0) + 2 * rows[1].get(k, 0) for k in range(5)}
    other = [
        rows[2],
        {k: v * Fraction(-3, 7) for k, v in rows[1].items()},
        rows[0],
        {k: v for k, v in combined.items() if v},
    ]
    assert rational_null_space(rows, 5) == rational_null_space(other, 5)


def test_b_perp_of_a_decimal_input_column_is_exact():
    # 0.1 and 0.3 are not binary fractions: the null vector of (0.1, 0.3, 0)
    # read exactly is not a float vector, so T is kept in rationals.
    B = np.array([[0.1], [0.3], [0.0]])
    T = rational_null_space_of_matrix(B.T)
    assert len(T) == 3 and len(T[0]) == 2
    for q in range(2):
        assert sum(Fraction(float(B[r, 0])) * T[r][q] for r in range(3)) == 0
    # Its nearest floats are not a null space, which is why the certificate
    # carries the rationals.
    rounded = [Fraction(float(T[r][0])) for r in range(3)]
    assert sum(Fraction(float(B[r, 0])) * rounded[r] for r in range(3)) != 0


def test_b_perp_certificate_of_a_decimal_input_verifies():
    x1, x2, u = sp.symbols("x1 x2 u")
    system = System(
        [x1, x2],
        [u],
        [-x1 + x2 - x1**3, -x2],
        [[0.1], [0.3]],
        domain=Box(("x1", "x2"), (-1, -1), (1, 1)),
    )
    result = synthesize(system, form="bperp", degree=2, lam=0.5, objective="feasibility")
    assert result.verified
    (T,) = [c.congruence for c in result.certificate.constraints if c.condition == "contraction"]
    assert Fraction(0.1) * T[0][0] + Fraction(0.3) * T[1][0] == 0


def test_layout_size_and_symbolic_metric():
    layout = Layout.of(("x1", "x2"), ("x1", "x2"), 2, ("x1",), 2)
    # 3 upper entries x 6 monomials of degree <= 2 in two states, rho in x1 up to x1^2.
    assert layout.size == 3 * 6 + 3
    W, rho = layout.symbolic()
    assert W.shape == (2, 2)
    assert (W.entries[0, 1] - W.entries[1, 0]).is_zero
    assert rho is not None and rho.degree == 2
    assert set(np.flatnonzero(rho.exponents[:, 1])) == set()  # rho does not depend on x2


def test_with_rho_corner():
    layout = Layout.of(("x1",), ("x1",), 0, ("x1",), 0)
    W, rho = layout.symbolic()
    M = with_rho_corner(W, rho)
    assert M.shape == (2, 2)
    assert M.entries[0, 1].is_zero and M.entries[1, 0].is_zero
    assert not M.entries[1, 1].is_zero
    empty = with_rho_corner(W, None)
    assert empty.entries[1, 1].is_zero


def _metric_basis(system, degree, structural):
    layout = Layout.of(system.states, system.states, degree, None, 0)
    W, rho = layout.symbolic()
    rows = structural_rows(system, W, rho, np.eye(system.nstates), structural)
    return layout, rows


def test_killing_rows_of_a_constant_input_leave_w_free_of_the_actuated_state():
    # x1' = -x1 + x2, x2' = u: dW/dx B = dW/dx2 = 0, so W depends on x1 only.
    x1, x2, u = sp.symbols("x1 x2 u")
    system = System([x1, x2], [u], [-x1 + x2, 0], [[0], [1]])
    layout, rows = _metric_basis(system, 2, structural=False)
    basis = MetricBasis(layout, rational_null_space(rows, layout.size))
    # 3 upper entries x {1, x1, x1^2}.
    assert len(basis.vectors) == 9
    N = basis.matrix().toarray()
    column_exponents = np.vstack([layout.w_monomials] * len(layout.pairs))
    used = np.flatnonzero(np.abs(N).sum(axis=1))
    assert np.all(column_exponents[used, 1] == 0)
    # With the structural form the condition is not imposed at all.
    _, none = _metric_basis(system, 2, structural=True)
    assert none == []


def test_killing_rows_of_a_state_dependent_input_hold_exactly():
    # B = (x2, 1)': every W = N xi has d_b W - (db/dx) W - W (db/dx)' = 0 exactly.
    x1, x2, u = sp.symbols("x1 x2 u")
    system = System([x1, x2], [u], [-x1, -x2], [[x2], [1]])
    layout, rows = _metric_basis(system, 2, structural=False)
    assert rows
    basis = MetricBasis(layout, rational_null_space(rows, layout.size))
    assert 0 < len(basis.vectors) < layout.size
    xi = np.random.default_rng(0).normal(size=len(basis.vectors))
    exact = basis.combine(xi)
    for row in rows:
        assert sum(v * exact[k] for k, v in row.items()) == 0


def test_odd_top_degree_rows_of_a_quadratic_drift():
    # x' = -x + x^2 with a constant metric would be fine; with W of degree 1
    # the contraction matrix has degree 2 and no odd top, but W itself has
    # an odd top degree, whose coefficient must vanish.
    x, u = sp.symbols("x u")
    system = System([x], [u], [-x + x**2], [[1]])
    layout, rows = _metric_basis(system, 1, structural=True)
    basis = MetricBasis(layout, rational_null_space(rows, layout.size))
    # W = w0 + w1 x: the top (odd) term w1 must be zero.
    assert _dense(basis.vectors, layout.size) == [[1, 0]]


def test_fixpoint_imposes_a_stranded_term():
    # y^2 (c0 x^2 + c1 x^3): no product of Gram monomials reaches x^3 y^2,
    # so c1 = 0 must hold exactly and only c0 remains.
    variables = ("x", "_y0")
    exponents = np.array([[2, 2], [3, 2]])
    coeffs = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    q = Polynomial(variables, exponents, coeffs)
    rows, vectors, bases, added = fixpoint({"c": (q, 1, None)}, [], 2)
    assert added
    assert rows == [{1: Fraction(1)}]
    assert _dense(vectors, 2) == [[1, 0]]
    # The Gram basis reaches x^2 y^2 as (x y)^2.
    assert [tuple(r) for r in bases["c"]] == [(1, 1)]


def test_projected_killing_rows_free_every_block_but_the_projected_one():
    # x1' = -x1 + x2, x2' = u, B = e2, Bperp = e1: the rows say only that
    # W11 does not depend on x2. Degree 2 in both states: W11 keeps
    # {1, x1, x1^2} (3 of 6 monomials), W12 and W22 keep all 6, 15 in all
    # (the full dW/dx B = 0 leaves 9: test above).
    x1, x2, u = sp.symbols("x1 x2 u")
    system = System([x1, x2], [u], [-x1 + x2, 0], [[0], [1]])
    layout = Layout.of(system.states, system.states, 2, None, 0)
    rows = projected_killing_rows(system, layout)
    basis = MetricBasis(layout, rational_null_space(rows, layout.size))
    assert len(basis.vectors) == 15
    N = basis.matrix().toarray()
    t = layout.w_monomials.shape[0]
    w11 = layout.pairs.index((0, 0))
    used = np.flatnonzero(np.abs(N[w11 * t : (w11 + 1) * t]).sum(axis=1))
    assert np.all(layout.w_monomials[used, 1] == 0)


def test_projected_killing_rows_of_a_non_axis_input_are_exact():
    # B = (3, 1)': Bperp = (-1/3, 1), not a float vector. Every W = N xi has
    # Bperp' (d_b W) Bperp = 0 in rationals, and the rows are fewer than the
    # full condition's (a 1 x 1 block against the 2 x 2 matrix).
    x1, x2, u = sp.symbols("x1 x2 u")
    system = System([x1, x2], [u], [-x1, -x2], [[3], [1]])
    layout = Layout.of(system.states, system.states, 3, None, 0)
    rows = projected_killing_rows(system, layout)
    full = killing_rows(system, layout.symbolic()[0])
    projected = MetricBasis(layout, rational_null_space(rows, layout.size))
    strong = MetricBasis(layout, rational_null_space(full, layout.size))
    assert len(strong.vectors) < len(projected.vectors) < layout.size
    exact = projected.combine(np.random.default_rng(1).normal(size=len(projected.vectors)))
    w, _ = projected.split(exact)
    T = (Fraction(-1, 3), Fraction(1))
    mons = [tuple(int(e) for e in m) for m in layout.w_monomials]
    # (T' W T)(x) as a dict polynomial, then its derivative along b = (3, 1).
    twt: dict = {}
    for p, (i, j) in enumerate(layout.pairs):
        weight = T[i] * T[j] * (1 if i == j else 2)
        for m, c in zip(mons, w[p], strict=True):
            twt[m] = twt.get(m, 0) + weight * c
    derivative: dict = {}
    for m, c in twt.items():
        for k, b in enumerate((3, 1)):
            if m[k]:
                lower = m[:k] + (m[k] - 1,) + m[k + 1 :]
                derivative[lower] = derivative.get(lower, 0) + b * m[k] * c
    assert all(v == 0 for v in derivative.values())
