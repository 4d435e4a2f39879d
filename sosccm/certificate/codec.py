"""Reading, validating and writing certificate files.

Loading validates the document strictly and raises
:class:`~sosccm.errors.CertificateError` naming the offending key path;
writing is atomic and sets the document's SHA-256. The file is untrusted:
before any number is converted, its size, nesting, integers and the sizes
that decide the verifier's work are checked against
:mod:`sosccm.certificate.limits`.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from typing import Any

from sosccm._files import InputFileError, atomic_write_text, read_input_text
from sosccm.certificate.domains import domain_from_json
from sosccm.certificate.extensions import extension
from sosccm.certificate.forms import METRIC_BOUNDS, Form, form
from sosccm.certificate.jsonpath import (
    as_list,
    file_name,
    join,
    number_list,
    number_matrix,
    only_keys,
    require,
    string_list,
)
from sosccm.certificate.limits import (
    MAX_CERTIFICATE_BYTES,
    MAX_CERTIFICATE_TERMS,
    MAX_CONSTRAINTS,
    MAX_GRAM_ENTRIES,
    MAX_GRAM_SIZE,
    MAX_INPUTS,
    MAX_JSON_DEPTH,
    MAX_JSON_INTEGER_DIGITS,
    MAX_POLYNOMIAL_TERMS,
    MAX_STATES,
)
from sosccm.certificate.model import (
    FORMAT,
    RATE_CONVENTION,
    VERSION,
    Certificate,
    ExactPolynomial,
    GramData,
    SOSConstraintData,
    hash_document,
)
from sosccm.certificate.numbers import parse_number
from sosccm.errors import CertificateError

__all__ = [
    "check_document_size",
    "from_document",
    "read_document",
    "load_certificate",
    "save_certificate",
]

SHA256_RE = re.compile(r"[0-9a-f]{64}")
VERSION_RE = re.compile(r"[0-9A-Za-z.+_-]{1,32}")
# The metric keys of every form; a form adds its own (Form.fields).
METRIC_KEYS = ("form", "W", "lambda", "eps", "alpha1", "alpha2", "rate_convention")


def _poly_matrix(
    value: Any, where: str, rows: int, cols: int | None, nvars: int
) -> tuple[tuple[ExactPolynomial, ...], ...]:
    items = as_list(value, where, rows)
    out = []
    for i, row in enumerate(items):
        wr = join(where, i)
        row = as_list(row, wr, cols)
        if cols is None:
            cols = len(row)
        out.append(
            tuple(ExactPolynomial.from_json(p, nvars, join(wr, j)) for j, p in enumerate(row))
        )
    return tuple(out)


def _constraint_from_json(
    data: Any, where: str, n: int, m: int, nineq: int, neq: int, schema: Form, exts: Mapping
) -> SOSConstraintData:
    if not isinstance(data, Mapping):
        raise CertificateError(f"{where}: expected an object")
    keys = (
        "name",
        "condition",
        "margin",
        "congruence",
        "variables",
        "sos",
        "multipliers",
        "equality_multipliers",
    )
    only_keys(data, keys, where)
    name = require(data, "name", where)
    if not isinstance(name, str):
        raise CertificateError(f"{where}.name: expected a string")
    condition = require(data, "condition", where)
    by_extension = {
        c: (extension(name), exts[name])
        for name in exts
        for c in extension(name).conditions(exts[name])
    }
    known = (schema.condition, *METRIC_BOUNDS, *by_extension)
    if condition not in known:
        raise CertificateError(
            f"{where}.condition: {condition!r} is not a condition of this certificate"
            f" ({', '.join(known)})"
        )
    margin = parse_number(require(data, "margin", where), f"{where}.margin")
    if condition in by_extension:
        owner, owner_fields = by_extension[condition]
        rows = owner.rows_of(condition, n, m, owner_fields)
    else:
        rows = schema.rows(condition, n)
    cong = number_matrix(require(data, "congruence", where), f"{where}.congruence", rows)
    k = len(cong[0]) if cong else 0
    if k == 0:
        raise CertificateError(f"{where}.congruence: needs at least one column")
    variables = string_list(require(data, "variables", where), f"{where}.variables")
    if len(variables) != n + k:
        raise CertificateError(
            f"{where}.variables: expected {n + k} names (n states + k columns of the congruence),"
            f" found {len(variables)}"
        )
    nv = n + k
    sos = GramData.from_json(require(data, "sos", where), nv, f"{where}.sos")
    mults = []
    wm = f"{where}.multipliers"
    for i, m in enumerate(as_list(require(data, "multipliers", where), wm)):
        wi = join(wm, i)
        if not isinstance(m, Mapping):
            raise CertificateError(f"{wi}: expected an object")
        only_keys(m, ("generator", "sos"), wi)
        g = require(m, "generator", wi)
        if isinstance(g, bool) or not isinstance(g, int) or not 0 <= g < nineq:
            raise CertificateError(
                f"{wi}.generator: must index one of the {nineq} domain inequalities"
            )
        mults.append((g, GramData.from_json(require(m, "sos", wi), nv, f"{wi}.sos")))
    eqm = []
    we = f"{where}.equality_multipliers"
    for j, e in enumerate(as_list(require(data, "equality_multipliers", where), we)):
        wj = join(we, j)
        if not isinstance(e, Mapping):
            raise CertificateError(f"{wj}: expected an object")
        only_keys(e, ("generator", "poly"), wj)
        g = require(e, "generator", wj)
        if isinstance(g, bool) or not isinstance(g, int) or not 0 <= g < neq:
            raise CertificateError(f"{wj}.generator: must index one of the {neq} domain equalities")
        eqm.append((g, ExactPolynomial.from_json(require(e, "poly", wj), nv, f"{wj}.poly")))
    return SOSConstraintData(
        name, condition, margin, cong, variables, sos, tuple(mults), tuple(eqm)
    )


def from_document(doc: Mapping[str, Any]) -> Certificate:
    """Validate a parsed JSON document and build the certificate.

    Returns
    -------
    Certificate
        ``sha256`` is the stored hash; ``sha256_ok`` tells whether it matches
        the content.

    Raises
    ------
    CertificateError
        If the document violates the schema; the message names the key path.
    """
    if not isinstance(doc, Mapping):
        raise CertificateError("certificate: expected a JSON object")
    check_document_size(doc)
    top = (
        "format",
        "version",
        "sosccm_version",
        "name",
        "sha256",
        "system",
        "domain",
        "scaling",
        "metric",
        "extensions",
        "constraints",
        "solver",
        "verification",
    )
    only_keys(doc, top, "")
    if require(doc, "format", "") != FORMAT:
        raise CertificateError(f"format: expected {FORMAT!r}")
    version = require(doc, "version", "")
    if isinstance(version, bool) or version != VERSION:
        raise CertificateError(f"version: unsupported version {version!r}")
    sosccm_version = require(doc, "sosccm_version", "")
    name = require(doc, "name", "")
    stored = require(doc, "sha256", "")
    if not isinstance(stored, str) or not SHA256_RE.fullmatch(stored):
        raise CertificateError("sha256: expected 64 lower-case hex digits")
    if not isinstance(sosccm_version, str) or not VERSION_RE.fullmatch(sosccm_version):
        raise CertificateError("sosccm_version: expected a version string such as 0.1.0")
    for key, value in (("sosccm_version", sosccm_version), ("name", name), ("sha256", stored)):
        if not isinstance(value, str):
            raise CertificateError(f"{key}: expected a string")
    # The name becomes file names and the generated module's name.
    file_name(name, "name")

    system = require(doc, "system", "")
    only_keys(system, ("states", "inputs", "f", "B", "Bw"), "system")
    states = string_list(require(system, "states", "system"), "system.states")
    n = len(states)
    if n == 0:
        raise CertificateError("system.states: needs at least one state")
    inputs = string_list(require(system, "inputs", "system"), "system.inputs")
    m = len(inputs)
    f_json = as_list(require(system, "f", "system"), "system.f", n)
    f = tuple(ExactPolynomial.from_json(p, n, f"system.f[{i}]") for i, p in enumerate(f_json))
    B = _poly_matrix(require(system, "B", "system"), "system.B", n, m, n)
    bw_json = require(system, "Bw", "system")
    Bw = None if bw_json is None else _poly_matrix(bw_json, "system.Bw", n, None, n)

    domain = domain_from_json(require(doc, "domain", ""), states)
    scaling = require(doc, "scaling", "")
    only_keys(scaling, ("center", "halfwidth"), "scaling")
    center = number_list(require(scaling, "center", "scaling"), "scaling.center", n)
    halfwidth = number_list(require(scaling, "halfwidth", "scaling"), "scaling.halfwidth", n)
    for i, h in enumerate(halfwidth):
        if h <= 0:
            raise CertificateError(f"scaling.halfwidth[{i}]: must be positive")

    metric = require(doc, "metric", "")
    schema = form(require(metric, "form", "metric"))
    only_keys(metric, METRIC_KEYS + schema.fields, "metric")
    fields = schema.read_fields(metric, n, m, "metric")
    W = _poly_matrix(require(metric, "W", "metric"), "metric.W", n, n, n)
    lam = parse_number(require(metric, "lambda", "metric"), "metric.lambda")
    eps = parse_number(require(metric, "eps", "metric"), "metric.eps")
    alpha1 = parse_number(require(metric, "alpha1", "metric"), "metric.alpha1")
    a2 = require(metric, "alpha2", "metric")
    alpha2 = None if a2 is None else parse_number(a2, "metric.alpha2")
    if require(metric, "rate_convention", "metric") != RATE_CONVENTION:
        raise CertificateError(f"metric.rate_convention: expected {RATE_CONVENTION!r}")

    ext_json = require(doc, "extensions", "")
    if not isinstance(ext_json, Mapping):
        raise CertificateError("extensions: expected an object")
    shape = (n, m)
    exts = {
        name: extension(name).read(data, shape, f"extensions.{name}")
        for name, data in ext_json.items()
    }
    nineq, neq = len(domain.inequalities()), len(domain.equalities())
    cons_json = as_list(require(doc, "constraints", ""), "constraints")
    constraints = tuple(
        _constraint_from_json(c, f"constraints[{i}]", n, m, nineq, neq, schema, exts)
        for i, c in enumerate(cons_json)
    )
    solver = require(doc, "solver", "")
    if not isinstance(solver, Mapping):
        raise CertificateError("solver: expected an object")
    verification = require(doc, "verification", "")
    if verification is not None and not isinstance(verification, Mapping):
        raise CertificateError("verification: expected an object or null")

    return Certificate(
        name=name,
        states=states,
        inputs=inputs,
        f=f,
        B=B,
        Bw=Bw,
        domain=domain,
        scaling_center=center,
        scaling_halfwidth=halfwidth,
        form=schema.name,
        W=W,
        fields=fields,
        extensions=exts,
        lam=lam,
        eps=eps,
        alpha1=alpha1,
        alpha2=alpha2,
        constraints=constraints,
        solver=dict(solver),
        verification=None if verification is None else dict(verification),
        sosccm_version=sosccm_version,
        sha256=stored,
        sha256_ok=stored == hash_document(doc),
    )


def read_document(source: str | os.PathLike[str] | Mapping[str, Any]) -> Mapping[str, Any]:
    """The JSON document of a certificate file (a mapping is returned as is).

    The file must be a regular file of at most
    :data:`~sosccm.certificate.limits.MAX_CERTIFICATE_BYTES` bytes of UTF-8
    JSON whose top level is an object; its nesting, integers and sizes are
    checked by :func:`check_document_size`.

    Raises
    ------
    CertificateError
        ``"<file>: <problem>"`` if the file cannot be read, is not a regular
        file, is too large, empty, not UTF-8 or not JSON, or exceeds a limit.
    """
    if isinstance(source, Mapping):
        return source
    path = os.fspath(source)
    try:
        text = read_input_text(path, MAX_CERTIFICATE_BYTES)
    except InputFileError as exc:
        raise CertificateError(f"{path}: {exc}") from None
    try:
        doc = json.loads(text, parse_int=_json_integer)
    except json.JSONDecodeError as exc:
        raise CertificateError(f"{path}: invalid JSON: {exc}") from None
    except RecursionError:
        raise CertificateError(
            f"{path}: invalid JSON: nested deeper than the limit of {MAX_JSON_DEPTH} levels"
        ) from None
    if not isinstance(doc, Mapping):
        raise CertificateError(f"{path}: expected a JSON object at the top level")
    try:
        check_document_size(doc)
    except CertificateError as exc:
        raise CertificateError(f"{path}: {exc}") from None
    return doc


class _LongInteger:
    """A JSON integer with too many digits, kept (unconverted) so that the
    size check can name its key path; converting it could take quadratic
    time, and printing it fails beyond 4,300 digits."""

    def __init__(self, digits: int) -> None:
        self.digits = digits

    def __repr__(self) -> str:
        return f"<integer of {self.digits} digits>"


def _json_integer(text: str) -> int | _LongInteger:
    digits = len(text.lstrip("-"))
    return int(text) if digits <= MAX_JSON_INTEGER_DIGITS else _LongInteger(digits)


def _path(keys: tuple[str | int, ...]) -> str:
    where = ""
    for key in keys:
        where = join(where, key)
    return where or "certificate"


def check_document_size(doc: Mapping[str, Any]) -> None:
    """Refuse a document whose sizes exceed :mod:`sosccm.certificate.limits`.

    One pass over the containers, before any number is converted: the
    nesting depth, JSON integers, the number of states and inputs, the terms
    of every polynomial object (``{"exponents", "coefficients"}``) and their
    sum, the side of every Gram object (``{"basis", "gram"}``) and the sum of
    the squared sides (the verifier's work grows with both sums), and the
    number of constraints.
    Anything of the wrong type is left to the schema check.

    Raises
    ------
    CertificateError
        Naming the key path and the limit.
    """
    system = doc.get("system")
    if isinstance(system, Mapping):
        for key, limit in (("states", MAX_STATES), ("inputs", MAX_INPUTS)):
            names = system.get(key)
            if isinstance(names, list) and len(names) > limit:
                raise CertificateError(
                    f"system.{key}: {len(names)} {key}; the limit is {limit} (larger problems "
                    "are out of reach of SOS programming)"
                )
    constraints = doc.get("constraints")
    if isinstance(constraints, list) and len(constraints) > MAX_CONSTRAINTS:
        raise CertificateError(
            f"constraints: {len(constraints)} constraints; the limit is {MAX_CONSTRAINTS}"
        )
    terms = gram_entries = 0
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(doc, ())]
    while stack:
        node, keys = stack.pop()
        if len(keys) >= MAX_JSON_DEPTH:
            raise CertificateError(
                f"{_path(keys[:8])}...: nested deeper than the limit of {MAX_JSON_DEPTH} levels"
            )
        if isinstance(node, Mapping):
            more_terms, more_entries = _object_size(node, keys)
            terms, gram_entries = terms + more_terms, gram_entries + more_entries
            if terms > MAX_CERTIFICATE_TERMS:
                raise CertificateError(
                    f"{_path(keys)}: more than {MAX_CERTIFICATE_TERMS} polynomial terms in the file"
                )
            if gram_entries > MAX_GRAM_ENTRIES:
                raise CertificateError(
                    f"{_path(keys)}: more than {MAX_GRAM_ENTRIES} Gram entries in the file "
                    "(the sum of the squared sides of the Gram blocks)"
                )
            items = node.items()
        else:
            items = enumerate(node)
        for key, value in items:
            if isinstance(value, dict | list):
                stack.append((value, (*keys, key)))
            elif type(value) is _LongInteger:
                raise CertificateError(
                    f"{_path((*keys, key))}: integer of {value.digits} digits; the limit is "
                    f"{MAX_JSON_INTEGER_DIGITS}"
                )


def _object_size(node: Mapping[str, Any], keys: tuple[str | int, ...]) -> tuple[int, int]:
    """Check a polynomial or Gram object's size; return (its terms, its Gram entries)."""
    exponents = node.get("exponents")
    terms = len(exponents) if isinstance(exponents, list) and "coefficients" in node else 0
    if terms > MAX_POLYNOMIAL_TERMS:
        raise CertificateError(
            f"{_path((*keys, 'exponents'))}: {terms} terms; the limit is "
            f"{MAX_POLYNOMIAL_TERMS} per polynomial"
        )
    basis, gram = node.get("basis"), node.get("gram")
    if not (isinstance(basis, list) and isinstance(gram, list)):
        return terms, 0
    side = max(len(basis), len(gram))
    if side > MAX_GRAM_SIZE:
        raise CertificateError(
            f"{_path((*keys, 'basis'))}: Gram block of side {side}; the limit is {MAX_GRAM_SIZE}"
        )
    return terms, side * side


def load_certificate(
    source: str | os.PathLike[str] | Mapping[str, Any], check_sha256: bool = False
) -> Certificate:
    """Read and validate a certificate.

    Parameters
    ----------
    source : path or dict
        A ``.cert.json`` file or an already parsed document.
    check_sha256 : bool, default False
        Raise if the stored hash does not match the content. When False the
        mismatch is recorded in ``Certificate.sha256_ok`` (and
        :func:`sosccm.verify.check` reports it as a failure).

    Returns
    -------
    Certificate

    Raises
    ------
    CertificateError
        If the file cannot be read, is not JSON or violates the schema; the
        message names the key path (e.g. ``constraints[2].sos.gram: not
        symmetric``).
    """
    doc = read_document(source)
    cert = from_document(doc)
    if check_sha256 and not cert.sha256_ok:
        raise CertificateError("sha256: does not match the content (file altered after writing)")
    return cert


def save_certificate(cert: Certificate, path: str | os.PathLike[str]) -> str:
    """Write a certificate atomically and set its ``sha256``.

    The document goes to a temporary file in the target directory, which
    then replaces `path` (``os.replace``), so readers never see a partial
    file. Equal content gives byte-identical files.

    Parameters
    ----------
    cert : Certificate
        The certificate; its ``sha256`` is updated to the written hash.
    path : path-like
        Destination, conventionally ``<name>.cert.json``.

    Returns
    -------
    str
        The SHA-256 hex digest written.
    """
    doc = cert.to_dict(with_sha256=True)
    text = json.dumps(doc, sort_keys=True, indent=1, ensure_ascii=True) + "\n"
    atomic_write_text(path, text)
    cert.sha256 = doc["sha256"]
    cert.sha256_ok = True
    return cert.sha256
