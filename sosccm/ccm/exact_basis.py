"""Exact parametrisation of (W, rho) when linear conditions must hold exactly.

Two kinds of linear condition on the coefficients of W(x) and rho(x) cannot
be left to the solver's floating point, because the verifier checks them in
exact arithmetic:

* ``dW/dx B = 0`` when B is not constant and axis-aligned (the Killing
  condition of Manchester & Slotine, TAC 2017);
* the cancellation of the top-degree terms of a condition matrix whose
  degree is odd (a quadratic f makes ``d_f W - A W - W A'`` of degree
  ``deg W + 1``): no sum of squares has an odd top degree, so those terms
  must vanish, and a residual of 1e-16 there is not absorbable.

Both form a homogeneous system ``L c = 0`` on the coefficient vector ``c``
of (W, rho) in user coordinates. Its null space is computed in rationals,
``c = N xi``, and the program searches ``xi``; the certified metric is
``N xi`` evaluated exactly, so the conditions hold to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import comb

import numpy as np
import scipy.sparse as sp

from ..exact.poly import add_into, diff, mul
from ..poly import PolyMatrix, Polynomial, jacobian, monomials_up_to
from ..sos.newton import gram_basis, rows_in
from .conditions import killing_residuals

__all__ = [
    "Layout",
    "MetricBasis",
    "fixpoint",
    "killing_rows",
    "rational_null_space",
    "rational_null_space_of_matrix",
    "structural_rows",
    "with_rho_corner",
]


def _embed(local: np.ndarray, variables: tuple[str, ...], states: tuple[str, ...]) -> np.ndarray:
    out = np.zeros((local.shape[0], len(states)), dtype=np.int64)
    for k, v in enumerate(variables):
        out[:, states.index(v)] = local[:, k]
    return out


@dataclass(frozen=True)
class MetricBasis:
    """Rational basis of admissible ``(W, rho)`` coefficient vectors.

    Attributes
    ----------
    layout : Layout
        Which coefficient is which.
    vectors : list of dict of int to Fraction
        Sparse null-space basis vectors.
    """

    layout: Layout
    vectors: list[dict[int, Fraction]]

    @property
    def states(self) -> tuple[str, ...]:
        """State names."""
        return self.layout.states

    @property
    def w_monomials(self) -> np.ndarray:
        """Monomials of every entry of W, shape (T, n)."""
        return self.layout.w_monomials

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """Upper-triangle entries of W in coefficient order."""
        return self.layout.pairs

    @property
    def rho_monomials(self) -> np.ndarray | None:
        """Monomials of rho, or None without rho."""
        return self.layout.rho_monomials

    @property
    def nw(self) -> int:
        """Number of W coefficients."""
        return len(self.pairs) * self.w_monomials.shape[0]

    def size(self) -> int:
        """Length of the coefficient vector."""
        return self.layout.size

    def split(self, coeffs) -> tuple[list[list], list | None]:
        """Per-entry W coefficients and rho coefficients of a full vector."""
        t = self.w_monomials.shape[0]
        w = [list(coeffs[p * t : (p + 1) * t]) for p in range(len(self.pairs))]
        rho = None if self.rho_monomials is None else list(coeffs[self.nw :])
        return w, rho

    def assemble(self, coeffs) -> tuple[PolyMatrix, Polynomial | None]:
        """Float (W, rho) from a coefficient vector."""
        states, n = self.states, len(self.states)
        w, rho = self.split(np.asarray(coeffs, dtype=float))
        entries = [[Polynomial.zero(states) for _ in range(n)] for _ in range(n)]
        for p, (i, j) in enumerate(self.pairs):
            entries[i][j] = entries[j][i] = Polynomial(states, self.w_monomials, np.array(w[p]))
        r = None if rho is None else Polynomial(states, self.rho_monomials, np.array(rho))
        return PolyMatrix(entries, states), r

    def matrix(self) -> sp.csr_array:
        """The basis as a float matrix N (coefficients x vectors), ``c = N xi``."""
        rows = [k for vec in self.vectors for k in vec]
        cols = [j for j, vec in enumerate(self.vectors) for _ in vec]
        vals = [float(v) for vec in self.vectors for v in vec.values()]
        return sp.csr_array((vals, (rows, cols)), shape=(self.size(), len(self.vectors)))

    def combine(self, xi: np.ndarray) -> list[Fraction]:
        """Exact coefficient vector ``N xi`` (the floats ``xi`` read exactly)."""
        total = [Fraction(0)] * self.size()
        for vec, value in zip(self.vectors, xi, strict=True):
            if value == 0.0:
                continue
            f = Fraction(float(value))
            for k, v in vec.items():
                total[k] += f * v
        return total


def _symbolic(states, w_monomials, pairs, rho_monomials):
    """W and rho with one decision column per coefficient."""
    n = len(states)
    t = w_monomials.shape[0]
    total = len(pairs) * t + (0 if rho_monomials is None else rho_monomials.shape[0])
    entries = [[None] * n for _ in range(n)]
    for p, (i, j) in enumerate(pairs):
        cols = 1 + p * t + np.arange(t)
        c = sp.csr_array((np.ones(t), (np.arange(t), cols)), shape=(t, 1 + total))
        entries[i][j] = entries[j][i] = Polynomial(states, w_monomials, c)
    for i in range(n):
        for j in range(n):
            if entries[i][j] is None:  # a structural zero of metric.sparsity
                entries[i][j] = Polynomial.zero(states, 1 + total)
    rho = None
    if rho_monomials is not None:
        r = rho_monomials.shape[0]
        cols = 1 + len(pairs) * t + np.arange(r)
        rho = Polynomial(
            states,
            rho_monomials,
            sp.csr_array((np.ones(r), (np.arange(r), cols)), shape=(r, 1 + total)),
        )
    return PolyMatrix(entries, states), rho


def _rows_of(poly: Polynomial, keep) -> list[dict[int, Fraction]]:
    c = poly.coeffs.tocoo()
    rows = []
    for r in np.nonzero(keep)[0]:
        mask = (c.row == r) & (c.col >= 1)
        if np.any(mask):
            rows.append(
                {
                    int(k) - 1: Fraction(float(v))
                    for k, v in zip(c.col[mask], c.data[mask], strict=True)
                }
            )
    return rows


def _odd_top_rows(G: PolyMatrix) -> list[dict[int, Fraction]]:
    """Coefficient rows of the top-degree terms when the top degree is odd."""
    top = G.degree
    if top <= 0 or top % 2 == 0:
        return []
    rows = []
    for i in range(G.shape[0]):
        for j in range(i, G.shape[1]):
            e = G.entries[i, j]
            rows += _rows_of(e, e.exponents.sum(axis=1) == top)
    return rows


def _in_range(row: dict[int, Fraction], by_coeff: dict[int, list[tuple[int, Fraction]]]) -> bool:
    """Whether ``row . N != 0`` for some null-space vector (``N`` by coefficient)."""
    dots: dict[int, Fraction] = {}
    for k, v in row.items():
        for vec, w in by_coeff.get(k, ()):
            dots[vec] = dots.get(vec, Fraction(0)) + v * w
    return any(d != 0 for d in dots.values())


def _by_coefficient(vectors: list[dict[int, Fraction]]) -> dict[int, list[tuple[int, Fraction]]]:
    out: dict[int, list[tuple[int, Fraction]]] = {}
    for idx, vec in enumerate(vectors):
        for k, v in vec.items():
            out.setdefault(k, []).append((idx, v))
    return out


# Unit roundoff of binary64; the dot-product error bound below is in its units.
_UNIT_ROUNDOFF = 2.0**-53


@dataclass(frozen=True)
class _TermRows:
    """Every term of ``y' G y`` as a row over the coefficient vector, plus its constant.

    ``matrix`` holds the rows in floats, which are the exact dyadic values
    the rows have as Fractions (both come from the same binary64 numbers).
    """

    matrix: sp.csr_array
    const: np.ndarray

    @classmethod
    def of(cls, p: Polynomial) -> _TermRows:
        c = sp.csr_array(p.coeffs)
        return cls(sp.csr_array(c[:, 1:]), c[:, [0]].toarray().reshape(-1))

    def row(self, t: int) -> dict[int, Fraction]:
        """Row ``t`` in exact rationals."""
        lo, hi = self.matrix.indptr[t], self.matrix.indptr[t + 1]
        return {
            int(k): Fraction(float(v))
            for k, v in zip(self.matrix.indices[lo:hi], self.matrix.data[lo:hi], strict=True)
            if v
        }


class _NullSpaceTest:
    """Decides exactly whether ``row . N != 0``, with a rigorous float filter first.

    ``row . N`` is computed in floats together with ``|row| . |N|``. A float
    dot product of m terms, with the entries of N rounded once, is within
    ``(m + 2) u |row| . |N|`` of the exact value (Higham, Accuracy and
    Stability of Numerical Algorithms, Sec. 3.1), so a float result above
    twice that bound proves the exact value nonzero, and an empty overlap
    of the supports proves it zero. Only rows in between (exact
    cancellation, typically) are decided in Fractions.
    """

    def __init__(self, vectors: list[dict[int, Fraction]], size: int):
        self.vectors = vectors
        rows = [k for vec in vectors for k in vec]
        cols = [c for c, vec in enumerate(vectors) for _ in vec]
        vals = [float(v) for vec in vectors for v in vec.values()]
        self.N = sp.csc_array((vals, (rows, cols)), shape=(size, len(vectors)))
        self._by_coeff = None

    def moves(self, terms: _TermRows) -> np.ndarray:
        """Per term: whether some admissible coefficient vector changes it."""
        R = terms.matrix
        out = np.zeros(R.shape[0], dtype=bool)
        if R.nnz == 0 or self.N.shape[1] == 0:
            return out
        dots = sp.csr_array(R @ self.N)
        bounds = sp.csr_array(abs(R) @ abs(self.N))
        per_row = np.diff(R.indptr)
        factor = 2.0 * (float(per_row.max()) + 2.0) * _UNIT_ROUNDOFF
        certain = sp.csr_array(abs(dots) - bounds * factor)
        certain.data = (certain.data > 0).astype(float)
        out = np.asarray(certain.sum(axis=1)).reshape(-1) > 0
        overlap = np.diff(bounds.indptr) > 0
        for t in np.flatnonzero(overlap & ~out):
            out[t] = _in_range(terms.row(int(t)), self.by_coefficient())
        return out

    def by_coefficient(self) -> dict[int, list[tuple[int, Fraction]]]:
        """The null-space vectors indexed by coefficient (built on first use)."""
        if self._by_coeff is None:
            self._by_coeff = _by_coefficient(self.vectors)
        return self._by_coeff


def _unreached(exponents: np.ndarray, basis: np.ndarray, extra: np.ndarray | None) -> np.ndarray:
    """Which rows of ``exponents`` no pair ``basis_i + basis_j`` and no ``extra`` row gives."""
    i, j = np.triu_indices(basis.shape[0])
    reach = [basis[i] + basis[j]]
    if extra is not None and extra.shape[0]:
        reach.append(extra)
    return ~rows_in(exponents, np.vstack(reach))


class ExactRows:
    """Exact rows of the terms of ``y' T' P(x) T y`` for a W-only contraction condition.

    ``P = d_f W - A W - W A' - 2 rate W`` (forms bperp and analysis) with the
    exact drift ``f`` (rational fits), ``x = center + halfwidth z``; the row
    of a term ``z^a y^b`` holds its coefficient per W coefficient of the
    layout, computed in Fractions (the verifier's arithmetic), once per
    coefficient and on first use.
    """

    def __init__(self, layout: Layout, f, T, rate: Fraction, center, halfwidth):
        self.layout, self.T, self.rate = layout, T, Fraction(rate)
        self.center = [Fraction(float(c)) for c in center]
        self.halfwidth = [Fraction(float(h)) for h in halfwidth]
        n = len(layout.states)
        self.f = [
            {tuple(e): Fraction(c) for e, c in zip(p.exponents, p.coefficients, strict=True) if c}
            for p in f
        ]
        self.A = [[diff(fi, k) for k in range(n)] for fi in self.f]
        self._table: dict[tuple[int, ...], dict[int, Fraction]] | None = None

    def row(self, exponent: tuple[int, ...]) -> dict[int, Fraction]:
        """The exact row of the term with this exponent (states, then y)."""
        if self._table is None:
            self._table = self._build()
        return dict(self._table.get(exponent, {}))

    def _build(self) -> dict[tuple[int, ...], dict[int, Fraction]]:
        layout, T = self.layout, self.T
        n, k = len(layout.states), len(T[0])
        t = layout.w_monomials.shape[0]
        table: dict[tuple[int, ...], dict[int, Fraction]] = {}
        for p, (i, j) in enumerate(layout.pairs):
            for a, m in enumerate(layout.w_monomials):
                col = p * t + a
                mono = {tuple(int(v) for v in m): Fraction(1)}
                P = [[{} for _ in range(n)] for _ in range(n)]
                entries = [(i, j)] if i == j else [(i, j), (j, i)]
                for r, c in entries:
                    # d_f E - 2 rate E at (r, c)
                    for l_ in range(n):
                        add_into(P[r][c], mul(self.f[l_], diff(mono, l_)))
                    add_into(P[r][c], mono, -2 * self.rate)
                    # -(A E)_{q, c} = -A_{q, r} x^m; -(E A')_{r, q} = -A_{q, c} x^m
                    for q in range(n):
                        if self.A[q][r]:
                            add_into(P[q][c], mul(self.A[q][r], mono), -1)
                        if self.A[q][c]:
                            add_into(P[r][q], mul(self.A[q][c], mono), -1)
                for u in range(k):
                    for v in range(k):
                        acc: dict = {}
                        for r in range(n):
                            if T[r][u] == 0:
                                continue
                            for c in range(n):
                                if T[c][v] != 0 and P[r][c]:
                                    add_into(acc, P[r][c], T[r][u] * T[c][v])
                        if not acc:
                            continue
                        ey = [0] * k
                        ey[u] += 1
                        ey[v] += 1
                        for e, coef in _scaled(acc, self.center, self.halfwidth).items():
                            key = e + tuple(ey)
                            row = table.setdefault(key, {})
                            value = row.get(col, Fraction(0)) + coef
                            if value:
                                row[col] = value
                            else:
                                row.pop(col, None)
        return table


def _scaled(p: dict, center, halfwidth) -> dict:
    """``p(center + halfwidth z)`` exactly."""
    out: dict = {(0,) * len(center): Fraction(0)} if not p else {}
    for e, coef in p.items():
        terms = [((), coef)]
        for i, d in enumerate(e):
            c, h = center[i], halfwidth[i]
            factors = [
                (jj, comb(d, jj) * c ** (d - jj) * h**jj)
                for jj in range(d + 1)
                if c != 0 or jj == d
            ]
            terms = [(tt + (jj,), v * w) for tt, v in terms for jj, w in factors]
        for tt, v in terms:
            out[tt] = out.get(tt, 0) + v
    return {e: c for e, c in out.items() if c}


def fixpoint(
    conditions: dict[str, tuple[Polynomial, int, np.ndarray | None]],
    rows: list,
    size: int,
    restrict: dict[str, np.ndarray] | None = None,
    exact_rows: dict[str, ExactRows] | None = None,
) -> tuple[list, list, dict[str, np.ndarray], bool]:
    """Alternate Gram bases and exact cancellation rows until neither changes.

    Parameters
    ----------
    conditions : dict
        ``name -> (y' G y, number of y variables, multiplier support)``, with
        ``y' G y`` affine in the coefficient vector of (W, rho) and the
        multiplier support (exponent rows the S-procedure terms can produce,
        None for a global problem).
    rows : list
        Exact rows already imposed.
    size : int
        Length of the coefficient vector.
    restrict : dict, optional
        Facially reduced bases: the Gram basis of a condition is intersected
        with ``restrict[name]``.
    exact_rows : dict, optional
        Per condition, the exact row of a term (:class:`ExactRows`), used
        instead of the float row of ``y' G y``: when G's float coefficients
        are roundings (fitted dynamics scaled by a non-dyadic halfwidth),
        a null space of the float rows leaves the exact term at 1e-35, which
        the verifier rightly cannot absorb.

    Returns
    -------
    rows, vectors, bases, added
        All rows, the null-space basis, the Gram basis of each condition and
        whether any cancellation row was added here.

    Notes
    -----
    A term of ``y' G y`` that no product of two Gram basis monomials reaches
    and no multiplier term produces can only vanish, and must vanish
    exactly: left to the solver it vanishes to 1e-9, a residual the verifier
    cannot absorb. Imposing it shrinks the structural support, which can
    shrink the Newton-polytope basis, which can strand further terms.
    """
    terms = {name: _TermRows.of(qf) for name, (qf, _, _) in conditions.items()}
    added = False
    # Terms imposed by their exact rows: the float test may still see them
    # move (the float row is only near the exact one), so they are not redone.
    done: set[tuple[str, tuple[int, ...]]] = set()
    while True:
        vectors = rational_null_space(rows, size)
        test = _NullSpaceTest(vectors, size)
        bases, new = {}, []
        for name, (qf, naux, extra) in conditions.items():
            term = terms[name]
            moves = test.moves(term)
            live = (term.const != 0) | moves
            support = qf.exponents[live]
            if extra is not None and extra.shape[0]:
                support = np.vstack([support, extra])
            basis = gram_basis(support, naux)
            if restrict and name in restrict and basis.shape[0]:
                basis = basis[rows_in(basis, restrict[name])]
            bases[name] = basis
            stranded = moves & _unreached(qf.exponents, basis, extra)
            exact = (exact_rows or {}).get(name)
            for t in np.flatnonzero(stranded):
                key = (name, tuple(int(v) for v in qf.exponents[t]))
                if key in done:
                    continue
                row = None if exact is None else exact.row(key[1])
                if exact is not None:
                    done.add(key)
                if row is None:
                    new.append(term.row(int(t)))
                elif row:  # an empty exact row: the term does not depend on W at all
                    new.append(row)
        if not new:
            return rows, vectors, bases, added
        rows, added = rows + new, True


@dataclass(frozen=True)
class Layout:
    """Coefficient layout of (W, rho): W's monomials per upper entry, then rho's."""

    states: tuple[str, ...]
    w_monomials: np.ndarray
    pairs: list[tuple[int, int]]
    rho_monomials: np.ndarray | None

    @classmethod
    def of(cls, states, depends_on, degree, rho_on, rho_degree, zeros=()) -> Layout:
        """The layout of W of ``degree`` in ``depends_on`` and rho (None: no rho).

        ``zeros``: upper entries ``(i, j)`` of W that are structurally zero
        (``metric.sparsity``); they get no coefficients.
        """
        n = len(states)
        w_mon = _embed(monomials_up_to(len(depends_on), degree), depends_on, states)
        rho_mon = (
            None
            if rho_on is None
            else _embed(monomials_up_to(len(rho_on), rho_degree), rho_on, states)
        )
        zeros = {tuple(sorted(p)) for p in zeros}
        pairs = [(i, j) for j in range(n) for i in range(j + 1) if (i, j) not in zeros]
        return cls(tuple(states), w_mon, pairs, rho_mon)

    @property
    def size(self) -> int:
        """Length of the coefficient vector."""
        return len(self.pairs) * self.w_monomials.shape[0] + (
            0 if self.rho_monomials is None else self.rho_monomials.shape[0]
        )

    def symbolic(self) -> tuple[PolyMatrix, Polynomial | None]:
        """W and rho with one decision column per coefficient (user coordinates)."""
        return _symbolic(self.states, self.w_monomials, self.pairs, self.rho_monomials)


def with_rho_corner(W: PolyMatrix, rho: Polynomial | None) -> PolyMatrix:
    """``blockdiag(W, rho)`` (a zero corner without rho): (W, rho) as one matrix."""
    n = W.shape[0]
    zero = Polynomial.zero(W.variables, W.entries[0, 0].ncols)
    raw = [
        [W.entries[i, j] if i < n and j < n else zero for j in range(n + 1)] for i in range(n + 1)
    ]
    if rho is not None:
        raw[n][n] = rho
    return PolyMatrix(raw, W.variables)


def killing_rows(system, W: PolyMatrix) -> list[dict[int, Fraction]]:
    """Exact rows of ``dW/dx B = 0`` on every entry of the symbolic ``W``.

    One row per term of each upper entry of the Killing residuals
    ``d_{b_j} W - (db_j/dx) W - W (db_j/dx)'`` (:func:`killing_residuals`).
    """
    rows = []
    for residual in killing_residuals(W, system.B):
        for i in range(W.shape[0]):
            for j in range(i, W.shape[0]):
                e = residual.entries[i, j]
                rows += _rows_of(e, np.ones(e.nterms, dtype=bool))
    return rows


def structural_rows(
    system, W: PolyMatrix, rho, congruence: np.ndarray, structural: bool, killing=None
) -> list:
    """Exact rows of the input-direction condition (unless structural) and of odd top degrees.

    Computed in user coordinates, where the Killing condition is checked and
    where the top-degree part of a condition is the same as in any affinely
    scaled coordinates. ``killing`` is the list of rows of the form's
    input-direction condition (default: ``dW/dx B = 0`` on all of W,
    :func:`killing_rows`); it is used only when not ``structural``.
    """
    states = system.states
    rows = []
    if not structural:
        rows += killing_rows(system, W) if killing is None else list(killing)
    A = jacobian(system.f, states)
    AW = A @ W
    P = W.lie_derivative(system.f) - AW - AW.T
    if rho is not None and system.ninputs:
        P = P + (system.B @ system.B.T) * rho
    elif rho is not None:
        # No inputs with a multiplier: form transverse, whose rho multiplies f f'.
        flow = PolyMatrix([[fi] for fi in system.f], states)
        P = P + (flow @ flow.T) * rho
    T = PolyMatrix.from_numbers(congruence, states)
    rows += _odd_top_rows(T.T @ P @ T)
    rows += _odd_top_rows(W)
    return rows


def rational_null_space_of_matrix(M: np.ndarray) -> list[list[Fraction]]:
    """Exact rational null space of a float matrix (entries read exactly).

    Returns the basis as an ``(ncols, k)`` matrix of Fractions, one column
    per vector. Used for the B-perp congruence of a constant B: the
    certificate carries these rationals, so ``B' T = 0`` holds exactly for
    the verifier even when the ratios of B's entries are not binary
    fractions (B = (0.1, 0.3)': its null vector (-3, 1) read from floats is
    not a float vector).
    """
    rows = [
        {k: Fraction(float(v)) for k, v in enumerate(row) if v != 0} for row in np.atleast_2d(M)
    ]
    basis = rational_null_space(rows, M.shape[1])
    return [[vec.get(k, Fraction(0)) for vec in basis] for k in range(M.shape[1])]


def rational_null_space(rows: list[dict[int, Fraction]], ncols: int) -> list[dict[int, Fraction]]:
    """Exact basis of ``{c : row . c = 0 for every row}``.

    The basis is the canonical one of the row space: with the pivots at the
    leading columns of the reduced row echelon form ``R``, one vector per
    free column ``f``, ``e_f - sum_p R[p, f] e_p``. It depends on the row
    space only, so the order of the rows and the way they are eliminated do
    not change a single bit of it.

    Most rows of a CCM program say that one coefficient is zero, and each
    such zero can turn further rows into single entries. That cascade is
    found first, on column indices alone (:func:`_forced_zeros`); only the
    rows that remain go through sparse Gauss-Jordan elimination in rationals.
    """
    zeros = _forced_zeros(rows)
    rest = []
    for original in rows:
        row = {k: v for k, v in original.items() if v and k not in zeros}
        if row:
            rest.append(row)
    pivots = _reduced_echelon(rest)
    basis = []
    for free in (c for c in range(ncols) if c not in pivots and c not in zeros):
        vec = {free: Fraction(1)}
        for col, row in pivots.items():
            if free in row:
                vec[col] = -row[free]
        basis.append(vec)
    return basis


def _forced_zeros(rows: list[dict[int, Fraction]]) -> set[int]:
    """Columns that the rows force to zero through chains of single-entry rows.

    A row with one nonzero entry makes its column zero; striking that column
    from every other row can leave another single entry, and so on. Only
    counts of live entries are tracked, so no rational arithmetic is done.
    """
    live = [{k for k, v in row.items() if v} for row in rows]
    containing: dict[int, list[int]] = {}
    for r, cols in enumerate(live):
        for k in cols:
            containing.setdefault(k, []).append(r)
    zeros: set[int] = set()
    todo = [next(iter(cols)) for cols in live if len(cols) == 1]
    while todo:
        col = todo.pop()
        if col in zeros:
            continue
        zeros.add(col)
        for r in containing.get(col, ()):
            cols = live[r]
            cols.discard(col)
            if len(cols) == 1:
                todo.append(next(iter(cols)))
    return zeros


def _reduced_echelon(rows: list[dict[int, Fraction]]) -> dict[int, dict[int, Fraction]]:
    """Sparse Gauss-Jordan: pivot column -> reduced row with pivot entry 1.

    Each row is reduced by the pivots so far and then pivots at its smallest
    column, so every pivot is a leading column of the row space.
    """
    pivots: dict[int, dict[int, Fraction]] = {}

    def eliminate(row: dict[int, Fraction], col: int, by: dict[int, Fraction]) -> None:
        factor = row[col]
        for k, v in by.items():
            value = row.get(k, Fraction(0)) - factor * v
            if value:
                row[k] = value
            else:
                row.pop(k, None)

    for original in rows:
        row = dict(original)
        for col in [c for c in row if c in pivots]:
            if col in row:
                eliminate(row, col, pivots[col])
        if not row:
            continue
        col = min(row)
        inv = 1 / row[col]
        row = {k: v * inv for k, v in row.items()}
        # Keep every stored row free of the new pivot column.
        for other in pivots.values():
            if col in other:
                eliminate(other, col, row)
        pivots[col] = row
    return pivots
