"""The certificate data model (format version 1, ``docs/certificate.md``).

Every number is an exact :class:`fractions.Fraction` (Gram matrices are
float arrays whose entries are exact binary floats), so what the verifier
checks is exactly what was written. The types write their own JSON form;
reading and validating a document is :mod:`sosccm.certificate.codec`.

This package is the contract between synthesis, verifier and code
generator: it imports neither the synthesis code (``sosccm.poly``,
``sosccm.sos``, ``sosccm.ccm``) nor the verifier nor any solver.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

import numpy as np

from sosccm.certificate.domains import Domain, domain_from_json
from sosccm.certificate.extensions import extension
from sosccm.certificate.forms import form
from sosccm.certificate.jsonpath import (
    as_list,
    exponent_rows,
    join,
    only_keys,
    require,
)
from sosccm.certificate.limits import MAX_EXPONENT
from sosccm.certificate.numbers import exact_float, format_number, to_fraction
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import CertificateError

__all__ = [
    "FORMAT",
    "VERSION",
    "RATE_CONVENTION",
    "ExactPolynomial",
    "GramData",
    "SOSConstraintData",
    "Certificate",
    "plain",
    "hash_document",
    "certificate_sha256",
]

FORMAT = "sosccm-certificate"
VERSION = 2
RATE_CONVENTION = "dV/dt <= -2*lambda*V, V = dx' M(x) dx"


# ---------------------------------------------------------------------------
# data classes


@dataclasses.dataclass(frozen=True, eq=False)
class GramData:
    """A Gram representation ``s = b' Q b`` of an SOS polynomial.

    Parameters
    ----------
    basis : ndarray of int, shape ``(s, nvars)``
        Exponent rows of the monomials `b`.
    gram : ndarray of float, shape ``(s, s)``
        Symmetric Gram matrix `Q` (binary floats, read exactly).

    Attributes
    ----------
    basis, gram
        As given (read-only arrays).
    """

    basis: np.ndarray
    gram: np.ndarray

    def __post_init__(self) -> None:
        try:
            basis = np.array(self.basis, dtype=np.int64, copy=True)
        except (OverflowError, TypeError, ValueError):
            raise CertificateError("gram data: basis must hold integer exponents") from None
        gram = np.array(self.gram, dtype=float, copy=True)
        if basis.ndim != 2:
            raise CertificateError("gram data: basis must be a 2-D array of exponents")
        s = basis.shape[0]
        if gram.shape != (s, s):
            raise CertificateError(
                f"gram data: gram has shape {gram.shape} but the basis has {s} monomials"
            )
        if np.any(basis < 0):
            raise CertificateError("gram data: negative exponent in basis")
        if np.any(basis > MAX_EXPONENT):
            raise CertificateError(f"gram data: basis exponent exceeds the limit {MAX_EXPONENT}")
        if not np.all(np.isfinite(gram)):
            raise CertificateError("gram data: gram has non-finite entries")
        if not np.array_equal(gram, gram.T):
            raise CertificateError("gram data: gram not symmetric")
        basis.flags.writeable = False
        gram.flags.writeable = False
        object.__setattr__(self, "basis", basis)
        object.__setattr__(self, "gram", gram)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GramData):
            return NotImplemented
        return np.array_equal(self.basis, other.basis) and np.array_equal(self.gram, other.gram)

    __hash__ = None  # type: ignore[assignment]

    @property
    def size(self) -> int:
        """Number of basis monomials."""
        return int(self.basis.shape[0])

    def to_json(self) -> dict[str, list]:
        """Return the schema's ``{"basis", "gram"}`` object."""
        return {
            "basis": self.basis.tolist(),
            "gram": [[format_number(v) for v in row] for row in self.gram.tolist()],
        }

    @classmethod
    def from_json(cls, data: Any, nvars: int, where: str) -> GramData:
        """Read a Gram object, requiring exact binary floats.

        Parameters
        ----------
        data : dict
            ``{"basis": [[...], ...], "gram": [[str, ...], ...]}``.
        nvars : int
            Number of variables of the constraint.
        where : str
            Key path used in error messages.

        Returns
        -------
        GramData

        Raises
        ------
        CertificateError
            If malformed, not symmetric or an entry is not a binary float.
        """
        if not isinstance(data, Mapping):
            raise CertificateError(f"{where}: expected a Gram object")
        only_keys(data, ("basis", "gram"), where)
        basis = exponent_rows(require(data, "basis", where), join(where, "basis"), nvars)
        s = len(basis)
        wg = join(where, "gram")
        rows = as_list(require(data, "gram", where), wg, s)
        gram = np.zeros((s, s))
        for i, row in enumerate(rows):
            wr = join(wg, i)
            for j, v in enumerate(as_list(row, wr, s)):
                gram[i, j] = exact_float(v, join(wr, j))
        if not np.array_equal(gram, gram.T):
            raise CertificateError(f"{wg}: not symmetric")
        return cls(np.array(basis, dtype=np.int64).reshape(s, nvars), gram)


@dataclasses.dataclass(frozen=True)
class SOSConstraintData:
    """One SOS constraint of a certificate (see ``docs/certificate.md``).

    Parameters
    ----------
    name : str
        Constraint name.
    condition : {"contraction", "metric_lower", "metric_upper"}
        Which matrix ``P(x)`` is certified.
    margin : Fraction
        The claim is ``T' (P(x) - margin I) T >= 0`` on the domain.
    congruence : tuple of tuple of Fraction, shape ``(n, k)``
        The matrix `T`.
    variables : tuple of str
        The n scaled states followed by the k auxiliary variables.
    sos : GramData
        Gram data of ``s_0``.
    multipliers : tuple of (int, GramData)
        ``(generator, gram)`` for each multiplier ``s_i`` of a domain
        inequality.
    equality_multipliers : tuple of (int, ExactPolynomial)
        ``(generator, t_j)`` for each multiplier of a domain equality.

    Attributes
    ----------
    name, condition, margin, congruence, variables, sos, multipliers,
    equality_multipliers
        As given.
    """

    name: str
    condition: str
    margin: Fraction
    congruence: tuple[tuple[Fraction, ...], ...]
    variables: tuple[str, ...]
    sos: GramData
    multipliers: tuple[tuple[int, GramData], ...] = ()
    equality_multipliers: tuple[tuple[int, ExactPolynomial], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", to_fraction(self.margin, "margin"))
        cong = tuple(tuple(to_fraction(v, "congruence") for v in row) for row in self.congruence)
        object.__setattr__(self, "congruence", cong)
        object.__setattr__(self, "variables", tuple(self.variables))
        object.__setattr__(self, "multipliers", tuple((int(g), q) for g, q in self.multipliers))
        object.__setattr__(
            self,
            "equality_multipliers",
            tuple((int(g), p) for g, p in self.equality_multipliers),
        )

    def to_json(self) -> dict[str, Any]:
        """Return the schema's constraint object."""
        return {
            "name": self.name,
            "condition": self.condition,
            "margin": format_number(self.margin),
            "congruence": [[format_number(v) for v in row] for row in self.congruence],
            "variables": list(self.variables),
            "sos": self.sos.to_json(),
            "multipliers": [{"generator": g, "sos": q.to_json()} for g, q in self.multipliers],
            "equality_multipliers": [
                {"generator": g, "poly": p.to_json()} for g, p in self.equality_multipliers
            ],
        }


def _poly_matrix_json(rows: tuple[tuple[ExactPolynomial, ...], ...]) -> list:
    return [[p.to_json() for p in row] for row in rows]


@dataclasses.dataclass
class Certificate:
    """A CCM certificate: system, domain, metric and SOS constraints.

    Parameters and attributes follow ``docs/certificate.md``; numbers are
    Fractions, polynomials :class:`ExactPolynomial` in the states.

    Attributes
    ----------
    name : str
    states, inputs : tuple of str
    f : tuple of ExactPolynomial, length n
    B : tuple of tuple of ExactPolynomial, shape ``(n, m)``
    Bw : tuple of tuple of ExactPolynomial, shape ``(n, p)``, or None
    domain : Domain
        One of the registered kinds (:mod:`sosccm.certificate.domains`); a
        plain dict ``{"kind": ..., <the kind's keys>}`` with numbers is read
        like a file's ``domain``.
    scaling_center, scaling_halfwidth : tuple of Fraction
    form : str
        A registered form (:mod:`sosccm.certificate.forms`): ``"rho"``,
        ``"bperp"``, ``"analysis"``, ``"guaranteed_cost"``, ...
    W : tuple of tuple of ExactPolynomial, shape ``(n, n)``
    fields : dict
        The form's own ``metric`` fields, validated by the form: ``{"rho":
        ExactPolynomial}`` for form rho, ``{"cost_Q", "cost_R"}`` (exact
        matrices) for guaranteed cost, ``{}`` for bperp and analysis.
    extensions : dict
        Extension name -> its validated fields (:mod:`sosccm.certificate.extensions`):
        extra claims beside the form's.
    lam, eps, alpha1 : Fraction
    alpha2 : Fraction or None
    constraints : tuple of SOSConstraintData
    solver : dict
        Informational.
    verification : dict or None
        Informational; never trusted by the verifier.
    sosccm_version : str
    sha256 : str
        SHA-256 of the canonical content. For a loaded file it is the hash
        of the document as read; computed when left empty.
    sha256_ok : bool
        False if a loaded file's stored hash did not match its content.
    """

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    f: tuple[ExactPolynomial, ...]
    B: tuple[tuple[ExactPolynomial, ...], ...]
    domain: Domain
    scaling_center: tuple[Fraction, ...]
    scaling_halfwidth: tuple[Fraction, ...]
    form: str
    W: tuple[tuple[ExactPolynomial, ...], ...]
    lam: Fraction
    eps: Fraction
    alpha1: Fraction
    alpha2: Fraction | None
    constraints: tuple[SOSConstraintData, ...]
    fields: dict[str, Any] = dataclasses.field(default_factory=dict)
    extensions: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    Bw: tuple[tuple[ExactPolynomial, ...], ...] | None = None
    solver: dict[str, Any] = dataclasses.field(default_factory=dict)
    verification: dict[str, Any] | None = None
    sosccm_version: str = ""
    sha256: str = ""
    sha256_ok: bool = dataclasses.field(default=True, compare=False)

    def __post_init__(self) -> None:
        if not self.sosccm_version:
            from sosccm import __version__

            self.sosccm_version = __version__
        self.states = tuple(self.states)
        self.inputs = tuple(self.inputs)
        self.f = tuple(self.f)
        self.B = tuple(tuple(r) for r in self.B)
        if self.Bw is not None:
            self.Bw = tuple(tuple(r) for r in self.Bw)
        self.W = tuple(tuple(r) for r in self.W)
        self.scaling_center = tuple(to_fraction(v, "scaling.center") for v in self.scaling_center)
        self.scaling_halfwidth = tuple(
            to_fraction(v, "scaling.halfwidth") for v in self.scaling_halfwidth
        )
        self.lam = to_fraction(self.lam, "metric.lambda")
        self.eps = to_fraction(self.eps, "metric.eps")
        self.alpha1 = to_fraction(self.alpha1, "metric.alpha1")
        if self.alpha2 is not None:
            self.alpha2 = to_fraction(self.alpha2, "metric.alpha2")
        # The form's fields go through its JSON form and back: they are
        # validated exactly as a loaded file's would be.
        schema = form(self.form)
        written = schema.write_fields(self.fields)
        self.fields = schema.read_fields(written, len(self.states), len(self.inputs), "metric")
        shape = (len(self.states), len(self.inputs))
        checked = {}
        for name, fields in self.extensions.items():
            ext = extension(name)
            if ext.forms and self.form not in ext.forms:
                raise CertificateError(
                    f"extensions.{name}: extends forms {', '.join(ext.forms)}, not {self.form!r}"
                )
            checked[name] = ext.read(ext.write(fields), shape, f"extensions.{name}")
        self.extensions = checked
        if not isinstance(self.domain, Domain):
            # A plain dict is read exactly as a file's domain would be.
            self.domain = domain_from_json(_json_numbers(self.domain), self.states)
        elif self.domain.variables != self.states:
            raise CertificateError("domain: its variables are not the states")
        self.constraints = tuple(self.constraints)
        if not self.sha256:
            self.sha256 = certificate_sha256(self)

    @property
    def nstates(self) -> int:
        """Number of states n."""
        return len(self.states)

    def conditions(self) -> tuple[str, ...]:
        """Every SOS condition the certificate must hold, each exactly once."""
        out = form(self.form).conditions(self)
        for name, fields in self.extensions.items():
            out += extension(name).conditions(fields)
        return out

    def rows(self, condition: str) -> int:
        """Rows of the matrix of `condition` (the congruence's row count)."""
        for name, fields in self.extensions.items():
            ext = extension(name)
            if condition in ext.conditions(fields):
                return ext.rows_of(condition, self.nstates, len(self.inputs), fields)
        return form(self.form).rows(condition, self.nstates)

    def margin(self, condition: str) -> Fraction | None:
        """The margin `condition` must carry: its own, plus what extensions add to it."""
        for name, fields in self.extensions.items():
            ext = extension(name)
            if condition in ext.conditions(fields):
                return ext.margin(condition, self)
        base = form(self.form).margin(condition, self)
        if base is None:
            return None
        return base + sum(
            (extension(name).extra_margin(condition, self) for name in self.extensions),
            Fraction(0),
        )

    def to_dict(self, with_sha256: bool = True) -> dict[str, Any]:
        """Return the JSON document (plain data, numbers as strings).

        Parameters
        ----------
        with_sha256 : bool, default True
            Include the ``sha256`` key, recomputed from the content.

        Returns
        -------
        dict
        """
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "sosccm_version": self.sosccm_version,
            "name": self.name,
            "system": {
                "states": list(self.states),
                "inputs": list(self.inputs),
                "f": [p.to_json() for p in self.f],
                "B": _poly_matrix_json(self.B),
                "Bw": None if self.Bw is None else _poly_matrix_json(self.Bw),
            },
            "domain": self.domain.to_json(),
            "scaling": {
                "center": [format_number(v) for v in self.scaling_center],
                "halfwidth": [format_number(v) for v in self.scaling_halfwidth],
            },
            "metric": {
                "form": self.form,
                "W": _poly_matrix_json(self.W),
                "lambda": format_number(self.lam),
                "eps": format_number(self.eps),
                "alpha1": format_number(self.alpha1),
                "alpha2": None if self.alpha2 is None else format_number(self.alpha2),
                "rate_convention": RATE_CONVENTION,
                **form(self.form).write_fields(self.fields),
            },
            "extensions": {
                name: extension(name).write(fields) for name, fields in self.extensions.items()
            },
            "constraints": [c.to_json() for c in self.constraints],
            "solver": plain(self.solver),
            "verification": None if self.verification is None else plain(self.verification),
        }
        if with_sha256:
            doc["sha256"] = hash_document(doc)
        return doc


# ---------------------------------------------------------------------------
# hashing


def _json_numbers(value: Any) -> Any:
    # Plain data with numbers (and exact polynomials) in their JSON form; a
    # polynomial's JSON (integer exponents) is not converted again.
    if isinstance(value, Mapping):
        return {k: _json_numbers(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_numbers(v) for v in value]
    if isinstance(value, ExactPolynomial):
        return value.to_json()
    if isinstance(value, (int, float, Fraction, np.integer, np.floating)) and not isinstance(
        value, bool
    ):
        return format_number(value)
    return value


def plain(value: Any) -> Any:
    # Informational blocks may hold numpy scalars or Fractions; JSON needs
    # plain types, and the hash must see exactly what the file holds.
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, Fraction):
        return format_number(value)
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)
    return value


def hash_document(doc: Mapping[str, Any]) -> str:
    body = {k: v for k, v in doc.items() if k != "sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def certificate_sha256(cert: Certificate | Mapping[str, Any]) -> str:
    """Return the SHA-256 of a certificate's canonical content.

    Parameters
    ----------
    cert : Certificate or dict
        A certificate, or a JSON document (its ``sha256`` key is ignored).

    Returns
    -------
    str
        Hex digest of ``json.dumps(doc, sort_keys=True, separators=(",",
        ":"), ensure_ascii=True)`` of the document without ``sha256``.
    """
    if isinstance(cert, Certificate):
        return hash_document(cert.to_dict(with_sha256=False))
    return hash_document(cert)
