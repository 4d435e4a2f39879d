"""The domain interface: one small type per kind, registered by name.

A domain is a set ``{x : g_i(x) >= 0, h_j(x) = 0}`` given by exact polynomial
generators, with everything each layer asks of it in one place: the
generators (for the SOS program and the verifier), a box that maps it to the
unit box (``x = center + halfwidth * z``), a float containment test and
samples (runtime, falsification, plots), a witness point that shows it is not
empty, its JSON form (certificates), its system-file form, and the code of the
generated module's ``in_domain``. A new kind is one module defining a subclass
plus the :func:`register` call at its end.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import Any, ClassVar

import numpy as np

from sosccm.certificate.numbers import format_number, to_fraction
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import CertificateError

__all__ = ["Domain", "register", "kinds", "system_file_kinds", "domain_from_json", "evaluate"]

_KINDS: dict[str, type[Domain]] = {}
_FILE_KINDS: dict[str, Callable[..., Domain]] = {}


class Domain(ABC):
    """Base class of the domain kinds.

    Attributes
    ----------
    kind : str
        The name in certificates (``domain.kind``).
    compact : bool
        Whether every set of the kind is bounded (an upper metric bound and
        the condition number exist only on bounded sets).
    variables : tuple of str
        The variables (the states), in order.
    """

    kind: ClassVar[str]
    compact: ClassVar[bool]
    variables: tuple[str, ...]

    @property
    def nvars(self) -> int:
        """Number of variables."""
        return len(self.variables)

    @abstractmethod
    def inequalities(self) -> tuple[ExactPolynomial, ...]:
        """The generators ``g_i`` of ``g_i(x) >= 0``, in certificate order."""

    def equalities(self) -> tuple[ExactPolynomial, ...]:
        """The generators ``h_j`` of ``h_j(x) = 0``."""
        return ()

    @abstractmethod
    def scaling(self) -> tuple[tuple[Fraction, ...], tuple[Fraction, ...]]:
        """``(center, halfwidth)`` of a box containing the set (all halfwidths > 0)."""

    @abstractmethod
    def witness(self) -> tuple[Fraction, ...] | None:
        """An exact point with every ``g_i > 0`` and every ``h_j = 0``, or None.

        Such a point shows the set is not empty (and, without equalities, that
        it has interior), so that a claim on it is not vacuous.
        """

    def contains(self, points: Any, tol: float = 1e-12) -> np.ndarray:
        """Whether each point satisfies the generators (to within `tol`), shape (N,)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        ok = np.ones(pts.shape[0], dtype=bool)
        for g in self.inequalities():
            ok &= evaluate(g, pts) >= -tol
        for h in self.equalities():
            ok &= np.abs(evaluate(h, pts)) <= tol
        return ok

    @abstractmethod
    def sample(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """About `count` points of the set (fewer if hard to hit), shape (N, n)."""

    @abstractmethod
    def to_json(self) -> dict[str, Any]:
        """The certificate's ``domain`` object."""

    @classmethod
    @abstractmethod
    def from_json(cls, data: Mapping[str, Any], variables: Sequence[str], where: str) -> Domain:
        """Read the certificate's ``domain`` object (strictly, naming key paths)."""

    @abstractmethod
    def to_system_file(self) -> Any:
        """The system file's ``domain`` value (plain data) for this set."""

    def module_data(self) -> dict[str, Any]:
        """The generated module's ``DOMAIN`` constant: the JSON form with floats."""
        return _floats(self.to_json())

    def module_polynomials(self) -> tuple[ExactPolynomial, ...]:
        """Polynomials the generated ``in_domain`` evaluates into ``g`` (often none)."""
        return ()

    @abstractmethod
    def module_test(self) -> tuple[list[str], list[str]]:
        """Source of the generated ``in_domain``.

        Returns
        -------
        setup : list of str
            Module-level lines run once (constants read from ``DOMAIN``).
        body : list of str
            Lines that set ``inside`` from the validated ``x`` (one state or a
            batch) and, when :meth:`module_polynomials` is not empty, from
            ``g``, their values at ``x``.
        """

    @abstractmethod
    def describe(self) -> str:
        """One line for people, e.g. ``box [-2, 2] x [-1, 1]``."""


def register(cls: type[Domain], file_kinds: Mapping[str, Callable[..., Domain]]) -> type[Domain]:
    """Register a domain kind and its system-file keys.

    Parameters
    ----------
    cls : type
        The :class:`Domain` subclass; its ``kind`` names it in certificates.
    file_kinds : mapping
        System-file key (``domain.<key>``) -> parser ``parse(body, reader, where)``
        returning a domain (a kind may have several keys: ``ball`` and
        ``ellipsoid`` are both ellipsoids).
    """
    _KINDS[cls.kind] = cls
    _FILE_KINDS.update(file_kinds)
    return cls


def kinds() -> dict[str, type[Domain]]:
    """Certificate kind name -> domain type."""
    return dict(_KINDS)


def system_file_kinds() -> dict[str, Callable[..., Domain]]:
    """System-file key -> parser of the registered kinds."""
    return dict(_FILE_KINDS)


def domain_from_json(data: Any, variables: Sequence[str], where: str = "domain") -> Domain:
    """Read a certificate's ``domain`` object with the kind's own reader."""
    if not isinstance(data, Mapping):
        raise CertificateError(f"{where}: expected an object")
    kind = data.get("kind")
    if kind not in _KINDS:
        raise CertificateError(
            f"{where}.kind: unknown kind {kind!r}; expected one of {', '.join(sorted(_KINDS))}"
        )
    return _KINDS[kind].from_json(data, tuple(variables), where)


def evaluate(p: ExactPolynomial, points: np.ndarray) -> np.ndarray:
    """Float values of an exact polynomial at points of shape (N, n)."""
    if not p.exponents:
        return np.zeros(points.shape[0])
    exps, coefs = p.float_arrays()
    with np.errstate(over="ignore", invalid="ignore"):
        mono = np.prod(points[:, None, :] ** exps[None, :, :], axis=2)
        return mono @ coefs


def exact_value(p: ExactPolynomial, point: Sequence[Fraction]) -> Fraction:
    """The exact value of a polynomial at a rational point."""
    total = Fraction(0)
    for e, c in zip(p.exponents, p.coefficients, strict=True):
        term = c
        for x, k in zip(point, e, strict=True):
            if k:
                term *= x**k
        total += term
    return total


def check_witness(domain: Domain, point: Sequence[Any], where: str) -> tuple[Fraction, ...]:
    """Validate a witness exactly: every ``g_i > 0`` and every ``h_j = 0``."""
    w = tuple(to_fraction(v, where) for v in point)
    if len(w) != domain.nvars:
        raise CertificateError(f"{where}: expected {domain.nvars} coordinates, found {len(w)}")
    for i, g in enumerate(domain.inequalities()):
        if exact_value(g, w) <= 0:
            raise CertificateError(f"{where}: inequality {i} is not > 0 at the witness")
    for j, h in enumerate(domain.equalities()):
        if exact_value(h, w) != 0:
            raise CertificateError(f"{where}: equality {j} does not vanish at the witness")
    return w


def numbers_json(values: Sequence[Fraction]) -> list[str]:
    """Exact number strings of a vector."""
    return [format_number(v) for v in values]


def system_file_number(value: Fraction) -> int | float | str:
    """A number for a system file: an int, a float when exact, else ``"p/q"``."""
    if value.denominator == 1:
        return int(value)
    # Files read a float as the decimal it shows, so only a float whose
    # shortest decimal is the value itself may be written as a float.
    if Fraction(repr(float(value))) == value:
        return float(value)
    return f"{value.numerator}/{value.denominator}"


def _floats(value: Any) -> Any:
    # The JSON form with exact number strings turned into floats.
    if isinstance(value, Mapping):
        return {k: _floats(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_floats(v) for v in value]
    if isinstance(value, str):
        try:
            return float(Fraction(value))
        except (ValueError, ZeroDivisionError):
            return value
    return value
