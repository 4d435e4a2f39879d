"""The semialgebraic set ``{x : g_i(x) >= 0, h_j(x) = 0}`` for given polynomials."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from sosccm.certificate.domains.base import (
    Domain,
    check_witness,
    exact_value,
    numbers_json,
    register,
    system_file_number,
)
from sosccm.certificate.domains.box import grid_and_random
from sosccm.certificate.jsonpath import as_list, number_list, only_keys, require
from sosccm.certificate.numbers import to_fraction
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import CertificateError, DimensionError

__all__ = ["Semialgebraic", "find_witness"]

# Witness search: dyadic grid points per axis tried at most (the whole grid
# is capped by WITNESS_POINTS).
WITNESS_POINTS = 20_000
# Its cost is bounded too, whatever the generators: candidates are screened in
# floating point (at most WITNESS_WORK monomial factors evaluated: points x
# terms x variables), and at most WITNESS_EXACT_CHECKS survivors are checked
# exactly (an exact evaluation costs about 30 us per term).
WITNESS_WORK = 4_000_000
WITNESS_EXACT_CHECKS = 50


@dataclass(frozen=True, init=False)
class Semialgebraic(Domain):
    """``{x : g_i(x) >= 0, h_j(x) = 0}`` with exact polynomial generators.

    Parameters
    ----------
    variables : sequence of str
    inequalities, equalities : sequence of ExactPolynomial
        In the variables, in order. At least one generator.
    center, halfwidth : sequence of numbers, optional
        A box containing the set, used to scale it to the unit box (default:
        center 0, half-width 1, i.e. unscaled).
    witness : sequence of numbers, optional
        A point with every ``g_i > 0`` and every ``h_j = 0`` (checked
        exactly). Without one a search over dyadic points of the scaling box
        runs; when it finds none, ``witness()`` is None and a claim on the
        set is vacuous until a witness is given.

    Notes
    -----
    Compactness of such a set is not known in general, so it is treated as
    unbounded (``compact`` is False).
    """

    kind = "semialgebraic"
    compact = False
    variables: tuple[str, ...]
    generators: tuple[ExactPolynomial, ...]
    constraints: tuple[ExactPolynomial, ...]
    center: tuple[Fraction, ...]
    halfwidth: tuple[Fraction, ...]
    point: tuple[Fraction, ...] | None

    def __init__(
        self,
        variables: Sequence[Any],
        inequalities: Sequence[ExactPolynomial],
        equalities: Sequence[ExactPolynomial] = (),
        center: Sequence[Any] | None = None,
        halfwidth: Sequence[Any] | None = None,
        witness: Sequence[Any] | None = None,
    ):
        names = tuple(str(v) for v in variables)
        n = len(names)
        gs, hs = tuple(inequalities), tuple(equalities)
        for p in gs + hs:
            if not isinstance(p, ExactPolynomial) or p.nvars != n:
                raise DimensionError(
                    f"Semialgebraic: generators must be exact polynomials in {n} variables"
                )
        if not gs and not hs:
            raise DimensionError("Semialgebraic: at least one inequality or equality is needed")
        c = (Fraction(0),) * n if center is None else _numbers(center, n, "center")
        h = (Fraction(1),) * n if halfwidth is None else _numbers(halfwidth, n, "halfwidth")
        if any(v <= 0 for v in h):
            raise DimensionError("Semialgebraic: half-widths must be positive")
        object.__setattr__(self, "variables", names)
        object.__setattr__(self, "generators", gs)
        object.__setattr__(self, "constraints", hs)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "halfwidth", h)
        if witness is not None:
            try:
                point = check_witness(self, witness, "Semialgebraic: witness")
            except CertificateError as exc:
                raise DimensionError(str(exc)) from None
        else:
            point = find_witness(gs, hs, c, h)
        object.__setattr__(self, "point", point)

    def inequalities(self) -> tuple[ExactPolynomial, ...]:
        return self.generators

    def equalities(self) -> tuple[ExactPolynomial, ...]:
        return self.constraints

    def scaling(self) -> tuple[tuple[Fraction, ...], tuple[Fraction, ...]]:
        return self.center, self.halfwidth

    def witness(self) -> tuple[Fraction, ...] | None:
        return self.point

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        if self.constraints:
            # Random points never satisfy an equality: the witness is the sample.
            return np.zeros((0, self.nvars)) if self.point is None else _floats([self.point])
        c = np.array([float(v) for v in self.center])
        h = np.array([float(v) for v in self.halfwidth])
        X = grid_and_random(c - 2 * h, c + 2 * h, 4 * count, rng)
        keep = self.contains(X, tol=0.0)
        pts = X[keep]
        return pts if self.point is None else np.vstack([_floats([self.point]), pts])

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": "semialgebraic",
            "inequalities": [p.to_json() for p in self.generators],
            "equalities": [p.to_json() for p in self.constraints],
            "witness": None if self.point is None else numbers_json(self.point),
        }

    @classmethod
    def from_json(
        cls, data: Mapping[str, Any], variables: Sequence[str], where: str
    ) -> Semialgebraic:
        keys = ("kind", "inequalities", "equalities", "witness")
        only_keys(data, keys, where)
        n = len(variables)
        ineq = as_list(require(data, "inequalities", where), f"{where}.inequalities")
        eq = as_list(require(data, "equalities", where), f"{where}.equalities")
        gs = tuple(
            ExactPolynomial.from_json(p, n, f"{where}.inequalities[{i}]")
            for i, p in enumerate(ineq)
        )
        hs = tuple(
            ExactPolynomial.from_json(p, n, f"{where}.equalities[{i}]") for i, p in enumerate(eq)
        )
        if not gs and not hs:
            raise CertificateError(f"{where}: at least one inequality or equality is needed")
        # The scaling of a certificate is its top-level "scaling"; the set's
        # own box is a synthesis hint and is not stored.
        center, half = (Fraction(0),) * n, (Fraction(1),) * n
        domain = cls.__new__(cls)
        for key, value in (
            ("variables", tuple(variables)),
            ("generators", gs),
            ("constraints", hs),
            ("center", center),
            ("halfwidth", half),
            ("point", None),
        ):
            object.__setattr__(domain, key, value)
        # A certificate's witness is checked here, exactly; no search is run
        # (a missing witness leaves the claim vacuous, which the verifier says).
        w = data.get("witness")
        if w is not None:
            point = check_witness(domain, number_list(w, f"{where}.witness", n), f"{where}.witness")
            object.__setattr__(domain, "point", point)
        return domain

    def to_system_file(self) -> dict[str, Any]:
        body: dict[str, Any] = {
            "inequalities": [_expression(p, self.variables) for p in self.generators],
            "equalities": [_expression(p, self.variables) for p in self.constraints],
        }
        if self.point is not None:
            body["witness"] = [system_file_number(v) for v in self.point]
        n = len(self.variables)
        if self.center != (Fraction(0),) * n or self.halfwidth != (Fraction(1),) * n:
            body["center"] = [system_file_number(v) for v in self.center]
            body["halfwidth"] = [system_file_number(v) for v in self.halfwidth]
        return {"semialgebraic": body}

    def module_polynomials(self) -> tuple[ExactPolynomial, ...]:
        return self.generators + self.constraints

    def module_test(self) -> tuple[list[str], list[str]]:
        k = len(self.generators)
        body = [
            f"    inside = np.all(g[..., :{k}] >= 0.0, axis=-1)",
            f"    inside &= np.all(np.abs(g[..., {k}:]) <= _EQUALITY_TOLERANCE, axis=-1)",
        ]
        return [], body

    def describe(self) -> str:
        return (
            f"semialgebraic set with {len(self.generators)} inequalities and "
            f"{len(self.constraints)} equalities"
        )


def find_witness(
    inequalities: Sequence[ExactPolynomial],
    equalities: Sequence[ExactPolynomial],
    center: Sequence[Fraction],
    halfwidth: Sequence[Fraction],
) -> tuple[Fraction, ...] | None:
    """A point with every ``g_i > 0`` and ``h_j = 0``, found among simple rationals.

    Tries the centre, the origin, then dyadic grids of the doubled scaling box
    (coarse first) and the points with integer coordinates near it, checking
    each exactly; returns None when the budget of ``WITNESS_POINTS`` points
    (fewer for large generators: ``WITNESS_WORK``) is spent. Candidates are
    screened in floating point first, and at most ``WITNESS_EXACT_CHECKS``
    are checked exactly, so the search takes well under a second whatever
    the generators. Equalities are met only at such simple points, which is where
    users write them (``x1 = 0``, ``x1^2 + x2^2 = 1`` at ``(1, 0)``).
    """

    def ok(p: tuple[Fraction, ...]) -> bool:
        return all(exact_value(g, p) > 0 for g in inequalities) and all(
            exact_value(h, p) == 0 for h in equalities
        )

    terms = sum(len(p.exponents) for p in (*inequalities, *equalities))
    budget = min(WITNESS_POINTS, max(1, WITNESS_WORK // max(1, terms * len(center))))
    candidates = list(itertools.islice(_candidates(center, halfwidth), budget))
    plausible = _plausible(candidates, inequalities, equalities)
    return next((p for p in plausible[:WITNESS_EXACT_CHECKS] if ok(p)), None)


def _plausible(
    points: list[tuple[Fraction, ...]],
    inequalities: Sequence[ExactPolynomial],
    equalities: Sequence[ExactPolynomial],
) -> list[tuple[Fraction, ...]]:
    """The points a float evaluation does not rule out: clear ones first, in order.

    A point is dropped only when some ``g_i`` is clearly negative, or some
    ``h_j`` clearly non-zero, in floating point: beyond ``1e-9`` times the
    sum of the absolute values of the terms, far above the rounding error.
    Points where every ``g_i`` is clearly positive come first, then those on
    the edge. Only the exact check that follows decides; the screen merely
    spares it points that cannot pass.
    """
    if not points:
        return []
    X = np.array([[float(v) for v in p] for p in points])
    keep = np.ones(len(points), dtype=bool)
    clear = np.ones(len(points), dtype=bool)
    for polys, equality in ((inequalities, False), (equalities, True)):
        for g in polys:
            value, scale = _value_and_scale(g, X)
            tol = 1e-9 * scale
            if equality:
                keep &= np.abs(value) <= tol
            else:
                keep &= value > -tol
                clear &= value > tol
    order = [i for i in range(len(points)) if keep[i] and clear[i]]
    order += [i for i in range(len(points)) if keep[i] and not clear[i]]
    return [points[i] for i in order]


def _value_and_scale(g: ExactPolynomial, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float values of `g` at the rows of `X`, and the sums of the absolute terms."""
    value, scale = np.zeros(len(X)), np.zeros(len(X))
    if not g.exponents:
        return value, scale
    exps, coefs = g.float_arrays()
    # In chunks of points: the monomial array has points x terms x variables entries.
    step = max(1, 2**20 // max(1, exps.size))
    with np.errstate(over="ignore", invalid="ignore"):
        for start in range(0, len(X), step):
            mono = np.prod(X[start : start + step, None, :] ** exps[None, :, :], axis=2)
            value[start : start + step] = mono @ coefs
            scale[start : start + step] = np.abs(mono) @ np.abs(coefs)
    return value, scale


def _candidates(center: Sequence[Fraction], halfwidth: Sequence[Fraction]):
    n = len(center)
    yield tuple(center)
    yield (Fraction(0),) * n
    for level in range(1, 6):
        steps = 2**level
        axes = [
            [c + 2 * h * Fraction(k - steps, steps) for k in range(2 * steps + 1)]
            for c, h in zip(center, halfwidth, strict=True)
        ]
        # Coarse levels first; each level's grid in an order that starts at the centre.
        yield from itertools.product(
            *(sorted(a, key=lambda v, c=c: abs(v - c)) for a, c in zip(axes, center, strict=True))
        )


def _numbers(values: Sequence[Any], n: int, what: str) -> tuple[Fraction, ...]:
    out = tuple(to_fraction(v, f"Semialgebraic: {what}") for v in values)
    if len(out) != n:
        raise DimensionError(f"Semialgebraic: {what} has {len(out)} entries, expected {n}")
    return out


def _floats(points: Sequence[Sequence[Fraction]]) -> np.ndarray:
    return np.array([[float(v) for v in p] for p in points], dtype=float)


def _expression(p: ExactPolynomial, names: Sequence[str]) -> str:
    # An exact expression string in the allow-list grammar of system files.
    terms = []
    for e, c in zip(p.exponents, p.coefficients, strict=True):
        factors = [f"{v}**{k}" if k > 1 else v for v, k in zip(names, e, strict=True) if k]
        coef = f"({c.numerator}/{c.denominator})" if c.denominator != 1 else f"({c.numerator})"
        terms.append("*".join([coef, *factors]))
    return " + ".join(terms) or "0"


def parse(body: Any, reader: Any, where: str) -> Semialgebraic:
    """Read ``domain.semialgebraic: {inequalities: [...], equalities: [...], witness: [...]}``.

    Optional ``center`` and ``halfwidth`` (n numbers each) give the box the
    SOS program is scaled to (default: unscaled).
    """
    spec = reader.mapping(body, where)
    keys = ("inequalities", "equalities", "witness", "center", "halfwidth")
    reader.keys(spec, where, (), keys)
    parts: dict[str, list[ExactPolynomial]] = {}
    for key in ("inequalities", "equalities"):
        key_where = f"{where}.{key}"
        parts[key] = [
            reader.generator(item, _join(key_where, i))
            for i, item in enumerate(reader.list(spec.get(key) or [], key_where))
        ]
    if not parts["inequalities"] and not parts["equalities"]:
        raise reader.error(
            where, "give at least one inequality or equality (omit domain for global)"
        )
    n = len(reader.state_names)
    witness = None
    if spec.get("witness") is not None:
        witness = reader.exact_vector(spec["witness"], f"{where}.witness", n)
    scaling = {
        key: reader.exact_vector(spec[key], f"{where}.{key}", n)
        for key in ("center", "halfwidth")
        if spec.get(key) is not None
    }
    try:
        domain = Semialgebraic(
            reader.state_names,
            parts["inequalities"],
            parts["equalities"],
            witness=witness,
            **scaling,
        )
    except DimensionError as exc:
        raise reader.error(f"{where}.witness", str(exc).split(": ", 2)[-1]) from None
    if domain.witness() is None:
        raise reader.error(
            where,
            "cannot show the set is not empty: no point with every inequality > 0 and every "
            "equality = 0 was found; give one as witness: [...] (a claim on an empty set is "
            "vacuous)",
        )
    return domain


def _join(where: str, i: int) -> str:
    return f"{where}[{i}]"


register(Semialgebraic, {"semialgebraic": parse})
