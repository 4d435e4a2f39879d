"""Compile an SOSProgram into one sparse conic problem.

The result is in Clarabel's standard form

    minimise q'x  subject to  A x + s = b,  s in K = {0}^z x R_+^l x S_+^(s_1) x ...

with the zero cone holding every coefficient-matching identity (the first
``nzero`` rows), then the rows that put every Gram block in its cone
(:mod:`.cones`): one PSD triangle cone per block for SOS, second-order cones
of dimension 3 plus linear links for SDSOS, linear inequalities for DSOS,
and a nonnegative variable for every 1 x 1 block. The cones are listed as
plain data (``ConicProblem.cones``, in row order); the solver modules turn
them into solver objects. Auxiliary variables of DSOS/SDSOS blocks are
columns after the program's variables (and after the margin variable).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..poly import Polynomial, polynomial_sum
from .cones import ConeRows, check_cone, gram_rows
from .gram import GramBlock

__all__ = ["ConicProblem", "compile_program"]

# A coefficient row with no decision variables and a constant this large
# cannot be matched: the identity is inconsistent whatever the solver does.
_INCONSISTENT = 1e-12


@dataclass
class ConicProblem:
    """Sparse conic data of a compiled program.

    Attributes
    ----------
    q : ndarray, shape (N,)
        Linear objective (always minimised; a maximisation is negated).
    A : scipy.sparse.csc_array, shape (R, N)
    b : ndarray, shape (R,)
    cones : list of (str, int)
        ``("zero", rows)``, ``("nonneg", rows)``, ``("soc", dim)`` and
        ``("psd", side)`` in row order. The first zero cone holds the
        ``nzero`` identity rows; a second one the links of SDSOS blocks.
    objective_sign : float
        +1 for minimisation, -1 for maximisation: ``user objective = sign * q'x + offset``.
    objective_offset : float
    nzero : int
        Number of equality rows.
    inconsistent : list of str
        Constraints with a coefficient identity no variable can satisfy
        (e.g. an odd top-degree term nothing cancels); the problem is then
        infeasible without calling a solver.
    blocks : list of GramBlock
    cone : {"sos", "sdsos", "dsos"}
        The cone every Gram block of side >= 2 was constrained to.
    margin_column : int or None
        Column of the margin variable t of ``maximize_gram_margin``.
    program_columns : int
        The leading columns that are the program's decision variables (the
        margin and the auxiliary variables of DSOS/SDSOS blocks follow).
    """

    q: np.ndarray
    A: sp.csc_array
    b: np.ndarray
    cones: list[tuple[str, int]]
    objective_sign: float
    objective_offset: float
    nzero: int
    inconsistent: list[str] = field(default_factory=list)
    blocks: list[GramBlock] = field(default_factory=list)
    cone: str = "sos"
    margin_column: int | None = None
    program_columns: int = 0

    @property
    def nvars(self) -> int:
        """Number of decision variables N."""
        return self.A.shape[1]


def _identity_triplets(poly):
    """Triplets of ``C[:, 1:]``, the right-hand side ``-C[:, 0]`` and which
    rows hold a decision variable, from the polynomial's own triplets."""
    rows, cols, vals = poly.triplets()
    const = cols == 0
    b = np.zeros(poly.nterms)
    b[rows[const]] = -vals[const]
    var = ~const
    has_var = np.zeros(poly.nterms, dtype=bool)
    has_var[rows[var]] = True
    return rows[var], cols[var] - 1, vals[var], b, has_var


def _identity(c) -> Polynomial:
    """``certified - s_0``, with ``s_0`` the sum of the constraint's Gram blocks."""
    if not c.cliques:
        return c.certified - c.gram.polynomial()
    return polynomial_sum([c.certified] + [-blk.polynomial() for blk in c.s0_blocks])


def compile_program(program, cone: str | None = None) -> ConicProblem:
    """Build the conic data of an :class:`~sosccm.sos.program.SOSProgram`.

    Parameters
    ----------
    program : SOSProgram
    cone : {"sos", "sdsos", "dsos"}, optional
        The cone of the Gram blocks; default the program's ``cone``.
    """
    n = program.nvars
    identities = [(c.name, _identity(c)) for c in program.constraints]
    identities += [(e.name, p) for e in program.equalities for p in e.polynomials]
    # Every row of A as triplets, assembled by one sparse construction at
    # the end: the zero cone (identities), then the Gram cones' rows.
    t_rows, t_cols, t_vals, rhs, inconsistent = [], [], [], [], []
    nrows = 0
    for name, poly in identities:
        r, c, v, b, has_var = _identity_triplets(poly)
        if np.any(np.abs(b[~has_var]) > _INCONSISTENT):
            inconsistent.append(name)
        renumber = np.cumsum(has_var) - 1
        t_rows.append(nrows + renumber[r])
        t_cols.append(c)
        t_vals.append(v)
        rhs.append(b[has_var])
        nrows += int(has_var.sum())
    nzero = nrows
    b_eq = np.concatenate(rhs) if rhs else np.zeros(0)

    margin = program.gram_margin_cap is not None
    cone = check_cone(cone if cone is not None else getattr(program, "cone", "sos"))
    # With a margin objective, one extra variable t (column n) enters every
    # Gram cone as Q - t I, is capped by t <= cap and is maximised; the
    # auxiliary variables of DSOS/SDSOS blocks come after it.
    margin_col = n if margin else None
    aux = n + 1 if margin else n
    blocks = [blk for c in program.constraints for blk in c.s0_blocks]
    blocks += [blk for c in program.constraints for _, blk in c.multipliers]
    blocks += list(program.free_blocks)
    parts = {kind: ConeRows() for kind in ("zero", "nonneg", "soc", "psd")}
    single = [blk for blk in blocks if blk.size == 1]
    idx = np.array([blk.offset for blk in single], dtype=np.int64)
    nonneg = parts["nonneg"]
    nonneg.add(np.arange(idx.size), idx, -np.ones(idx.size))
    if margin:
        nonneg.add(np.arange(idx.size), np.full(idx.size, n), np.ones(idx.size))
        # 0 <= t <= cap: a negative t would pass off indefinite Gram
        # matrices, i.e. an infeasible program, as solved.
        nonneg.add([idx.size, idx.size + 1], [n, n], [1.0, -1.0])
    nonneg.nrows = idx.size + (2 if margin else 0)
    cap_row = idx.size
    for blk in blocks:
        if blk.size > 1:
            aux += gram_rows(cone, blk.size, blk.offset, aux, margin_col, parts)
    cones = [("zero", nzero)]
    cone_rhs = []
    for kind in ("zero", "nonneg", "soc", "psd"):
        part = parts[kind]
        for rows_, cols_, vals_ in zip(part.rows, part.cols, part.vals, strict=True):
            t_rows.append(nrows + rows_)
            t_cols.append(cols_)
            t_vals.append(vals_)
        if kind == "nonneg" and margin:
            cone_rhs.append((nrows + cap_row, program.gram_margin_cap))
        if kind in ("zero", "nonneg"):
            cones.append((kind, part.nrows))
        else:
            cones.extend((kind, dim) for dim in part.dims)
        nrows += part.nrows
    n_all = aux
    A = sp.csc_array(
        (
            np.concatenate(t_vals) if t_vals else np.zeros(0),
            (
                np.concatenate(t_rows) if t_rows else np.zeros(0, dtype=np.int64),
                np.concatenate(t_cols) if t_cols else np.zeros(0, dtype=np.int64),
            ),
        ),
        shape=(nrows, n_all),
    )
    b = np.zeros(nrows)
    b[:nzero] = b_eq
    for row, value in cone_rhs:
        b[row] = value

    q = np.zeros(n_all)
    sign, offset = 1.0, 0.0
    if margin:
        q[n], sign = -1.0, -1.0
    if program.objective is not None:
        obj = program.objective
        _, cols, vals = obj.triplets()
        row = np.bincount(cols, weights=vals, minlength=max(obj.ncols, 1 + n))
        if margin:
            # maximise t - penalty: minimise -t + penalty
            q[:n], offset = row[1:], -row[0]
        else:
            sign = -1.0 if program.sense == "maximize" else 1.0
            q[:n], offset = sign * row[1:], row[0]
    return ConicProblem(
        q=q,
        A=A,
        b=b,
        cones=[c for c in cones if c[1] > 0],
        objective_sign=sign,
        objective_offset=offset,
        nzero=nzero,
        inconsistent=inconsistent,
        blocks=blocks,
        cone=cone,
        margin_column=margin_col,
        program_columns=n,
    )
