"""Partial facial reduction with diagonal certificates, before any solve.

A program in the form of :mod:`sosccm.sos.compile` asks for free variables
``z`` and Gram matrices ``Q_k`` (PSD) with ``F z + G q = h``, ``q`` the
stacked upper triangles. If some ``y`` has

    F' y = 0,    G' y = svec-pairing of S,    h' y = 0,    S PSD, S != 0,

then every feasible point has ``<S, Q> = h' y - z' F' y = 0``: all of them
lie on the face of the PSD cone orthogonal to ``S``. With ``S`` diagonal and
nonnegative (the cone ``D`` of Permenter and Parrilo, "Partial facial
reduction: simplified, equivalent SDPs via approximations of the PSD cone",
Math. Programming 2018) the face is simply ``Q_jj = 0``, and so the whole
row and column j of Q, for every j with ``S_jj > 0``: the monomial j leaves
its Gram basis. Finding such a ``y`` is one LP,

    maximise sum(d)  subject to  F' y = 0,  G_off' y = 0,  -G_diag' y = d,
                                 h' y = 0,  0 <= d <= 1,

and the monomials with ``d_j > 0`` go. The LP is repeated on what is left
until it finds nothing (a certificate can need rows that only become
available once other monomials are gone). The reduction is exact: the
reduced program has the same feasible set, so the same feasibility and
optimum, and strictly feasible points where the original had none. Newton
polytope and diagonal-consistency pruning are the special cases of
certificates ``y`` with a single row; a general ``y`` combines rows of
several constraints through their shared free variables (for example a
coefficient of W that one constraint needs nonnegative and another
nonpositive).

The LP runs in floating point, on the program's own data; a monomial is
dropped only when its certificate entry is far above the LP's tolerance and
the LP's equations hold to a relative 1e-9 (otherwise that round finds
nothing). A wrong drop could only make a feasible program look infeasible,
never make a certificate wrong: the verifier proves whatever is found.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.sparse as sp

from .gram import GramBlock
from .svec import triangle_indices

__all__ = ["DiagonalFace", "diagonal_face", "reduced_bases"]

# A certificate entry below this is read as zero: the LP has d <= 1, so a
# genuine entry is of order one, while HiGHS's feasibility tolerance is 1e-7.
CERTIFICATE_TOL = 1e-5
MAX_ROUNDS = 20
# Largest relative residual of the LP's equations accepted as a certificate.
RESIDUAL_TOL = 1e-9


@dataclass(frozen=True)
class DiagonalFace:
    """The face found by :func:`diagonal_face`.

    Attributes
    ----------
    blocks : list of GramBlock
        Every Gram block of the program, in compile order.
    keep : list of ndarray of bool
        Per block, which basis monomials stay.
    rounds : int
        LPs solved (the last one found nothing).
    """

    blocks: list[GramBlock]
    keep: list[np.ndarray]
    rounds: int

    @property
    def dropped(self) -> int:
        """Number of basis monomials removed over all blocks."""
        return int(sum((~k).sum() for k in self.keep))

    def kept(self, block: GramBlock) -> np.ndarray:
        """Which basis monomials of ``block`` stay on the face (a boolean mask)."""
        for blk, keep in zip(self.blocks, self.keep, strict=True):
            if blk is block:
                return keep
        raise KeyError("the block is not part of the reduced program")

    def kept_basis(self, block: GramBlock) -> np.ndarray:
        """The basis of ``block`` restricted to the face."""
        return block.basis[self.kept(block)]


def diagonal_face(program) -> DiagonalFace:
    """Largest face ``Q_jj = 0`` that diagonal certificates prove, by repeated LPs.

    Parameters
    ----------
    program : SOSProgram

    Returns
    -------
    DiagonalFace
    """
    conic = program.compile()
    n = program.nvars
    A = sp.csc_array(conic.A)[: conic.nzero, :n]
    h = np.asarray(conic.b[: conic.nzero], dtype=float)
    blocks = list(conic.blocks)
    diag_cols, owner = _diagonal_columns(blocks)
    alive = np.ones(diag_cols.size, dtype=bool)
    rounds = 0
    while rounds < MAX_ROUNDS:
        rounds += 1
        found = _certificate(A, h, _dead_columns(blocks, diag_cols, alive, n), diag_cols, alive)
        if not found.any():
            break
        alive &= ~found
    keep = [alive[owner == k] for k in range(len(blocks))]
    return DiagonalFace(blocks, keep, rounds)


def _diagonal_columns(blocks: list[GramBlock]) -> tuple[np.ndarray, np.ndarray]:
    """Variable index of every Gram diagonal entry and the block it belongs to."""
    cols, owner = [], []
    for k, blk in enumerate(blocks):
        r, c = triangle_indices(blk.size)
        cols.append(blk.offset + np.flatnonzero(r == c))
        owner.append(np.full(blk.size, k))
    if not cols:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(cols), np.concatenate(owner)


def _dead_columns(blocks, diag_cols, alive, n: int) -> np.ndarray:
    """Gram variables fixed at zero: the rows and columns of dropped monomials."""
    dead = np.zeros(n, dtype=bool)
    start = 0
    for blk in blocks:
        gone = ~alive[start : start + blk.size]
        start += blk.size
        if gone.any():
            r, c = triangle_indices(blk.size)
            dead[blk.offset + np.flatnonzero(gone[r] | gone[c])] = True
    return dead


def _certificate(A, h, dead, diag_cols, alive) -> np.ndarray:
    """One LP: which live diagonal entries a diagonal certificate forces to zero."""
    m = A.shape[0]
    live_diag = diag_cols[alive]
    if live_diag.size == 0 or m == 0:
        return np.zeros(alive.shape[0], dtype=bool)
    is_diag = np.zeros(A.shape[1], dtype=bool)
    is_diag[live_diag] = True
    others = np.flatnonzero(~is_diag & ~dead)
    At = A.T.tocsr()
    # Columns with no entry give the trivial row 0 = 0.
    others = others[np.diff(At.indptr)[others] > 0]
    D = live_diag.size
    top = sp.hstack([At[others], sp.csr_array((others.size, D))])
    middle = sp.hstack([-At[live_diag], -sp.eye_array(D, format="csr")])
    bottom = sp.hstack([sp.csr_array(h.reshape(1, -1)), sp.csr_array((1, D))])
    a_eq = sp.vstack([top, middle, bottom]).tocsc()
    cost = np.concatenate([np.zeros(m), -np.ones(D)])
    bounds = np.vstack([np.tile([-np.inf, np.inf], (m, 1)), np.tile([0.0, 1.0], (D, 1))])
    res = scipy.optimize.linprog(
        cost, A_eq=a_eq, b_eq=np.zeros(a_eq.shape[0]), bounds=bounds, method="highs"
    )
    found = np.zeros(alive.shape[0], dtype=bool)
    if res.status != 0 or res.x is None:
        return found
    y, d = res.x[:m], res.x[m:]
    if not _is_certificate(a_eq, res.x, y, A):
        return found
    found[np.flatnonzero(alive)] = d > CERTIFICATE_TOL
    return found


def _is_certificate(a_eq, solution: np.ndarray, y: np.ndarray, A) -> bool:
    """Whether the LP's point satisfies its equations to far below the certificate size.

    The residual of every equation is compared with ``|y|`` times the
    largest entry of A: a point that HiGHS returned as optimal but that
    leaves residuals near ``CERTIFICATE_TOL`` could make a monomial look
    forced to zero when it is not, and is not used.
    """
    largest = float(np.abs(A.data).max(initial=0.0))
    scale = max(1.0, float(np.abs(y).max(initial=0.0)) * largest)
    residual = float(np.abs(a_eq @ solution).max(initial=0.0))
    return residual <= RESIDUAL_TOL * scale


def reduced_bases(face: DiagonalFace, constraints) -> dict[str, np.ndarray] | None:
    """The face as Gram bases per constraint, or None when nothing was dropped.

    Parameters
    ----------
    face : DiagonalFace
    constraints : dict of str to SOSConstraint

    Returns
    -------
    dict of str to ndarray of int or None
        ``name`` -> basis of ``s_0`` and ``name.s<i>`` -> basis of the
        multiplier of generator ``i`` (the ``basis`` and ``multiplier_bases``
        arguments of :meth:`SOSProgram.add_nonneg_on`), for every block of
        ``constraints`` that lost a monomial (an ``s_0`` that would lose
        every monomial is left as it is).
    """
    out = {}
    for name, c in constraints.items():
        # A chordal split (sosccm.sos.chordal): a monomial of the union basis
        # stays when any clique block keeps it.
        if c.cliques:
            keep = _union_keep(face, c.union_basis, c.cliques)
            if 0 < keep.sum() < keep.size:
                out[name] = c.union_basis[keep]
        for i, (basis, parts) in c.multiplier_cliques.items():
            keep = _union_keep(face, basis, parts)
            if keep.sum() < keep.size:
                out[f"{name}.s{i}"] = basis[keep]
        blocks = [] if c.cliques else [(name, c.gram)]
        whole = [(f"{name}.s{i}", b) for i, b in c.multipliers if i not in c.multiplier_cliques]
        for key, block in blocks + whole:
            kept = face.kept_basis(block)
            # An s_0 forced to vanish whole cannot be rebuilt (a constraint
            # needs a basis); it keeps its basis and the solver meets the
            # empty interior. A multiplier that vanishes is simply left out.
            if kept.shape[0] < block.size and (kept.shape[0] or key != name):
                out[key] = kept
    return out or None


def _union_keep(face: DiagonalFace, basis: np.ndarray, parts) -> np.ndarray:
    keep = np.zeros(basis.shape[0], dtype=bool)
    for rows, blk in parts:
        keep[rows] |= face.kept(blk)
    return keep
