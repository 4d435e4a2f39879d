"""Polynomial models of analytic dynamics with rigorous remainder bounds.

On a box ``lo <= x <= hi``, each component of the true drift is split as

    f_i(x) = P_i0(x) + sum_j P_ij(x) N_j(x),

with ``P`` polynomials with rational coefficients and ``N_j`` the distinct
non-polynomial factors (products of powers of ``sin``, ``cos``, ``exp`` calls
and ``pi``). Each factor ``N_j`` is replaced by its Chebyshev interpolant
``q_j`` of total degree ``degree`` in the variables it depends on (tensor
Chebyshev points of the box, truncated to total degree; coefficients rounded
to binary floats, then read exactly), so the fit

    p_i = P_i0 + sum_j P_ij q_j

is an exact rational polynomial and components without a non-polynomial
factor are reproduced exactly (remainder 0). Then

    d_i  >= sup_box |f_i - p_i|,      D_ij >= sup_box |d(f_i - p_i)/dx_j|

are computed rigorously by Taylor models with bisection
(:func:`sosccm.ccm.taylor.sup_abs_bound`) and stored with a relative slack
(rounded up to a few decimal digits) so that the verifier's independent
re-derivation (:mod:`sosccm.verify.remainder`) can confirm them cheaply.
See ``docs/nonpolynomial.md`` for the mathematics.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy

from ..certificate import ExactPolynomial
from ..certificate.expression import ExpressionTree
from ..errors import PolynomialError
from .expression_tree import sympy_to_tree
from .taylor import sup_abs_bound

__all__ = [
    "DEFAULT_FIT_DEGREE",
    "EntryBound",
    "FittedMatrix",
    "RemainderModel",
    "fit_matrix",
    "polynomial_model",
]

#: Default total degree of each Chebyshev fit.
DEFAULT_FIT_DEGREE = 6
#: Default relative slack of the stored bounds over the rigorous enclosure.
DEFAULT_SLACK = Fraction(1, 8)
# Fitted coefficients whose largest value on the box is below this fraction
# of the factor's size are dropped (they are rounding noise, e.g. the even
# coefficients of a sin fit); the rigorous remainder covers whatever is lost.
_NEGLIGIBLE = 1e-14
_FUNCTIONS = (sympy.sin, sympy.cos, sympy.exp)


@dataclass(frozen=True)
class EntryBound:
    """The enclosure of one remainder entry.

    Attributes
    ----------
    name : str
        ``"f[i]"`` for ``f_i - p_i`` or ``"A[i][j]"`` for its derivative in
        ``x_j``.
    upper : Fraction
        Rigorous ``sup_box |remainder| <= upper``.
    lower : Fraction
        Rigorous ``lower <= sup_box |remainder|`` (a value proved at a point).
    boxes : int
        Boxes the bisection evaluated.
    """

    name: str
    upper: Fraction
    lower: Fraction
    boxes: int


@dataclass(frozen=True)
class RemainderModel:
    """Polynomial fits of the true drift and the bounds of their remainders.

    Attributes
    ----------
    states : tuple of str
        Variable names, in order.
    box : tuple of (Fraction, Fraction)
        The box ``lo_k <= x_k <= hi_k``, exact.
    degree : int
        Total degree of each Chebyshev fit.
    true_f : tuple of sympy.Expr
        The true components ``f_i``.
    fits : tuple of sympy.Expr
        The fitted polynomials ``p_i`` (exact rational coefficients).
    d : tuple of Fraction
        Stored bounds ``d_i >= sup |f_i - p_i|`` (0 where ``f_i = p_i``).
    D : tuple of tuple of Fraction
        Stored bounds ``D_ij >= sup |d(f_i - p_i)/dx_j|``, ``n x n``.
    entries : tuple of EntryBound
        The rigorous enclosures behind the non-zero bounds.
    seconds : float
        Wall time of fitting and enclosing.
    """

    states: tuple[str, ...]
    box: tuple[tuple[Fraction, Fraction], ...]
    degree: int
    true_f: tuple[sympy.Expr, ...]
    fits: tuple[sympy.Expr, ...]
    d: tuple[Fraction, ...]
    D: tuple[tuple[Fraction, ...], ...]
    entries: tuple[EntryBound, ...]
    seconds: float

    def exact_fits(self) -> tuple[ExactPolynomial, ...]:
        """The fits as certificate polynomials in :attr:`states`."""
        return tuple(_exact_polynomial(p, self.states) for p in self.fits)

    def true_trees(self) -> tuple[ExpressionTree, ...]:
        """The true components as certificate expression trees."""
        return tuple(
            sympy_to_tree(f, self.states, where=f"f[{i}]") for i, f in enumerate(self.true_f)
        )


def polynomial_model(
    f: Sequence[sympy.Expr],
    states: Sequence[sympy.Symbol],
    box: Sequence[tuple[Fraction, Fraction]],
    *,
    degree: int = DEFAULT_FIT_DEGREE,
    slack: Fraction = DEFAULT_SLACK,
    rtol: float = 0.02,
    max_boxes: int = 4000,
) -> RemainderModel:
    """Fit the non-polynomial terms of `f` and bound the remainders rigorously.

    Parameters
    ----------
    f : sequence of sympy.Expr
        The true drift, one expression per state, as parsed by
        :func:`sosccm.expression.parse_analytic_expression` (rationals,
        ``pi``, the states, ``sin``/``cos``/``exp`` of polynomials).
    states : sequence of sympy.Symbol
        The state symbols, in order.
    box : sequence of (Fraction, Fraction)
        Exact bounds of each state (round ``pi`` bounds outward first, see
        :func:`sosccm.expression.rational_enclosure`).
    degree : int, optional
        Total degree of each Chebyshev fit (default 6).
    slack : Fraction, optional
        Stored bound = enclosure * (1 + slack), rounded up to 3 significant
        decimal digits.
    rtol : float, optional
        Target tightness of each enclosure (see :func:`sup_abs_bound`).
    max_boxes : int, optional
        Box budget of each enclosure.

    Returns
    -------
    RemainderModel

    Raises
    ------
    PolynomialError
        For an empty or degenerate box, a bad degree, or an expression
        outside the supported language.
    """
    start = time.perf_counter()
    states = tuple(states)
    box = tuple((Fraction(a), Fraction(b)) for a, b in box)
    _check_arguments(f, states, box, degree)
    fits = tuple(_fit_component(expr, states, box, degree) for expr in f)
    n = len(states)
    d: list[Fraction] = []
    D = [[Fraction(0)] * n for _ in range(n)]
    entries: list[EntryBound] = []
    for i, (fi, pi) in enumerate(zip(f, fits, strict=True)):
        d.append(_bound(f"f[{i}]", fi - pi, states, box, slack, rtol, max_boxes, entries))
        if sympy.expand(fi - pi, power_exp=False) == 0:
            continue  # f_i = p_i identically: its Jacobian remainder row is 0 too
        for j, xj in enumerate(states):
            error = sympy.diff(fi, xj) - sympy.diff(pi, xj)
            D[i][j] = _bound(f"A[{i}][{j}]", error, states, box, slack, rtol, max_boxes, entries)
    return RemainderModel(
        states=tuple(str(s) for s in states),
        box=box,
        degree=degree,
        true_f=tuple(f),
        fits=fits,
        d=tuple(d),
        D=tuple(tuple(row) for row in D),
        entries=tuple(entries),
        seconds=time.perf_counter() - start,
    )


@dataclass(frozen=True)
class FittedMatrix:
    """Polynomial fits of a non-polynomial matrix (e.g. ``Bw(x)``) and their value remainders.

    Only values are bounded, ``|T_ij - P_ij| <= e_ij`` on the box (no
    derivative): the tube's disturbance gain needs nothing else.

    Attributes
    ----------
    states : tuple of str
    box : tuple of (Fraction, Fraction)
    degree : int
        Total degree of each Chebyshev fit.
    true : tuple of tuple of sympy.Expr
        The true entries ``T_ij``, ``rows x cols``.
    fits : tuple of tuple of sympy.Expr
        The fitted polynomials ``P_ij`` (exact rational coefficients).
    bounds : tuple of tuple of Fraction
        Stored ``e_ij >= sup_box |T_ij - P_ij|`` (0 where ``T_ij = P_ij``).
    entries : tuple of EntryBound
        The rigorous enclosures behind the non-zero bounds.
    seconds : float
    """

    states: tuple[str, ...]
    box: tuple[tuple[Fraction, Fraction], ...]
    degree: int
    true: tuple[tuple[sympy.Expr, ...], ...]
    fits: tuple[tuple[sympy.Expr, ...], ...]
    bounds: tuple[tuple[Fraction, ...], ...]
    entries: tuple[EntryBound, ...]
    seconds: float

    def exact_fits(self) -> tuple[tuple[ExactPolynomial, ...], ...]:
        """The fits as certificate polynomials in :attr:`states`."""
        return tuple(tuple(_exact_polynomial(p, self.states) for p in row) for row in self.fits)

    def true_trees(self) -> tuple[tuple[ExpressionTree, ...], ...]:
        """The true entries as certificate expression trees."""
        return tuple(
            tuple(sympy_to_tree(t, self.states, where=f"[{i}][{j}]") for j, t in enumerate(row))
            for i, row in enumerate(self.true)
        )


def fit_matrix(
    entries: Sequence[Sequence[sympy.Expr]],
    states: Sequence[sympy.Symbol],
    box: Sequence[tuple[Fraction, Fraction]],
    *,
    degree: int = DEFAULT_FIT_DEGREE,
    slack: Fraction = DEFAULT_SLACK,
    rtol: float = 0.02,
    max_boxes: int = 4000,
) -> FittedMatrix:
    """Fit each entry of a matrix as :func:`polynomial_model` fits f, bounding values only.

    Same fits (Chebyshev interpolants of the non-polynomial factors, exact
    rational coefficients), same rigorous enclosures (Taylor models with
    bisection) and the same stored slack; polynomial entries are kept
    exactly, with bound 0.
    """
    start = time.perf_counter()
    states = tuple(states)
    box = tuple((Fraction(a), Fraction(b)) for a, b in box)
    rows = [list(row) for row in entries]
    _check_arguments(rows, states, box, degree)  # one row per state
    fits = tuple(tuple(_fit_component(t, states, box, degree) for t in row) for row in rows)
    found: list[EntryBound] = []
    bounds = tuple(
        tuple(
            _bound(f"[{i}][{j}]", t - p, states, box, slack, rtol, max_boxes, found)
            for j, (t, p) in enumerate(zip(row, fitted, strict=True))
        )
        for i, (row, fitted) in enumerate(zip(rows, fits, strict=True))
    )
    return FittedMatrix(
        states=tuple(str(s) for s in states),
        box=box,
        degree=degree,
        true=tuple(tuple(row) for row in rows),
        fits=fits,
        bounds=bounds,
        entries=tuple(found),
        seconds=time.perf_counter() - start,
    )


def _check_arguments(f, states, box, degree) -> None:
    if len(f) != len(states) or len(box) != len(states):
        raise PolynomialError("polynomial_model: need one expression and one interval per state")
    if isinstance(degree, bool) or not isinstance(degree, int) or not 0 <= degree <= 30:
        raise PolynomialError(
            f"polynomial_model: degree must be an integer in [0, 30], got {degree!r}"
        )
    for k, (a, b) in enumerate(box):
        if not a < b:
            raise PolynomialError(f"polynomial_model: box of {states[k]} is empty or a point")


def _bound(name, error, states, box, slack, rtol, max_boxes, entries) -> Fraction:
    """Stored bound of ``sup |error|``; 0 exactly if `error` vanishes identically."""
    error = sympy.expand(error, power_exp=False, trig=False)
    if error == 0:
        return Fraction(0)
    used = [k for k, s in enumerate(states) if error.has(s)]
    result = sup_abs_bound(
        error,
        [states[k] for k in used],
        [box[k][0] for k in used],
        [box[k][1] for k in used],
        rtol=rtol,
        max_boxes=max_boxes,
    )
    entries.append(EntryBound(name, result.upper, result.lower, result.boxes))
    return _round_up(result.upper * (1 + slack))


def _round_up(x: Fraction, digits: int = 3) -> Fraction:
    """Smallest number >= x with `digits` significant decimal digits."""
    if x <= 0:
        return Fraction(0)
    exponent = math.floor(math.log10(x)) - digits + 1
    scale = Fraction(10) ** exponent
    return math.ceil(x / scale) * scale


def _is_rational_polynomial(expr: sympy.Expr) -> bool:
    return not expr.atoms(sympy.Function, sympy.NumberSymbol)


def _fit_component(expr, states, box, degree) -> sympy.Expr:
    """``P_0 + sum_j P_j q_j``: the component with each factor ``N_j`` fitted."""
    groups: dict[sympy.Expr, sympy.Expr] = {}
    polynomial = sympy.Integer(0)
    for term in sympy.Add.make_args(sympy.expand(expr, power_exp=False, trig=False)):
        poly_part, factor = sympy.Integer(1), sympy.Integer(1)
        for item in sympy.Mul.make_args(term):
            if _is_rational_polynomial(item):
                poly_part *= item
            else:
                factor *= item
        if factor == 1:
            polynomial += poly_part
        else:
            groups[factor] = groups.get(factor, sympy.Integer(0)) + poly_part
    fitted = polynomial
    for factor, multiplier in groups.items():
        fitted += multiplier * _chebyshev_fit(factor, states, box, degree)
    return sympy.expand(fitted)


def _chebyshev_fit(factor, states, box, degree) -> sympy.Expr:
    """Chebyshev interpolant of `factor` in its variables, total degree `degree`."""
    used = [k for k, s in enumerate(states) if factor.has(s)]
    if not used:
        return sympy.Rational(Fraction(float(factor)))
    nodes = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))
    centers = [(box[k][0] + box[k][1]) / 2 for k in used]
    radii = [(box[k][1] - box[k][0]) / 2 for k in used]
    axes = [float(c) + float(r) * nodes for c, r in zip(centers, radii, strict=True)]
    grid = np.meshgrid(*axes, indexing="ij")
    values = _float_values(factor, {states[k]: g for k, g in zip(used, grid, strict=True)})
    coefficients = _chebyshev_coefficients(values, degree)
    # Interpolation noise (e.g. the even coefficients of sin) would become
    # spurious monomials; zero it in the Chebyshev basis, where it is small.
    coefficients[np.abs(coefficients) <= _NEGLIGIBLE * np.abs(coefficients).max()] = 0.0
    poly: dict[tuple[int, ...], Fraction] = {}
    per_axis = [
        _chebyshev_in_x(c, r, degree) for c, r in zip(centers, radii, strict=True)
    ]  # per_axis[a][j]: T_j((x - c)/r) as {power: coefficient}
    for alpha in itertools.product(range(degree + 1), repeat=len(used)):
        if sum(alpha) > degree or coefficients[alpha] == 0:
            continue
        term = {(): Fraction(float(coefficients[alpha]))}
        for a, j in enumerate(alpha):
            term = {
                e + (p,): c * q for e, c in term.items() for p, q in per_axis[a][int(j)].items()
            }
        for e, c in term.items():
            poly[e] = poly.get(e, Fraction(0)) + c
    scale = float(np.max(np.abs(values))) or 1.0
    reach = [float(max(abs(box[k][0]), abs(box[k][1]))) for k in used]
    result = sympy.Integer(0)
    for e, c in poly.items():
        rounded = float(c)
        if (
            abs(rounded) * math.prod(r**p for r, p in zip(reach, e, strict=True))
            <= _NEGLIGIBLE * scale
        ):
            continue
        monomial = sympy.Mul(*(states[k] ** p for k, p in zip(used, e, strict=True)))
        result += sympy.Rational(Fraction(rounded)) * monomial
    return result


def _chebyshev_coefficients(values: np.ndarray, degree: int) -> np.ndarray:
    """Tensor Chebyshev coefficients of samples at first-kind Chebyshev points."""
    theta = np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1)
    transform = np.cos(np.outer(np.arange(degree + 1), theta)) * (2.0 / (degree + 1))
    transform[0] /= 2.0
    coefficients = values
    for axis in range(values.ndim):
        coefficients = np.moveaxis(
            np.tensordot(transform, coefficients, axes=([1], [axis])), 0, axis
        )
    return coefficients


def _chebyshev_in_x(center: Fraction, radius: Fraction, degree: int) -> list[dict[int, Fraction]]:
    """``T_j((x - center) / radius)`` for j = 0..degree, exactly, as power -> coefficient."""
    s = {0: -center / radius, 1: 1 / radius}
    out = [{0: Fraction(1)}, dict(s)]
    for _ in range(2, degree + 1):
        nxt: dict[int, Fraction] = {}
        for p, c in out[-1].items():
            for q, d in s.items():
                nxt[p + q] = nxt.get(p + q, Fraction(0)) + 2 * c * d
        for p, c in out[-2].items():
            nxt[p] = nxt.get(p, Fraction(0)) - c
        out.append({p: c for p, c in nxt.items() if c})
    return out[: degree + 1]


def _float_values(expr: sympy.Expr, points: dict[sympy.Symbol, np.ndarray]) -> np.ndarray:
    """Evaluate `expr` in floating point at arrays of points (no eval, no lambdify)."""
    if isinstance(expr, sympy.Symbol):
        return points[expr]
    if expr.is_number:
        return np.full(next(iter(points.values())).shape, float(expr))
    args = [_float_values(a, points) for a in expr.args]
    if isinstance(expr, sympy.Add):
        return sum(args[1:], args[0])
    if isinstance(expr, sympy.Mul):
        return math.prod(args[1:], start=args[0])
    if isinstance(expr, sympy.Pow) and expr.exp.is_Integer:
        return args[0] ** int(expr.exp)
    for cls, function in zip(_FUNCTIONS, (np.sin, np.cos, np.exp), strict=True):
        if isinstance(expr, cls):
            return function(args[0])
    raise PolynomialError(f"cannot evaluate {expr}: unsupported construct")


def _exact_polynomial(expr: sympy.Expr, states: Sequence[str]) -> ExactPolynomial:
    if expr == 0:
        return ExactPolynomial.zero(len(states))
    by_name = {str(s): s for s in expr.free_symbols}
    poly = sympy.Poly(expr, *(by_name.get(name, sympy.Symbol(name)) for name in states))
    terms = [(e, Fraction(int(c.p), int(c.q))) for e, c in poly.terms() if c != 0]
    return ExactPolynomial(tuple(e for e, _ in terms), tuple(c for _, c in terms), len(states))
