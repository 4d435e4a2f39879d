"""Independent re-derivation of the remainder bounds of a fitted trigonometric model.

A certificate for non-polynomial dynamics claims, on a box, that its fitted
polynomials ``p_i`` satisfy ``|f_i - p_i| <= d_i`` and
``|d(f_i - p_i)/dx_j| <= D_ij`` for the true expressions ``f_i`` it stores
as trees (:mod:`sosccm.certificate.expression`). This module checks those
claims from the stored data alone, with its own code: its own tree
differentiation, its own Taylor-model arithmetic and its own bisection, none
of it shared with the synthesis side (``sosccm.ccm.taylor``), so a bug there
cannot certify itself.

Method (``docs/nonpolynomial.md``): on a box ``x = c + h z``, ``z`` in
``[-1, 1]^m``, the difference ``g = f - p`` is enclosed as

    g(c + h z)  in  sum_a C_a z^a + [-R, R],

with Arb balls ``C_a`` (python-flint; rounding is inside the balls) and a
remainder ``R`` collecting truncated terms and the Lagrange remainders of
``sin``/``cos``/``exp``. The fitted polynomial enters exactly: it is
re-expanded about ``c`` in rational arithmetic (:mod:`sosccm.exact.poly`)
before it meets the balls, so nothing of its size is lost to cancellation.
Since ``|z^a| <= 1``, ``sup |g| <= sum_a |C_a| + R`` on the box. A box whose
bound exceeds the claim is bisected; the claim is refuted as soon as a
point value proves ``|g| > claim`` there, and left unconfirmed if the box
budget runs out. Entries whose expression is a polynomial are decided in
exact rational arithmetic.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import flint
import numpy as np

from sosccm.certificate import ExactPolynomial
from sosccm.certificate.expression import FUNCTION_OPS, ExpressionTree
from sosccm.errors import CertificateError
from sosccm.exact.poly import Poly, add, const, diff, from_exact, mul, scale

__all__ = [
    "RemainderEntry",
    "RemainderReport",
    "check_entry_bounds",
    "check_remainders",
    "differentiate",
    "true_drift",
    "true_jacobian",
]

#: Working precision of the verifier's ball arithmetic (bits).
PRECISION = 100
#: Truncation order of the verifier's Taylor models.
ORDER = 6
#: Default number of boxes one entry may use before it counts as unconfirmed.
MAX_BOXES = 3000

_ZERO = flint.arb(0)


@dataclass(frozen=True)
class RemainderEntry:
    """The check of one claimed bound.

    Attributes
    ----------
    name : str
        ``"f[i]"`` (bound ``d_i``) or ``"A[i][j]"`` (bound ``D_ij``).
    claimed : Fraction
        The bound stored in the certificate.
    recomputed : Fraction or None
        The verifier's own rigorous bound of the supremum (the largest box
        bound it accepted), ``<= claimed`` when the entry is confirmed;
        0 for an identically vanishing remainder; None if not confirmed.
    lower : Fraction
        A rigorous lower bound of the supremum (a value proved at a point).
    ok : bool
    boxes : int
        Boxes evaluated.
    message : str
        Why the entry failed (empty when ok).
    """

    name: str
    claimed: Fraction
    recomputed: Fraction | None
    lower: Fraction
    ok: bool
    boxes: int
    message: str = ""

    def to_dict(self) -> dict[str, object]:
        """JSON-able form (numbers as floats, for reports)."""
        return {
            "name": self.name,
            "claimed": float(self.claimed),
            "recomputed": None if self.recomputed is None else float(self.recomputed),
            "lower": float(self.lower),
            "ok": self.ok,
            "boxes": self.boxes,
            "message": self.message,
        }


@dataclass(frozen=True)
class RemainderReport:
    """Result of :func:`check_remainders`.

    Attributes
    ----------
    ok : bool
        True if every claimed bound was confirmed.
    entries : tuple of RemainderEntry
        Every entry whose remainder is not identically zero.
    exact_zero : int
        Number of entries whose remainder vanishes identically (proved
        exactly; any claimed bound >= 0 holds).
    seconds : float
        Wall time of the check.
    message : str
        The first failure, or a one-line summary.
    """

    ok: bool
    entries: tuple[RemainderEntry, ...] = field(default_factory=tuple)
    exact_zero: int = 0
    seconds: float = 0.0
    message: str = ""

    def to_dict(self) -> dict[str, object]:
        """JSON-able form."""
        return {
            "ok": self.ok,
            "entries": [e.to_dict() for e in self.entries],
            "exact_zero": self.exact_zero,
            "seconds": self.seconds,
            "message": self.message,
        }


def check_remainders(
    true_f: Sequence[ExpressionTree],
    fits: Sequence[ExactPolynomial],
    box: Sequence[tuple[Fraction, Fraction]],
    d: Sequence[Fraction],
    D: Sequence[Sequence[Fraction]],
    *,
    max_boxes: int = MAX_BOXES,
) -> RemainderReport:
    """Check ``|f_i - p_i| <= d_i`` and ``|d(f_i - p_i)/dx_j| <= D_ij`` on a box.

    Parameters
    ----------
    true_f : sequence of ExpressionTree
        The true drift, one tree per state (variables indexed as the states).
    fits : sequence of ExactPolynomial
        The fitted polynomials ``p_i`` in the same variables.
    box : sequence of (Fraction, Fraction)
        ``lo_k <= x_k <= hi_k``, exact, ``lo_k < hi_k``.
    d : sequence of Fraction
        Claimed component bounds, ``>= 0``.
    D : sequence of sequence of Fraction
        Claimed Jacobian bounds, ``n x n``, ``>= 0``.
    max_boxes : int, optional
        Box budget per entry.

    Returns
    -------
    RemainderReport

    Raises
    ------
    CertificateError
        If the shapes disagree, a bound is negative or the box is empty.
    """
    start = time.perf_counter()
    n = len(box)
    _check_shapes(true_f, fits, box, d, D, n)
    entries: list[RemainderEntry] = []
    exact_zero = 0
    with flint.ctx.workprec(PRECISION):
        for i in range(n):
            p = from_exact(fits[i])
            targets = [(f"f[{i}]", true_f[i], p, Fraction(d[i]))]
            for j in range(n):
                targets.append(
                    (f"A[{i}][{j}]", differentiate(true_f[i], j), diff(p, j), Fraction(D[i][j]))
                )
            for name, tree, poly, claimed in targets:
                entry = _check_entry(name, tree, poly, box, claimed, max_boxes)
                if entry is None:
                    exact_zero += 1
                else:
                    entries.append(entry)
    return _report(entries, exact_zero, start)


def _report(entries: list[RemainderEntry], exact_zero: int, start: float) -> RemainderReport:
    """The report of checked entries: the first failure, or the counts."""
    failed = [e for e in entries if not e.ok]
    message = (
        f"{failed[0].name}: {failed[0].message}"
        if failed
        else f"{len(entries)} remainder bounds confirmed, {exact_zero} exactly zero"
    )
    return RemainderReport(
        ok=not failed,
        entries=tuple(entries),
        exact_zero=exact_zero,
        seconds=time.perf_counter() - start,
        message=message,
    )


def check_entry_bounds(
    trees: Sequence[Sequence[ExpressionTree]],
    fits: Sequence[Sequence[ExactPolynomial]],
    box: Sequence[tuple[Fraction, Fraction]],
    bounds: Sequence[Sequence[Fraction]],
    *,
    max_boxes: int = MAX_BOXES,
) -> RemainderReport:
    """Check ``|T_ij - P_ij| <= e_ij`` on a box for a matrix of trees and fits (values only).

    The same models and bisection as :func:`check_remainders`, without the
    derivatives: for a fitted matrix such as a non-polynomial ``Bw``.

    Raises
    ------
    CertificateError
        If the shapes disagree, a bound is negative, a tree uses a variable
        outside the box, or the box is empty.
    """
    start = time.perf_counter()
    n = len(box)
    shape = [len(row) for row in trees]
    if (
        len(fits) != len(trees)
        or len(bounds) != len(trees)
        or any(len(f) != k or len(b) != k for f, b, k in zip(fits, bounds, shape, strict=True))
    ):
        raise CertificateError("remainder: the trees, fits and bounds must have one shape")
    for k, (lo, hi) in enumerate(box):
        if not lo < hi:
            raise CertificateError(f"remainder: box[{k}] is empty or a point")
    entries: list[RemainderEntry] = []
    exact_zero = 0
    with flint.ctx.workprec(PRECISION):
        for i, row in enumerate(trees):
            for j, tree in enumerate(row):
                claimed = Fraction(bounds[i][j])
                if claimed < 0:
                    raise CertificateError(f"remainder: bound [{i}][{j}] is negative")
                if fits[i][j].nvars != n or any(v >= n for v in _tree_indices(tree)):
                    raise CertificateError(f"remainder: entry [{i}][{j}] is not in {n} variables")
                poly = from_exact(fits[i][j])
                entry = _check_entry(f"[{i}][{j}]", tree, poly, box, claimed, max_boxes)
                if entry is None:
                    exact_zero += 1
                else:
                    entries.append(entry)
    return _report(entries, exact_zero, start)


def _check_shapes(true_f, fits, box, d, D, n: int) -> None:
    if len(true_f) != n or len(fits) != n or len(d) != n or len(D) != n:
        raise CertificateError("remainder: need one tree, fit, bound and Jacobian row per state")
    if any(len(row) != n for row in D):
        raise CertificateError("remainder: the Jacobian bounds must be n x n")
    for k, (lo, hi) in enumerate(box):
        if not lo < hi:
            raise CertificateError(f"remainder: box[{k}] is empty or a point")
    for name, value in [*((f"d[{i}]", v) for i, v in enumerate(d)), *_matrix_items(D)]:
        if Fraction(value) < 0:
            raise CertificateError(f"remainder: {name} is negative")
    for i, p in enumerate(fits):
        if p.nvars != n:
            raise CertificateError(f"remainder: fit {i} has {p.nvars} variables, expected {n}")
    for i, tree in enumerate(true_f):
        if any(k >= n for k in _tree_indices(tree)):
            raise CertificateError(f"remainder: tree {i} uses a variable index >= {n}")


def _matrix_items(D):
    return ((f"D[{i}][{j}]", v) for i, row in enumerate(D) for j, v in enumerate(row))


def _check_entry(name, tree, poly, box, claimed, max_boxes) -> RemainderEntry | None:
    """Check one claim; None if the remainder is identically zero."""
    if tree is None or _is_polynomial_tree(tree):
        difference = add(_tree_polynomial(tree, len(box)), scale(poly, -1))
        if not difference:
            return None
        tree, poly = None, difference
    else:
        poly = scale(poly, -1)
    return _Bisection(name, tree, poly, box, claimed, max_boxes).run()


# ---------------------------------------------------------------------------
# trees: derivative, polynomial conversion, float evaluation


def differentiate(tree: ExpressionTree | None, j: int) -> ExpressionTree | None:
    """Derivative of a tree in ``x_j``; None stands for the zero function."""
    if tree is None or tree.op in ("const", "pi"):
        return None
    if tree.op == "var":
        return ExpressionTree.const(1) if tree.index == j else None
    if tree.op == "add":
        return _sum([differentiate(a, j) for a in tree.args])
    if tree.op == "mul":
        terms = []
        for k, a in enumerate(tree.args):
            da = differentiate(a, j)
            if da is not None:
                terms.append(_product([*tree.args[:k], da, *tree.args[k + 1 :]]))
        return _sum(terms)
    (a,) = tree.args
    da = differentiate(a, j)
    if da is None:
        return None
    if tree.op == "pow":
        k = tree.exponent
        if k == 0:
            return None
        power = ExpressionTree("pow", (a,), exponent=k - 1)
        return _product([ExpressionTree.const(k), power, da])
    if tree.op == "sin":
        return _product([ExpressionTree("cos", (a,)), da])
    if tree.op == "cos":
        return _product([ExpressionTree.const(-1), ExpressionTree("sin", (a,)), da])
    return _product([tree, da])  # exp


def _sum(terms: list[ExpressionTree | None]) -> ExpressionTree | None:
    kept = tuple(t for t in terms if t is not None)
    if not kept:
        return None
    return kept[0] if len(kept) == 1 else ExpressionTree("add", kept)


def _product(factors: list[ExpressionTree]) -> ExpressionTree:
    kept = tuple(f for f in factors if not (f.op == "const" and f.value == 1))
    if not kept:
        return ExpressionTree.const(1)
    return kept[0] if len(kept) == 1 else ExpressionTree("mul", kept)


def _is_polynomial_tree(tree: ExpressionTree) -> bool:
    stack = [tree]
    while stack:
        node = stack.pop()
        if node.op in FUNCTION_OPS or node.op == "pi":
            return False
        stack.extend(node.args)
    return True


def _tree_polynomial(tree: ExpressionTree | None, nvars: int) -> Poly:
    """Exact polynomial of a tree without calls or pi (None is zero)."""
    if tree is None:
        return {}
    if tree.op == "const":
        return const(tree.value, nvars)
    if tree.op == "var":
        return {tuple(1 if k == tree.index else 0 for k in range(nvars)): Fraction(1)}
    args = [_tree_polynomial(a, nvars) for a in tree.args]
    if tree.op == "add":
        return add(*args)
    if tree.op == "mul":
        out = const(Fraction(1), nvars)
        for a in args:
            out = mul(out, a)
        return out
    out = const(Fraction(1), nvars)
    for _ in range(tree.exponent):
        out = mul(out, args[0])
    return out


def true_drift(true_f: Sequence[ExpressionTree], X: np.ndarray) -> np.ndarray:
    """Evaluate the true drift in floating point.

    Parameters
    ----------
    true_f : sequence of ExpressionTree
        One tree per state.
    X : ndarray, shape (N, n)
        Points.

    Returns
    -------
    ndarray, shape (N, n)
        ``f(X[k])`` row by row (for sampling, not for proofs).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    return np.stack([_float_tree(t, X) for t in true_f], axis=1)


def true_jacobian(true_f: Sequence[ExpressionTree], X: np.ndarray) -> np.ndarray:
    """Evaluate the Jacobian ``df/dx`` of the true drift in floating point.

    The derivative is taken exactly on the trees (:func:`differentiate`) and
    evaluated in floats, so there is no finite-difference step to choose.

    Returns
    -------
    ndarray, shape (N, n, n)
        ``A[k, i, j] = df_i/dx_j (X[k])``.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    n = X.shape[1]
    out = np.zeros((X.shape[0], len(true_f), n))
    for i, tree in enumerate(true_f):
        for j in range(n):
            out[:, i, j] = _float_tree(differentiate(tree, j), X)
    return out


_NUMPY = {"sin": np.sin, "cos": np.cos, "exp": np.exp}


def _float_tree(tree: ExpressionTree | None, X: np.ndarray) -> np.ndarray:
    if tree is None:
        return np.zeros(X.shape[0])
    if tree.op == "const":
        return np.full(X.shape[0], float(tree.value))
    if tree.op == "pi":
        return np.full(X.shape[0], math.pi)
    if tree.op == "var":
        return X[:, tree.index].copy()
    args = [_float_tree(a, X) for a in tree.args]
    if tree.op == "add":
        return np.sum(args, axis=0)
    if tree.op == "mul":
        return np.prod(args, axis=0)
    if tree.op == "pow":
        return args[0] ** tree.exponent
    return _NUMPY[tree.op](args[0])


# ---------------------------------------------------------------------------
# Taylor models in normalised coordinates z in [-1, 1]^m


class _Series:
    """``sum_a C_a z^a + [-rem, rem]`` with ball coefficients, on ``[-1, 1]^m``."""

    __slots__ = ("terms", "rem")

    def __init__(self, terms: dict[tuple[int, ...], flint.arb], rem: flint.arb) -> None:
        self.terms = terms
        self.rem = rem

    def magnitude(self) -> flint.arb:
        """Upper bound of ``|sum_a C_a z^a|`` (each ``|z^a| <= 1``)."""
        total = flint.arb(0)
        for c in self.terms.values():
            total += c.abs_upper()
        return total.upper()

    def plus(self, other: _Series) -> _Series:
        terms = dict(self.terms)
        for a, c in other.terms.items():
            terms[a] = terms[a] + c if a in terms else c
        return _Series(terms, (self.rem + other.rem).upper())

    def times(self, other: _Series, order: int) -> _Series:
        rem = self.magnitude() * other.rem + self.rem * other.magnitude() + self.rem * other.rem
        terms: dict[tuple[int, ...], flint.arb] = {}
        for a, ca in self.terms.items():
            for b, cb in other.terms.items():
                e = tuple(x + y for x, y in zip(a, b, strict=True))
                if sum(e) > order:
                    rem += (ca * cb).abs_upper()
                elif e in terms:
                    terms[e] += ca * cb
                else:
                    terms[e] = ca * cb
        return _Series(terms, rem.upper())


class _Bisection:
    """Confirm or refute ``sup |tree - poly| <= claimed`` on a box."""

    def __init__(self, name, tree, offset: Poly, box, claimed: Fraction, max_boxes) -> None:
        self.name = name
        self.tree = tree
        nvars = len(box)
        used = set(_tree_indices(tree)) | {k for e in offset for k in range(nvars) if e[k]}
        self.used = sorted(used)
        self.arguments = sorted(_argument_indices(tree, self.used))
        self.offset = {tuple(e[k] for k in self.used): _ball(c) for e, c in offset.items()}
        self.box = [box[k] for k in self.used]
        self.claimed = claimed
        self.claim_ball = flint.arb(flint.fmpq(claimed.numerator, claimed.denominator))
        self.max_boxes = max_boxes
        self.boxes = 0
        self.lower = Fraction(0)
        self.accepted = Fraction(0)

    def run(self) -> RemainderEntry:
        stack = [tuple(self.box)]
        while stack:
            cell = stack.pop()
            self.boxes += 1
            series = self.series(cell)
            bound = (series.magnitude() + series.rem).upper()
            if bound <= self.claim_ball:
                self.accepted = max(self.accepted, _exact(bound))
                continue
            proved = self.point_lower(series)
            if proved > self.claimed:
                return self.result(
                    False,
                    f"claimed {float(self.claimed):.6g} but |remainder| "
                    f">= {float(proved):.6g} at a point of the box",
                )
            if self.boxes + len(stack) + 2 > self.max_boxes:
                return self.result(
                    False,
                    f"claimed {float(self.claimed):.6g} not confirmed within {self.max_boxes} "
                    f"boxes (largest proved value {float(self.lower):.6g})",
                )
            k = self.split_axis(series, cell)
            lo, hi = cell[k]
            mid = (lo + hi) / 2
            stack.append(cell[:k] + ((lo, mid),) + cell[k + 1 :])
            stack.append(cell[:k] + ((mid, hi),) + cell[k + 1 :])
        return self.result(True, "")

    def result(self, ok: bool, message: str) -> RemainderEntry:
        return RemainderEntry(
            name=self.name,
            claimed=self.claimed,
            recomputed=self.accepted if ok else None,
            lower=self.lower,
            ok=ok,
            boxes=self.boxes,
            message=message,
        )

    def series(self, cell) -> _Series:
        """Taylor model of ``tree - poly`` on `cell`."""
        centers = [(lo + hi) / 2 for lo, hi in cell]
        halves = [(hi - lo) / 2 for lo, hi in cell]
        poly = _Series(_substitute(self.offset, centers, halves), flint.arb(0))
        if self.tree is None:
            return poly
        variables = {}
        m = len(cell)
        for slot, k in enumerate(self.used):
            unit = tuple(1 if s == slot else 0 for s in range(m))
            variables[k] = _Series(
                {(0,) * m: _ball(centers[slot]), unit: _ball(halves[slot])}, _ZERO
            )
        return _TreeModels(variables, m).model(self.tree).plus(poly)

    def point_lower(self, series: _Series) -> Fraction:
        """Largest ``|g|`` proved at the centre or the affine-maximising corner."""
        m = len(self.used)
        zero = (0,) * m
        c0 = series.terms.get(zero, _ZERO)
        sign = 1 if c0 >= 0 else -1
        corner = []
        for slot in range(m):
            unit = tuple(1 if s == slot else 0 for s in range(m))
            corner.append(1 if sign * series.terms.get(unit, _ZERO) >= 0 else -1)
        at_corner = flint.arb(0)
        for e, c in series.terms.items():
            at_corner += c * math.prod(z**p for z, p in zip(corner, e, strict=True))
        best = Fraction(0)
        for value in (c0, at_corner):
            proved = value.abs_lower() - series.rem
            if proved > 0:
                best = max(best, _exact(proved.lower()))
        self.lower = max(self.lower, best)
        return best

    def split_axis(self, series: _Series, cell) -> int:
        """Bisect the variable carrying most of the non-linear terms.

        When the remainder outweighs them, or nothing is non-linear, the
        widest call-argument variable (relative to the whole box) is split.
        """
        m = len(self.used)
        weight = [0.0] * m
        for e, c in series.terms.items():
            if sum(e) >= 2:
                size = float(c.abs_upper())
                for slot in range(m):
                    if e[slot]:
                        weight[slot] += size
        slots = [self.used.index(k) for k in self.arguments] or list(range(m))
        if float(series.rem) >= sum(weight) / 2 or not any(weight):
            return max(
                slots, key=lambda s: (cell[s][1] - cell[s][0]) / (self.box[s][1] - self.box[s][0])
            )
        return max(range(m), key=lambda s: weight[s])


class _TreeModels:
    """Taylor models of tree nodes on one cell."""

    def __init__(self, variables: dict[int, _Series], m: int) -> None:
        self.variables = variables
        self.m = m
        self.zero = (0,) * m
        # Derivative trees share subtrees (d sin(a) = cos(a) da); memoise by
        # identity, which is stable while the trees are alive.
        self.memo: dict[int, _Series] = {}

    def constant(self, value: flint.arb) -> _Series:
        return _Series({self.zero: value}, _ZERO)

    def model(self, tree: ExpressionTree) -> _Series:
        cached = self.memo.get(id(tree))
        if cached is None:
            cached = self.memo[id(tree)] = self.build(tree)
        return cached

    def build(self, tree: ExpressionTree) -> _Series:
        op = tree.op
        if op == "const":
            return self.constant(_ball(tree.value))
        if op == "pi":
            return self.constant(flint.arb.pi())
        if op == "var":
            return self.variables[tree.index]
        args = [self.model(a) for a in tree.args]
        if op == "add":
            out = args[0]
            for a in args[1:]:
                out = out.plus(a)
            return out
        if op == "mul":
            out = args[0]
            for a in args[1:]:
                out = out.times(a, ORDER)
            return out
        if op == "pow":
            out = self.constant(flint.arb(1))
            for _ in range(tree.exponent):
                out = out.times(args[0], ORDER)
            return out
        return self.function(op, args[0])

    def function(self, op: str, a: _Series) -> _Series:
        """``sin``/``cos``/``exp`` of a model: Taylor series at its constant term.

        ``g(a0 + s) = sum_{k<=K} g^(k)(a0) s^k / k! + g^(K+1)(xi) s^(K+1) / (K+1)!``
        with ``xi`` within ``sup |s|`` of the ball ``a0``.
        """
        a0 = a.terms.get(self.zero, _ZERO)
        s = _Series({e: c for e, c in a.terms.items() if e != self.zero}, a.rem)
        reach = (s.magnitude() + s.rem).upper()
        ball = flint.arb(a0.mid(), (a0.rad() + reach).upper())
        top = _derivatives(op, ball, ORDER + 2)[ORDER + 1]
        lagrange = top.abs_upper() * reach ** (ORDER + 1) / math.factorial(ORDER + 1)
        taylor = _derivatives(op, a0, ORDER + 1)
        out = self.constant(taylor[ORDER] / math.factorial(ORDER))
        for k in range(ORDER - 1, -1, -1):
            coefficient = self.constant(taylor[k] / math.factorial(k))
            out = out.times(s, ORDER).plus(coefficient)
        return _Series(out.terms, (out.rem + lagrange).upper())


def _derivatives(op: str, x: flint.arb, count: int) -> list[flint.arb]:
    """The first `count` derivatives (from the 0th) of sin, cos or exp at the ball x."""
    if op == "exp":
        return [x.exp()] * count
    sin, cos = x.sin(), x.cos()
    cycle = (sin, cos, -sin, -cos)
    shift = 1 if op == "cos" else 0
    return [cycle[(k + shift) % 4] for k in range(count)]


def _substitute(
    poly: dict[tuple[int, ...], flint.arb], centers: Sequence[Fraction], halves: Sequence[Fraction]
) -> dict[tuple[int, ...], flint.arb]:
    """Coefficients of ``poly(c + h z)`` in ``z``, in ball arithmetic.

    ``(c + h z)^d = sum_j binom(d, j) c^(d-j) h^j z^j`` per variable; the
    balls enclose the exact rational coefficients.
    """
    c_balls = [_ball(c) for c in centers]
    h_balls = [_ball(h) for h in halves]
    cache: dict[tuple[int, int], list[tuple[int, flint.arb]]] = {}

    def expansion(k: int, d: int) -> list[tuple[int, flint.arb]]:
        key = (k, d)
        if key not in cache:
            cache[key] = [
                (j, math.comb(d, j) * c_balls[k] ** (d - j) * h_balls[k] ** j)
                for j in range(d + 1)
                if centers[k] != 0 or j == d
            ]
        return cache[key]

    out: dict[tuple[int, ...], flint.arb] = {}
    for e, coefficient in poly.items():
        terms: list[tuple[tuple[int, ...], flint.arb]] = [((), coefficient)]
        for k, d in enumerate(e):
            terms = [(t + (j,), v * w) for t, v in terms for j, w in expansion(k, d)]
        for t, v in terms:
            out[t] = out[t] + v if t in out else v
    return out


def _tree_indices(tree: ExpressionTree | None) -> list[int]:
    if tree is None:
        return []
    out, stack = [], [tree]
    while stack:
        node = stack.pop()
        if node.op == "var":
            out.append(node.index)
        stack.extend(node.args)
    return out


def _argument_indices(tree: ExpressionTree | None, used: Sequence[int]) -> set[int]:
    """Variables that appear inside a call (their splitting shrinks the Lagrange terms)."""
    if tree is None:
        return set()
    found, stack = set(), [tree]
    while stack:
        node = stack.pop()
        if node.op in FUNCTION_OPS:
            found.update(_tree_indices(node))
        else:
            stack.extend(node.args)
    return found & set(used)


def _ball(q: Fraction) -> flint.arb:
    return flint.arb(flint.fmpq(q.numerator, q.denominator))


def _exact(x: flint.arb) -> Fraction:
    mantissa, exponent = (int(v) for v in x.man_exp())
    return Fraction(mantissa) * Fraction(2) ** exponent
