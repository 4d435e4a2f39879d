"""Chordal decomposition of a matrix SOS constraint.

A symmetric polynomial matrix ``G(x)`` of order q has the sparsity graph
``E = {(a, b) : G_ab is not identically zero}``. Take a chordal extension
of it and its maximal cliques ``C_1, ..., C_K``, with ``E_k`` the 0/1 matrix
that selects the rows in ``C_k``. The decomposition imposes

    G(x) = sum_k E_k' G_k(x) E_k,   G_k an SOS matrix of order |C_k|,

that is, ``y' G y = sum_k s_k(x, y_{C_k})`` with each ``s_k`` SOS in ``x``
and the ``y`` of its clique only: one Gram block per clique, over the basis
monomials ``y_a m(x)`` with ``a`` in ``C_k``. Each block is much smaller than
the block over all of ``y``.

Sufficient, not exact. A sum of SOS matrices is an SOS matrix, so a
solution proves ``G`` SOS. The converse holds for constant matrices
(Agler, Helton, McCullough and Rodman 1988: a PSD matrix with a chordal
pattern is a sum of PSD matrices on its cliques) but not in general for
polynomial ones (Zheng, Fantuzzi and Papachristodoulou, "Decomposition and
completion of sum-of-squares matrices", CDC 2018, and "Chordal and
factor-width decompositions for scalable semidefinite and polynomial
optimization", 2021: an SOS matrix with chordal sparsity is a sum of
clique-supported SOS matrices only after a multiplier ``(x'x)^nu``).

The cliques of a chordal extension are found by a greedy minimum-degree
elimination order (any order gives a chordal extension; a banded pattern
is already chordal, and its cliques are the windows of the band).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import ArgumentError
from ..poly import PolyMatrix

__all__ = ["sparsity_graph", "chordal_cliques", "clique_rows"]


def sparsity_graph(G: PolyMatrix) -> list[set[int]]:
    """Neighbours of each row of ``G``: ``b in adj[a]`` iff ``G_ab`` is not identically zero.

    An entry is zero when it has no term with a nonzero coefficient (constant
    part or decision variable).
    """
    q = G.shape[0]
    adj: list[set[int]] = [set() for _ in range(q)]
    for a in range(q):
        for b in range(a + 1, q):
            if _nonzero(G.entries[a, b]) or _nonzero(G.entries[b, a]):
                adj[a].add(b)
                adj[b].add(a)
    return adj


def _nonzero(entry) -> bool:
    return not entry.is_zero and bool(np.any(entry.coeffs.data != 0))


def chordal_cliques(adj: Sequence[set[int]]) -> list[tuple[int, ...]]:
    """Maximal cliques of a chordal extension of the graph ``adj``.

    Greedy minimum-degree elimination (ties: lowest index): eliminating a
    vertex makes its remaining neighbours a clique (the fill-in), and the
    vertex with those neighbours is a candidate clique; the maximal ones
    among the candidates are the maximal cliques of the extension.

    Returns
    -------
    list of tuple of int
        Sorted cliques covering every vertex, in order of their first vertex.
    """
    work = [set(nb) for nb in adj]
    alive = set(range(len(work)))
    candidates: list[frozenset[int]] = []
    while alive:
        v = min(alive, key=lambda u: (len(work[u]), u))
        nbrs = work[v]
        candidates.append(frozenset(nbrs | {v}))
        for a in nbrs:
            work[a] |= nbrs - {a}
            work[a].discard(v)
        alive.discard(v)
        work[v] = set()
    maximal = [c for c in candidates if not any(c < other for other in candidates)]
    unique = sorted({tuple(sorted(c)) for c in maximal})
    return unique


def clique_rows(basis: np.ndarray, naux: int, cliques: Sequence[Sequence[int]]) -> list[np.ndarray]:
    """Rows of a ``y``-linear Gram basis that belong to each clique.

    Parameters
    ----------
    basis : ndarray of int, shape (s, n + naux)
        Monomials ``y_a m(x)`` (the last ``naux`` columns are ``y``).
    naux : int
    cliques : sequence of sequence of int
        Subsets of ``range(naux)`` covering it.

    Returns
    -------
    list of ndarray of int
        Per clique, the indices ``r`` with ``basis[r]`` linear in a ``y_a``,
        ``a`` in the clique (cliques left without a row are dropped).

    Raises
    ------
    ArgumentError
        For a clique index out of range, a ``y`` not covered, or a basis
        row that is not linear in ``y``.
    """
    basis = np.asarray(basis, dtype=np.int64)
    ydeg = basis[:, basis.shape[1] - naux :]
    if naux == 0 or np.any(ydeg.sum(axis=1) != 1):
        raise ArgumentError("chordal cliques need a Gram basis linear in the auxiliary y")
    owner = ydeg.argmax(axis=1)
    covered = set()
    out = []
    for clique in cliques:
        members = sorted(set(int(a) for a in clique))
        if any(a < 0 or a >= naux for a in members):
            raise ArgumentError(f"clique {list(clique)}: indices must be in 0..{naux - 1}")
        covered |= set(members)
        rows = np.flatnonzero(np.isin(owner, members))
        if rows.size:
            out.append(rows)
    missing = sorted(set(range(naux)) - covered)
    if missing:
        raise ArgumentError(f"cliques do not cover the rows {missing} of the matrix")
    return out
