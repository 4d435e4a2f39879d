"""Exact sparse least-norm solutions (sosccm.exact.linalg.least_norm_solve)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from sosccm.exact.linalg import exact_rank, least_norm_solve, null_space


def _columns(A: np.ndarray) -> list[dict[int, Fraction]]:
    return [{i: Fraction(int(v)) for i, v in enumerate(A[:, k]) if v} for k in range(A.shape[1])]


@pytest.mark.parametrize("seed", range(5))
def test_weighted_least_norm_matches_the_normal_equations(seed):
    rng = np.random.default_rng(seed)
    A = rng.integers(-2, 3, size=(5, 9)) * (rng.random((5, 9)) < 0.5)
    A[4] = A[0] + A[1]  # a dependent row: consistent right-hand sides only
    u_true = rng.integers(-5, 6, size=9)
    r = A @ u_true
    rho = [Fraction(int(w)) for w in rng.integers(1, 5, size=9)]
    sol = least_norm_solve(_columns(A), rho, {i: Fraction(int(v)) for i, v in enumerate(r)})
    assert sol.values is not None
    u = sol.values
    # exact feasibility
    for i in range(5):
        assert sum(int(A[i, k]) * u[k] for k in range(9)) == int(r[i])
    # the minimiser of sum u_k^2 / rho_k: u = D A' y with (A D A') y = r
    D = np.diag([float(w) for w in rho])
    y = np.linalg.lstsq(A @ D @ A.T, r, rcond=None)[0]
    np.testing.assert_allclose([float(v) for v in u], D @ A.T @ y, atol=1e-9)


def test_inconsistent_rows_are_reported():
    # u0 + u1 = 1 and 2 u0 + 2 u1 = 3 cannot both hold.
    cols = [{"a": Fraction(1), "b": Fraction(2)}, {"a": Fraction(1), "b": Fraction(2)}]
    sol = least_norm_solve(cols, [Fraction(1)] * 2, {"a": Fraction(1), "b": Fraction(3)})
    assert sol.values is None and sol.inconsistent_row in ("a", "b")


def test_rows_without_columns_must_be_zero():
    cols = [{"a": Fraction(1)}]
    assert least_norm_solve(cols, [Fraction(1)], {"a": Fraction(2), "b": Fraction(0)}).values == [
        Fraction(2)
    ]
    bad = least_norm_solve(cols, [Fraction(1)], {"a": Fraction(2), "b": Fraction(1, 10**30)})
    assert bad.values is None and bad.inconsistent_row == "b"


def test_tiny_rational_right_hand_sides_stay_exact():
    # Rounding-level residuals (2^-80) and weights spanning 2^100.
    cols = [{0: Fraction(1), 1: Fraction(-1)}, {0: Fraction(1)}, {1: Fraction(1, 3)}]
    rho = [Fraction(2) ** 50, Fraction(2) ** -50, Fraction(1)]
    r = {0: Fraction(1, 2**80), 1: Fraction(-3, 2**81)}
    u = least_norm_solve(cols, rho, r).values
    assert u[0] + u[1] == r[0] and -u[0] + u[2] / 3 == r[1]


def test_null_space_is_exact_and_complete():
    # B' = [3, 1, 0]: the null space is spanned by (-1/3, 1, 0) and e3.
    N = null_space([[Fraction(3), Fraction(1), Fraction(0)]], 3)
    assert N == [[Fraction(-1, 3), 0], [1, 0], [0, 1]]
    # Random integer matrices: M N = 0 exactly and rank N = ncols - rank M.
    rng = np.random.default_rng(7)
    for _ in range(5):
        M = [[Fraction(int(v)) for v in row] for row in rng.integers(-3, 4, size=(2, 5))]
        M.append([a + b for a, b in zip(M[0], M[1], strict=True)])  # rank 2
        N = null_space(M, 5)
        assert len(N[0]) == 5 - exact_rank(M) == 3
        assert exact_rank(N) == 3
        assert all(sum(r[i] * N[i][q] for i in range(5)) == 0 for r in M for q in range(3))
