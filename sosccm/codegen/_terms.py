"""Exact polynomial terms and the monomial tables of a generated module.

The generated code evaluates a group of polynomials (for instance every
entry of W together with every entry of dW/dx) as ``monomials @ C``: one
monomial vector per state, one constant coefficient matrix per group. This
module builds those tables from exact rational coefficients, so derivatives
are taken before anything is rounded to a float.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction

from sosccm.errors import CertificateError

__all__ = [
    "Exponent",
    "Terms",
    "MonomialTable",
    "derivative",
    "monomial_table",
    "monomial_runs",
    "coefficient_triplets",
    "to_float",
]

Exponent = tuple[int, ...]
Terms = dict[Exponent, Fraction]


def derivative(terms: Terms, k: int) -> Terms:
    """Differentiate exact terms with respect to variable `k`.

    Parameters
    ----------
    terms : dict
        Map from exponent tuple to non-zero `Fraction` coefficient.
    k : int
        Index of the variable.

    Returns
    -------
    dict
        The terms of the partial derivative, without zero coefficients.
    """
    out: Terms = {}
    for exponent, coefficient in terms.items():
        power = exponent[k]
        if power == 0:
            continue
        lowered = exponent[:k] + (power - 1,) + exponent[k + 1 :]
        out[lowered] = out.get(lowered, Fraction(0)) + power * coefficient
    return {e: c for e, c in out.items() if c != 0}


def _order_key(exponent: Exponent) -> tuple[int, tuple[int, ...]]:
    # Graded, then lexicographic with the first variable largest:
    # 1, x0, x1, ..., x0^2, x0 x1, ...
    return (sum(exponent), tuple(-e for e in exponent))


@dataclass(frozen=True)
class MonomialTable:
    """Ordered monomials of a group, closed under taking a parent.

    Row 0 is the constant monomial. Every other row ``r`` is the product of
    the row ``parents[r - 1]`` (one degree lower) and the variable
    ``variables[r - 1]``, so all monomials follow from one multiplication
    each. Rows are sorted by degree; the rows of degree ``d >= 1`` are
    ``bounds[d - 1] <= r < bounds[d]``.

    Parameters
    ----------
    exponents : tuple of tuple of int
        The monomials, in row order.
    parents : tuple of int
        Parent row of rows ``1..T-1``.
    variables : tuple of int
        Variable multiplied onto the parent, for rows ``1..T-1``.
    bounds : tuple of int
        Row boundaries of the degree levels, starting with 1.
    """

    exponents: tuple[Exponent, ...]
    parents: tuple[int, ...]
    variables: tuple[int, ...]
    bounds: tuple[int, ...]

    @property
    def size(self) -> int:
        """Number of monomials (rows)."""
        return len(self.exponents)

    def row(self, exponent: Exponent) -> int:
        """Return the row of `exponent`."""
        return self.exponents.index(exponent)


def monomial_table(columns: Iterable[Terms], nvars: int) -> MonomialTable:
    """Build the closed monomial table covering every term of `columns`.

    Parameters
    ----------
    columns : iterable of dict
        The polynomials of the group, as exact terms.
    nvars : int
        Number of variables (length of every exponent).

    Returns
    -------
    MonomialTable
        The support of `columns` plus the constant monomial, the degree-1
        monomial of every variable that occurs (each product reads its
        variable from that row in planned evaluation, see ``_plan.py``) and
        whatever intermediate monomials the parent chains need.
    """
    support: set[Exponent] = {(0,) * nvars}
    for terms in columns:
        support.update(terms)
    occurring = {k for e in support for k in range(nvars) if e[k]}
    support.update(tuple(int(i == k) for i in range(nvars)) for k in occurring)
    degree = max(sum(e) for e in support)
    # Walk down the degrees so that added parents get their own parents.
    for d in range(degree, 0, -1):
        for exponent in sorted((e for e in support if sum(e) == d), key=_order_key):
            if not any(p in support for _, p in _candidate_parents(exponent)):
                support.add(_candidate_parents(exponent)[0][1])
    exponents = tuple(sorted(support, key=_order_key))
    index = {e: r for r, e in enumerate(exponents)}
    parents: list[int] = []
    variables: list[int] = []
    for exponent in exponents[1:]:
        k, parent = next((k, p) for k, p in _candidate_parents(exponent) if p in index)
        parents.append(index[parent])
        variables.append(k)
    bounds = [1]
    for d in range(1, degree + 1):
        bounds.append(bounds[-1] + sum(1 for e in exponents if sum(e) == d))
    return MonomialTable(exponents, tuple(parents), tuple(variables), tuple(bounds))


def monomial_runs(table: MonomialTable) -> list[tuple[int, int, int, int]]:
    """Split the rows of `table` into blocks computed by one array operation.

    A block is a range of rows of one degree whose parents are consecutive
    rows and whose variable is the same, so that ``mono[r0:r1] =
    mono[p0:p0 + r1 - r0] * x[k]``; for degree 1 (parent: the constant)
    a block is a range of rows whose variables are consecutive, so that
    ``mono[r0:r1] = x[k0:k0 + r1 - r0]``. A dense table of degree ``d`` in
    ``n`` variables needs about ``1 + (d - 1) n`` blocks, whatever its size.

    Parameters
    ----------
    table : MonomialTable

    Returns
    -------
    list of (r0, r1, p0, k)
        Row range, first parent row (0 for degree 1) and variable (the
        first variable for degree 1), in row order, so every block reads
        only rows of earlier blocks.
    """
    runs: list[list[int]] = []
    for d in range(len(table.bounds) - 1):
        lo, hi = table.bounds[d], table.bounds[d + 1]
        for r in range(lo, hi):
            p, k = table.parents[r - 1], table.variables[r - 1]
            if r > lo:
                last = runs[-1]
                size = r - last[0]
                if d == 0 and k == last[3] + size:
                    last[1] = r + 1
                    continue
                if d > 0 and k == last[3] and p == last[2] + size:
                    last[1] = r + 1
                    continue
            runs.append([r, r + 1, p, k])
    return [(r0, r1, p0, k) for r0, r1, p0, k in runs]


def _candidate_parents(exponent: Exponent) -> list[tuple[int, Exponent]]:
    return [
        (k, exponent[:k] + (e - 1,) + exponent[k + 1 :]) for k, e in enumerate(exponent) if e > 0
    ]


def to_float(value: Fraction, what: str) -> float:
    """Round an exact coefficient to the nearest float.

    Raises
    ------
    CertificateError
        If the value is too large for a float.
    """
    try:
        return float(value)
    except OverflowError:
        raise CertificateError(f"{what}: coefficient {value} does not fit in a float") from None


def coefficient_triplets(
    table: MonomialTable, columns: Sequence[Terms], what: str
) -> tuple[list[int], list[int], list[float]]:
    """Sparse (row, column, value) entries of the coefficient matrix.

    Column ``j`` of the matrix holds the coefficients of ``columns[j]`` on
    the monomials of `table`. Entries are listed column by column, rows
    ascending, so the output depends on the polynomials only.

    Parameters
    ----------
    table : MonomialTable
        Monomials covering every column.
    columns : sequence of dict
        Exact terms of each column.
    what : str
        Name of the group, for error messages.

    Returns
    -------
    rows, cols : list of int
    values : list of float
        ``float(Fraction)`` of every non-zero coefficient.
    """
    index = {e: r for r, e in enumerate(table.exponents)}
    rows: list[int] = []
    cols: list[int] = []
    values: list[float] = []
    for j, terms in enumerate(columns):
        for exponent in sorted(terms, key=index.__getitem__):
            value = to_float(terms[exponent], what)
            if value == 0.0:
                continue
            rows.append(index[exponent])
            cols.append(j)
            values.append(value)
    return rows, cols, values
