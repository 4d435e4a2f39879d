"""Chordal decomposition of matrix SOS constraints (``cliques=``), with known answers.

For constant matrices the decomposition is exact (Agler et al. 1988): the
tridiagonal ``T = tridiag(1, 2, 1)`` of order 3 has ``lambda_min = 2 - sqrt 2``
and ``max t: T - t I`` SOS gives it with one 3 x 3 block or with two 2 x 2
clique blocks. A block-diagonal polynomial matrix splits exactly too.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from sosccm import Box, SOSProgram
from sosccm.errors import ArgumentError
from sosccm.poly import PolyMatrix
from sosccm.sos.chordal import chordal_cliques, clique_rows, sparsity_graph


def _graph(q: int, edges) -> list[set[int]]:
    adj = [set() for _ in range(q)]
    for a, b in edges:
        adj[a].add(b)
        adj[b].add(a)
    return adj


def test_cliques_of_a_band_are_its_windows():
    path = _graph(5, [(i, i + 1) for i in range(4)])
    assert chordal_cliques(path) == [(0, 1), (1, 2), (2, 3), (3, 4)]
    band2 = _graph(5, [(i, j) for i in range(5) for j in range(i + 1, min(i + 3, 5))])
    assert chordal_cliques(band2) == [(0, 1, 2), (1, 2, 3), (2, 3, 4)]


def test_a_cycle_gets_a_chord_and_isolated_rows_their_own_clique():
    cycle = _graph(4, [(0, 1), (1, 2), (2, 3), (3, 0)])
    cliques = chordal_cliques(cycle)
    assert len(cliques) == 2 and all(len(c) == 3 for c in cliques)
    assert set().union(*map(set, cliques)) == {0, 1, 2, 3}
    assert chordal_cliques(_graph(3, [(0, 1)])) == [(0, 1), (2,)]
    full = _graph(4, [(i, j) for i in range(4) for j in range(i + 1, 4)])
    assert chordal_cliques(full) == [(0, 1, 2, 3)]


def test_sparsity_graph_reads_the_nonzero_entries():
    x = sp.symbols("x")
    G = PolyMatrix([[1 + x**2, x, 0], [x, 2, 0], [0, 0, 3]], ("x",))
    assert sparsity_graph(G) == [{1}, {0}, set()]


def _tridiagonal(cliques):
    x = sp.symbols("x")
    prog = SOSProgram([x])
    t = prog.new_scalar("t")
    T = [[2, 1, 0], [1, 2, 1], [0, 1, 2]]
    G = [[T[i][j] - (t if i == j else 0) for j in range(3)] for i in range(3)]
    c = prog.add_sos_matrix(G, cliques=cliques)
    prog.maximize(t)
    return prog, c, t


def test_tridiagonal_optimum_is_the_same_with_and_without_cliques():
    values = {}
    for cliques in (None, [[0, 1], [1, 2]]):
        prog, c, t = _tridiagonal(cliques)
        sol = prog.solve()
        assert sol.status == "optimal"
        values[cliques is None] = sol[t]
        assert prog.summary()["gram_blocks"] == ([3] if cliques is None else [2, 2])
    assert values[True] == pytest.approx(2 - np.sqrt(2), abs=1e-6)
    assert values[False] == pytest.approx(values[True], abs=1e-6)


def test_clique_solution_is_one_psd_gram_over_the_union_basis_and_certifies():
    prog, c, t = _tridiagonal([[0, 1], [1, 2]])
    sol = prog.solve()
    gram = sol.gram(c)
    assert gram.basis.shape[0] == 3 and gram.Q.shape == (3, 3)
    assert gram.Q[0, 2] == 0.0  # rows 0 and 2 share no clique
    result = sol.certify()
    assert result.proved
    assert result.certified_value == pytest.approx(2 - np.sqrt(2), abs=1e-4)


def test_block_diagonal_polynomial_matrix_splits_exactly():
    # [[x^2 + 2 - t, 1], [1, x^2 + 2 - t]] (+) [[4 - t]]: the optimum is t = 1,
    # y'Gy = x^2 |y_12|^2 + (y_1 + y_2)^2 + 3 y_3^2 at t = 1.
    x = sp.symbols("x")
    out = {}
    for cliques in (None, [[0, 1], [2]]):
        prog = SOSProgram([x])
        t = prog.new_scalar("t")
        G = [[x**2 + 2 - t, 1, 0], [1, x**2 + 2 - t, 0], [0, 0, 4 - t]]
        prog.add_sos_matrix(G, cliques=cliques)
        prog.maximize(t)
        sol = prog.solve()
        out[cliques is None] = sol[t]
        assert sol.certify().proved
    assert out[True] == pytest.approx(1.0, abs=1e-6)
    assert out[False] == pytest.approx(out[True], abs=1e-6)


def test_cliques_must_cover_the_rows_and_stay_in_range():
    basis = np.array([[0, 1, 0, 0], [1, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    assert [r.tolist() for r in clique_rows(basis, 3, [[0, 1], [1, 2]])] == [[0, 1, 2], [2, 3]]
    with pytest.raises(ArgumentError, match="do not cover"):
        clique_rows(basis, 3, [[0, 1]])
    with pytest.raises(ArgumentError, match="indices"):
        clique_rows(basis, 3, [[0, 1, 2, 3]])


def test_on_a_box_the_multipliers_split_per_clique_and_the_optimum_stays():
    # (1 - x^2) I + T - t I >= 0 on [-1, 1]: the minimum is at x = +-1, so
    # t* = lambda_min(T) = 2 - sqrt 2; the multiplier of 1 - x^2 is y'y.
    x = sp.symbols("x")
    out = {}
    for cliques in (None, [[0, 1], [1, 2]]):
        prog = SOSProgram([x])
        t = prog.new_scalar("t")
        T = [[2, 1, 0], [1, 2, 1], [0, 1, 2]]
        G = [
            [(1 - x**2 if i == j else 0) + T[i][j] - (t if i == j else 0) for j in range(3)]
            for i in range(3)
        ]
        c = prog.add_nonneg_on(G, Box([x], [-1], [1]), multiplier_degree=0, cliques=cliques)
        prog.maximize(t)
        sol = prog.solve()
        out[cliques is None] = sol[t]
        assert len(c.multipliers) == (1 if cliques is None else 2)
        assert sol.certify().proved
    assert out[True] == pytest.approx(2 - np.sqrt(2), abs=1e-6)
    assert out[False] == pytest.approx(out[True], abs=1e-6)
