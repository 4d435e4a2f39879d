"""The cone a Gram matrix is constrained to: PSD, SDD or DD.

A polynomial is SOS when ``p = b' Q b`` for a positive semidefinite Q. Ahmadi
and Majumdar (2019, "DSOS and SDSOS optimization: more tractable alternatives
to sum of squares and semidefinite optimization", SIAM J. Appl. Algebra
Geom. 3(2)) replace the PSD cone by two inner approximations:

* **DSOS**: Q is *diagonally dominant*, ``Q_ii >= sum_{j != i} |Q_ij|`` for
  every i. With ``T_ij >= |Q_ij|`` (one variable per pair ``i < j``) this is
  linear:

      T_ij - Q_ij >= 0,   T_ij + Q_ij >= 0,   Q_ii - sum_{j != i} T_ij >= 0.

* **SDSOS**: Q is *scaled diagonally dominant*: a sum of PSD matrices each
  nonzero only on one 2 x 2 principal block ``(i, j)``,

      Q = sum_{i<j} E_ij' [[a_ij, Q_ij], [Q_ij, c_ij]] E_ij,

  so that the off-diagonal entry ``Q_ij`` belongs to the block of its pair
  alone and each diagonal entry is shared, ``Q_ii = sum_{j > i} a_ij +
  sum_{j < i} c_ji`` (a linear link). A 2 x 2 symmetric matrix is PSD iff
  ``a, c >= 0`` and ``a c >= q^2``, i.e. iff ``(a + c, 2q, a - c)`` lies in
  the second-order cone ``{(t, u) : ||u||_2 <= t}`` of dimension 3 (the
  rotated cone written in the standard one).

Both are subsets of the PSD cone (a DD matrix with a nonnegative diagonal
is PSD by Gershgorin's theorem; a sum of PSD matrices is PSD), so DSOS and
SDSOS programs are *sufficient* conditions: a certificate found in either
cone is an SOS certificate and is proved by the same exact checker. A 1 x 1
block is a nonnegative number in every cone.

The margin objective (:meth:`SOSProgram.maximize_gram_margin`) constrains
``Q - t I`` instead of Q in all three cones; a DD or SDD ``Q - t I`` again
gives ``lambda_min(Q) >= t``.

Rows are written as the slack ``s = b - A x`` of Clarabel's standard form.
This module builds only the rows of one block; :mod:`.compile` places them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ArgumentError
from .svec import svec_weights, triangle_indices

__all__ = ["GRAM_CONES", "SOLVER_CONES", "ConeRows", "check_cone", "gram_rows"]

#: The cones a Gram matrix may be constrained to (``metric.cone``).
GRAM_CONES = ("sos", "sdsos", "dsos")

#: Solver cone kinds each choice produces (besides ``zero``/``nonneg``).
SOLVER_CONES = {"sos": frozenset({"psd"}), "sdsos": frozenset({"soc"}), "dsos": frozenset()}


def check_cone(cone: object) -> str:
    """`cone` if it is one of :data:`GRAM_CONES`, else :class:`ArgumentError`."""
    if not isinstance(cone, str) or cone not in GRAM_CONES:
        raise ArgumentError(f"cone must be one of {', '.join(GRAM_CONES)}, got {cone!r}")
    return cone


@dataclass
class ConeRows:
    """Rows of one kind of cone, as triplets local to the kind.

    Attributes
    ----------
    rows, cols, vals : list of ndarray
        Row index within the kind, variable column and coefficient of ``A``.
    nrows : int
    dims : list of int
        Cone dimensions in row order (``psd``: the side; others: rows).
    """

    rows: list[np.ndarray] = field(default_factory=list)
    cols: list[np.ndarray] = field(default_factory=list)
    vals: list[np.ndarray] = field(default_factory=list)
    nrows: int = 0
    dims: list[int] = field(default_factory=list)

    def add(self, rows, cols, vals) -> None:
        """Append triplets (rows counted from this kind's current end)."""
        rows = np.asarray(rows, dtype=np.int64)
        self.rows.append(self.nrows + rows)
        self.cols.append(np.asarray(cols, dtype=np.int64))
        self.vals.append(np.asarray(vals, dtype=float))


def gram_rows(
    cone: str,
    size: int,
    offset: int,
    aux: int,
    margin: int | None,
    out: dict[str, ConeRows],
) -> int:
    """Constrain one Gram block (side ``size >= 2``) to `cone`.

    Parameters
    ----------
    cone : {"sos", "sdsos", "dsos"}
    size : int
        Side s of Q, at least 2 (1 x 1 blocks are plain nonnegative variables).
    offset : int
        Column of the block's first variable (the unscaled upper triangle,
        column by column, see :mod:`.svec`).
    aux : int
        First free column for auxiliary variables (``T_ij`` or ``a_ij, c_ij``).
    margin : int or None
        Column of the margin ``t`` (constrain ``Q - t I``), if any.
    out : dict of str to ConeRows
        Rows per kind (``zero``, ``nonneg``, ``soc``, ``psd``), appended to.

    Returns
    -------
    int
        Number of auxiliary variables used.
    """
    r, c = triangle_indices(size)
    col = offset + np.arange(r.size)
    diag_col = col[r == c]  # diag_col[i] is the column of Q_ii
    pi, pj = r[r != c], c[r != c]  # pairs i < j
    pcol = col[r != c]
    npairs = pi.size
    if cone == "sos":
        k = np.arange(r.size)
        out["psd"].add(k, col, -svec_weights(size))
        if margin is not None:
            diag = np.flatnonzero(r == c)
            out["psd"].add(diag, np.full(diag.size, margin), np.ones(diag.size))
        out["psd"].nrows += r.size
        out["psd"].dims.append(size)
        return 0
    p = np.arange(npairs)
    if cone == "dsos":
        rows = out["nonneg"]
        T = aux + p
        # T_ij - Q_ij >= 0 and T_ij + Q_ij >= 0 (rows 2p, 2p + 1).
        rows.add(2 * p, T, -np.ones(npairs))
        rows.add(2 * p, pcol, np.ones(npairs))
        rows.add(2 * p + 1, T, -np.ones(npairs))
        rows.add(2 * p + 1, pcol, -np.ones(npairs))
        # Q_ii - t - sum_{j != i} T_ij >= 0 (rows 2 npairs + i).
        base = 2 * npairs
        i = np.arange(size)
        rows.add(base + i, diag_col, -np.ones(size))
        rows.add(base + pi, T, np.ones(npairs))
        rows.add(base + pj, T, np.ones(npairs))
        if margin is not None:
            rows.add(base + i, np.full(size, margin), np.ones(size))
        rows.nrows += base + size
        rows.dims.append(base + size)
        return npairs
    if cone != "sdsos":
        raise ArgumentError(f"unknown Gram cone {cone!r}")
    a, cc = aux + 2 * p, aux + 2 * p + 1
    soc = out["soc"]
    # (a + c, 2 Q_ij, a - c) in SOC(3) for every pair: rows 3p, 3p+1, 3p+2.
    soc.add(3 * p, a, -np.ones(npairs))
    soc.add(3 * p, cc, -np.ones(npairs))
    soc.add(3 * p + 1, pcol, -2.0 * np.ones(npairs))
    soc.add(3 * p + 2, a, -np.ones(npairs))
    soc.add(3 * p + 2, cc, np.ones(npairs))
    soc.nrows += 3 * npairs
    soc.dims.extend([3] * npairs)
    # Links: Q_ii - t - sum (the parts of i's pairs) = 0.
    link = out["zero"]
    i = np.arange(size)
    link.add(i, diag_col, np.ones(size))
    link.add(pi, a, -np.ones(npairs))
    link.add(pj, cc, -np.ones(npairs))
    if margin is not None:
        link.add(i, np.full(size, margin), -np.ones(size))
    link.nrows += size
    link.dims.append(size)
    return 2 * npairs
