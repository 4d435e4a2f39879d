"""Exact rational linear algebra: inverse, rank and sparse least-norm solutions."""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

__all__ = [
    "rational_inverse",
    "exact_rank",
    "null_space",
    "LeastNormSolution",
    "least_norm_solve",
]


def rational_inverse(M: Sequence[Sequence[Fraction]]) -> list[list[Fraction]] | None:
    """Exact inverse by Gauss-Jordan elimination (None if singular)."""
    n = len(M)
    aug = [
        [Fraction(v) for v in row] + [Fraction(int(i == j)) for j in range(n)]
        for i, row in enumerate(M)
    ]
    for c in range(n):
        pivot = next((r for r in range(c, n) if aug[r][c] != 0), None)
        if pivot is None:
            return None
        aug[c], aug[pivot] = aug[pivot], aug[c]
        inv = 1 / aug[c][c]
        aug[c] = [v * inv for v in aug[c]]
        for r in range(n):
            if r != c and aug[r][c] != 0:
                factor = aug[r][c]
                aug[r] = [a - factor * b for a, b in zip(aug[r], aug[c], strict=True)]
    return [row[n:] for row in aug]


def exact_rank(M: Sequence[Sequence[Fraction]]) -> int:
    """Return the rank of a rational matrix (exact elimination)."""
    rows = [list(r) for r in M]
    rank = 0
    ncols = len(rows[0]) if rows else 0
    for col in range(ncols):
        pivot = next((r for r in range(rank, len(rows)) if rows[r][col] != 0), None)
        if pivot is None:
            continue
        rows[rank], rows[pivot] = rows[pivot], rows[rank]
        pr = rows[rank]
        for r in range(len(rows)):
            if r != rank and rows[r][col] != 0:
                factor = rows[r][col] / pr[col]
                rows[r] = [a - factor * b for a, b in zip(rows[r], pr, strict=True)]
        rank += 1
    return rank


def null_space(M: Sequence[Sequence[Fraction]], ncols: int) -> list[list[Fraction]]:
    """An exact basis of ``{v : M v = 0}`` as an ``(ncols, k)`` matrix (one column per vector).

    From the reduced row echelon form of ``M``: one vector per free column
    ``c``, ``e_c - sum_p R[p, c] e_pivot(p)``.
    """
    rows = [[Fraction(v) for v in r] for r in M]
    pivots: list[int] = []
    rank = 0
    for col in range(ncols):
        pivot = next((r for r in range(rank, len(rows)) if rows[r][col] != 0), None)
        if pivot is None:
            continue
        rows[rank], rows[pivot] = rows[pivot], rows[rank]
        inv = 1 / rows[rank][col]
        rows[rank] = [v * inv for v in rows[rank]]
        for r in range(len(rows)):
            if r != rank and rows[r][col] != 0:
                factor = rows[r][col]
                rows[r] = [a - factor * b for a, b in zip(rows[r], rows[rank], strict=True)]
        pivots.append(col)
        rank += 1
    free = [c for c in range(ncols) if c not in pivots]
    basis = [[Fraction(0)] * len(free) for _ in range(ncols)]
    for q, c in enumerate(free):
        basis[c][q] = Fraction(1)
        for p, col in enumerate(pivots):
            basis[col][q] = -rows[p][c]
    return basis


@dataclass
class LeastNormSolution:
    """Outcome of :func:`least_norm_solve`.

    Attributes
    ----------
    values : list of Fraction or None
        The solution ``u`` (one value per column), None when inconsistent.
    inconsistent_row : hashable or None
        A row whose equation no ``u`` satisfies (None when solved).
    """

    values: list[Fraction] | None
    inconsistent_row: Hashable | None = None


def _eliminate(
    N: dict[Hashable, dict[Hashable, Fraction]], rhs: dict[Hashable, Fraction]
) -> tuple[list[tuple[Hashable, dict[Hashable, Fraction], Fraction]], set[Hashable]]:
    # Symmetric sparse elimination of a PSD system, pivoting on a nonzero
    # diagonal entry of the row with fewest entries (minimum degree). Returns
    # the pivot rows in elimination order and the rows left without pivot.
    remaining = set(N)
    pivots = []
    while True:
        candidates = [i for i in remaining if N[i].get(i, 0) != 0]
        if not candidates:
            return pivots, remaining
        p = min(candidates, key=lambda i: len(N[i]))
        remaining.discard(p)
        row_p, d = N[p], N[p][p]
        for i in [i for i in row_p if i in remaining]:
            row_i = N[i]
            f = row_i.pop(p) / d
            for j, v in row_p.items():
                if j in remaining:
                    w = row_i.get(j, 0) - f * v
                    if w:
                        row_i[j] = w
                    else:
                        row_i.pop(j, None)
            rhs[i] = rhs.get(i, 0) - f * rhs.get(p, 0)
        pivots.append((p, {j: v for j, v in row_p.items() if j in remaining}, d))


def least_norm_solve(
    columns: Sequence[Mapping[Hashable, Fraction]],
    inverse_weights: Sequence[Fraction],
    rhs: Mapping[Hashable, Fraction],
) -> LeastNormSolution:
    """Solve ``A u = r`` exactly, minimising ``sum_k u_k^2 / rho_k``.

    Parameters
    ----------
    columns : sequence of mapping
        Column ``k`` of ``A`` as ``{row: A[row, k]}`` (sparse).
    inverse_weights : sequence of Fraction
        ``rho_k > 0``: a column with a larger ``rho_k`` is cheaper to use.
    rhs : mapping
        ``{row: r_row}``; rows that appear in no column and not here are
        ``0 = 0``. Every row of the system must appear in a column or here.

    Returns
    -------
    LeastNormSolution

    Notes
    -----
    The minimiser is ``u = D A' y`` with ``D = diag(rho)`` and any ``y``
    solving the normal equations ``(A D A') y = r``. ``A D A'`` is positive
    semidefinite and has the range of ``A``, so ``r`` is attainable iff the
    symmetric elimination leaves no nonzero right-hand side on a row without
    pivot (in a PSD Schur complement a zero diagonal entry means a zero row).
    Everything is exact rational arithmetic on dicts, so the cost follows the
    sparsity of ``A D A'``, not its size.
    """
    N: dict[Hashable, dict[Hashable, Fraction]] = {row: {} for row in rhs}
    for col, rho in zip(columns, inverse_weights, strict=True):
        items = list(col.items())
        for i, ai in items:
            row = N.setdefault(i, {})
            scaled = rho * ai
            for j, aj in items:
                v = row.get(j, 0) + scaled * aj
                if v:
                    row[j] = v
                else:
                    row.pop(j, None)
    b = {i: Fraction(v) for i, v in rhs.items() if v}
    pivots, free = _eliminate(N, b)
    bad = next((i for i in free if b.get(i, 0) != 0), None)
    if bad is not None:
        return LeastNormSolution(None, bad)
    y: dict[Hashable, Fraction] = {}
    for p, row, d in reversed(pivots):
        acc = b.get(p, Fraction(0)) - sum((v * y[j] for j, v in row.items() if j in y), Fraction(0))
        if acc:
            y[p] = acc / d
    values = [
        rho * sum((a * y[i] for i, a in col.items() if i in y), Fraction(0))
        for col, rho in zip(columns, inverse_weights, strict=True)
    ]
    return LeastNormSolution(values)
