"""The box ``lower <= x <= upper``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from sosccm.certificate.domains.base import Domain, numbers_json, register, system_file_number
from sosccm.certificate.jsonpath import number_list, only_keys, require
from sosccm.certificate.numbers import to_fraction
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import CertificateError, DimensionError

__all__ = ["Box"]


@dataclass(frozen=True, init=False)
class Box(Domain):
    """The box ``lower <= x <= upper``, with exact bounds.

    Parameters
    ----------
    variables : sequence of str or sympy.Symbol
    lower, upper : sequence of numbers, length n
        Finite, ``lower < upper``; ints, floats, Fractions and sympy
        Rationals are read exactly.

    Notes
    -----
    Generators ``(x_i - lower_i)(upper_i - x_i) >= 0``, one per variable; the
    box maps onto the unit box with its centre and half-widths.
    """

    kind = "box"
    compact = True
    variables: tuple[str, ...]
    lower: tuple[Fraction, ...]
    upper: tuple[Fraction, ...]

    def __init__(self, variables: Sequence[Any], lower: Sequence[Any], upper: Sequence[Any]):
        names = tuple(str(v) for v in variables)
        lo = _bounds(lower, "lower")
        hi = _bounds(upper, "upper")
        if len(lo) != len(names) or len(hi) != len(names):
            raise DimensionError(
                f"Box: {len(names)} variables but {len(lo)} lower and {len(hi)} upper bounds"
            )
        for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
            if not a < b:
                raise DimensionError(
                    f"Box: lower bound {float(a)} of {names[i]} is not below its upper bound "
                    f"{float(b)}"
                )
        object.__setattr__(self, "variables", names)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    def inequalities(self) -> tuple[ExactPolynomial, ...]:
        n = self.nvars
        out = []
        for i, (lo, hi) in enumerate(zip(self.lower, self.upper, strict=True)):
            # (x_i - lo)(hi - x_i) = -x_i^2 + (lo + hi) x_i - lo hi
            sq = tuple(2 * int(k == i) for k in range(n))
            lin = tuple(int(k == i) for k in range(n))
            terms = {sq: Fraction(-1), lin: lo + hi, (0,) * n: -lo * hi}
            items = [(e, c) for e, c in terms.items() if c != 0]
            out.append(ExactPolynomial(tuple(e for e, _ in items), tuple(c for _, c in items), n))
        return tuple(out)

    def scaling(self) -> tuple[tuple[Fraction, ...], tuple[Fraction, ...]]:
        center = tuple((a + b) / 2 for a, b in zip(self.lower, self.upper, strict=True))
        half = tuple((b - a) / 2 for a, b in zip(self.lower, self.upper, strict=True))
        return center, half

    def witness(self) -> tuple[Fraction, ...]:
        return self.scaling()[0]

    def contains(self, points: Any, tol: float = 1e-12) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        lo = np.array([float(v) for v in self.lower])
        hi = np.array([float(v) for v in self.upper])
        return np.all((pts >= lo - tol) & (pts <= hi + tol), axis=1)

    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        lo = np.array([float(v) for v in self.lower])
        hi = np.array([float(v) for v in self.upper])
        return grid_and_random(lo, hi, count, rng)

    def to_json(self) -> dict[str, Any]:
        return {"kind": "box", "lower": numbers_json(self.lower), "upper": numbers_json(self.upper)}

    @classmethod
    def from_json(cls, data: Mapping[str, Any], variables: Sequence[str], where: str) -> Box:
        only_keys(data, ("kind", "lower", "upper"), where)
        n = len(variables)
        lower = number_list(require(data, "lower", where), f"{where}.lower", n)
        upper = number_list(require(data, "upper", where), f"{where}.upper", n)
        for i, (lo, hi) in enumerate(zip(lower, upper, strict=True)):
            if not lo < hi:
                raise CertificateError(f"{where}.upper[{i}]: must exceed {where}.lower[{i}]")
        return cls(variables, lower, upper)

    def to_system_file(self) -> dict[str, Any]:
        return {
            "box": {
                v: [system_file_number(lo), system_file_number(hi)]
                for v, lo, hi in zip(self.variables, self.lower, self.upper, strict=True)
            }
        }

    def module_test(self) -> tuple[list[str], list[str]]:
        setup = ['_LOWER = np.array(DOMAIN["lower"])', '_UPPER = np.array(DOMAIN["upper"])']
        return setup, ["    inside = np.all((x >= _LOWER) & (x <= _UPPER), axis=-1)"]

    def describe(self) -> str:
        lower = ", ".join(repr(float(v)) for v in self.lower)
        upper = ", ".join(repr(float(v)) for v in self.upper)
        return f"the box lower <= x <= upper with lower = [{lower}] and upper = [{upper}]"


def parse(body: Any, reader: Any, where: str) -> Box:
    """Read ``domain.box: {x1: [lower, upper], ...}`` (every state once)."""
    states = reader.state_names
    box = reader.mapping(body, where)
    reader.keys(box, where, tuple(states))
    lower, upper = [], []
    for name in states:
        bound_where = f"{where}.{name}"
        pair = reader.list(box[name], bound_where)
        if len(pair) != 2:
            raise reader.error(bound_where, f"expected [lower, upper], got {len(pair)} items")
        # Bounds may use parameters and pi; those are rounded outward.
        lo = reader.bound(pair[0], bound_where, "lower")
        hi = reader.bound(pair[1], bound_where, "upper")
        if not lo < hi:
            raise reader.error(
                bound_where, f"lower bound {pair[0]!r} is not below upper bound {pair[1]!r}"
            )
        lower.append(lo)
        upper.append(hi)
    return Box(states, lower, upper)


def grid_and_random(
    lo: np.ndarray, hi: np.ndarray, count: int, rng: np.random.Generator
) -> np.ndarray:
    """A grid with the corners (up to 11 points per axis) plus `count` uniform points."""
    n = lo.shape[0]
    per = int(min(11, max(2, np.floor(count ** (1.0 / n)))))
    axes = [np.linspace(lo[i], hi[i], per) for i in range(n)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n)
    return np.vstack([grid, lo + (hi - lo) * rng.random((count, n))])


def _bounds(values: Sequence[Any], what: str) -> tuple[Fraction, ...]:
    try:
        return tuple(to_fraction(v, f"Box: {what} bound") for v in values)
    except CertificateError as exc:
        raise DimensionError(f"{exc} (bounds must be finite numbers)") from None


register(Box, {"box": parse})
