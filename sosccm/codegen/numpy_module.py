"""Write a proved metric as a standalone numpy module.

The module interface is specified in ``docs/metric_module.md``; the runtime
controller reads metrics only through it. Every polynomial group (W with
dW/dx, f with A, B, Bw, rho, the domain) becomes one monomial table and one
coefficient matrix, so each call costs one monomial evaluation and one
matrix product. Derivatives are taken in exact arithmetic before rounding.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from types import ModuleType
from typing import Any

import sosccm
from sosccm._files import atomic_write_text
from sosccm.certificate.codec import load_certificate
from sosccm.certificate.extensions import extension
from sosccm.certificate.forms import form
from sosccm.certificate.model import Certificate, ExactPolynomial
from sosccm.codegen._docstring import module_docstring, unverified_banner
from sosccm.codegen._emit import (
    assignment,
    checked_file_name,
    checked_name,
    comment,
    docstring,
    float_literal,
    hex_digest,
    int_literal,
    int_tuple,
    packed_assignment,
)
from sosccm.codegen._integrity import integrity_lines, seal
from sosccm.codegen._inverse import UNROLL_MAX, emit_inverse_1
from sosccm.codegen._plan import PLAN_HELPER, PlanEntry, emit_plans
from sosccm.codegen._terms import (
    MonomialTable,
    Terms,
    coefficient_triplets,
    derivative,
    monomial_runs,
    monomial_table,
    to_float,
)
from sosccm.errors import CertificateError

__all__ = ["generate_metric_module", "write_metric_module", "module_name", "is_verified"]

# Equalities of a semialgebraic domain hold only approximately in floats.
EQUALITY_TOLERANCE = 1e-9


def module_name(cert: Certificate) -> str:
    """Return the import name ``<name>_metric`` of the module for `cert`.

    The name follows the system-file rule (1-64 of ``A-Z a-z 0-9 _ -``, not
    starting with ``-``); ``-`` becomes ``_``, and a leading digit gets the
    prefix ``system_``.

    Raises
    ------
    CertificateError
        If the certificate's name breaks that rule.
    """
    base = checked_file_name(cert.name, "name").replace("-", "_")
    if base[0].isdigit():
        base = "system_" + base
    return checked_name(base + "_metric", "module name")


def is_verified(cert: Certificate, report: Any | None) -> bool:
    """Return True if `report` is a successful proof of exactly `cert`.

    Parameters
    ----------
    cert : Certificate
        The certificate.
    report : VerificationReport or None
        Result of ``sosccm.verify.check``; anything with ``proved`` and
        ``certificate_sha256`` attributes is accepted.

    Returns
    -------
    bool
        ``report.proved is True``, the hashes agree, and the certificate's
        stored hash matches its content.
    """
    if report is None or getattr(report, "proved", False) is not True:
        return False
    sha = getattr(report, "certificate_sha256", None)
    return bool(cert.sha256) and sha == cert.sha256 and bool(cert.sha256_ok)


# ---------------------------------------------------------------------------
# exact polynomials of the certificate


def _terms(poly: ExactPolynomial) -> Terms:
    return {e: c for e, c in zip(poly.exponents, poly.coefficients, strict=True) if c != 0}


def _matrix_terms(rows: Sequence[Sequence[ExactPolynomial]]) -> list[Terms]:
    # Row-major flattening, matching ``reshape(rows, cols)``.
    return [_terms(p) for row in rows for p in row]


def _symmetric_w(cert: Certificate) -> list[Terms]:
    n = len(cert.states)
    w = _matrix_terms(cert.W)
    for i in range(n):
        for j in range(i + 1, n):
            if w[i * n + j] != w[j * n + i]:
                raise CertificateError(f"metric.W: entries ({i}, {j}) and ({j}, {i}) differ")
    return w


# ---------------------------------------------------------------------------
# source emission


@dataclass(frozen=True)
class _Group:
    """A set of polynomial columns evaluated by one ``monomials @ C``."""

    name: str  # lower-case prefix of the generated helpers
    columns: list[Terms]
    table: MonomialTable

    @property
    def upper(self) -> str:
        return self.name.upper()


def _group(name: str, columns: list[Terms], nvars: int) -> _Group:
    return _Group(name, columns, monomial_table(columns, nvars))


def _emit_group(group: _Group) -> list[str]:
    table, up = group.table, group.upper
    rows, cols, values = coefficient_triplets(table, group.columns, group.name)
    lines = [
        comment(
            f"{group.name}: {table.size} monomials x {len(group.columns)} columns, "
            f"{len(values)} non-zero coefficients."
        ),
        "# fmt: off",
    ]
    lines += packed_assignment(f"_{up}_EXPONENTS", [int_tuple(e) for e in table.exponents])
    lines += packed_assignment(f"_{up}_PARENTS", [int_literal(p) for p in table.parents])
    lines += packed_assignment(f"_{up}_VARIABLES", [int_literal(v) for v in table.variables])
    lines += packed_assignment(f"_{up}_ROWS", [int_literal(r) for r in rows])
    lines += packed_assignment(f"_{up}_COLS", [int_literal(c) for c in cols])
    lines += packed_assignment(f"_{up}_VALUES", [float_literal(v) for v in values])
    lines += packed_assignment(f"_{up}_RUNS", [int_tuple(run) for run in monomial_runs(table)])
    lines += [
        f"_{up}_COEF = _dense({int_tuple((table.size, len(group.columns)))}, "
        f"_{up}_ROWS, _{up}_COLS, _{up}_VALUES)",
        f"_{up}_TABLE = _levels(_{up}_PARENTS, _{up}_VARIABLES, {int_tuple(table.bounds)})",
        "# fmt: on",
        "",
        "",
    ]
    lines += _emit_single_monomials(group)
    lines += _emit_batch_monomials(group)
    return lines


def _emit_single_monomials(group: _Group) -> list[str]:
    # Straight-line float arithmetic: for one state this beats any numpy
    # indexing, whose per-call overhead dominates at these sizes.
    table = group.table
    names = ["1.0"]
    body: list[str] = []
    for k in sorted(set(table.variables)):
        body.append(f"    x{k} = xs[{k}]")
    for r in range(1, table.size):
        parent, k = table.parents[r - 1], table.variables[r - 1]
        if parent == 0:
            names.append(f"x{k}")
            continue
        names.append(f"t{r}")
        body.append(f"    t{r} = {names[parent]} * x{k}")
    lines = [
        f"def _{group.name}_monomials_1(xs):",
        f'    """Monomials of the {group.name} table at one state (a list of floats)."""',
    ]
    lines += body
    flat = "    return np.array((" + ", ".join(names) + ("," if len(names) == 1 else "") + "))"
    if len(flat) <= 88:
        lines.append(flat)
    else:
        lines += ["    return np.array(", "        ("]
        lines += [f"            {name}," for name in names]
        lines += ["        )", "    )"]
    return lines + ["", ""]


# A block of rows costs one numpy call (about 1 us at small batches), a
# degree level of the generic ``_monomials`` about four; beyond this many
# blocks per level the generic loop is used.
_MAX_RUNS_PER_LEVEL = 3


def _emit_batch_monomials(group: _Group) -> list[str]:
    # One numpy operation per block of rows (see monomial_runs) instead of
    # two gathers and a product per degree: at the batch sizes of a control
    # step (about 10 states) the call count is the cost.
    table, up = group.table, group.upper
    runs = monomial_runs(table)
    lines = [
        f"def _{group.name}_monomials_n(xt):",
        f'    """Monomials of the {group.name} table at a batch of states, shape '
        f'({table.size}, N)."""',
    ]
    if len(runs) > _MAX_RUNS_PER_LEVEL * (len(table.bounds) - 1):
        return lines + [f"    return _monomials(xt, _{up}_TABLE)", "", ""]
    lines += [f"    mono = np.empty(({table.size}, xt.shape[1]))", "    mono[0].fill(1.0)"]
    for r0, r1, p0, k in runs:
        size = r1 - r0
        rows = str(r0) if size == 1 else f"{r0}:{r1}"
        if p0 == 0:
            variables = str(k) if size == 1 else f"{k}:{k + size}"
            lines.append(f"    mono[{rows}] = xt[{variables}]")
        else:
            parents = str(p0) if size == 1 else f"{p0}:{p0 + size}"
            lines.append(f"    np.multiply(mono[{parents}], xt[{k}], out=mono[{rows}])")
    return lines + ["    return mono", "", ""]


def _function(
    name: str,
    doc: str,
    group: _Group,
    coef: str,
    single: str,
    batch: str,
) -> list[str]:
    """A public function evaluating ``monomials @ coef``.

    `single` and `batch` are the expressions applied to the product ``r``
    for one state and for a batch. The product is written ``.dot``: for
    these 1-D and 2-D operands it is the same product, with about half the
    call overhead of the ``@`` operator (1 us against 2 at small sizes).
    """
    if single == "r" and batch == "r":
        return [
            f"def {name}(x):",
            f'    """{doc}"""',
            "    x = np.asarray(x, dtype=float)",
            "    if x.shape == _SHAPE:",
            f"        return _{group.name}_monomials_1(x.tolist()).dot({coef})",
            f"    return _{group.name}_monomials_n(_columns(x)).T.dot({coef})",
            "",
            "",
        ]
    return [
        f"def {name}(x):",
        f'    """{doc}"""',
        "    x = np.asarray(x, dtype=float)",
        "    if x.shape == _SHAPE:",
        f"        r = _{group.name}_monomials_1(x.tolist()).dot({coef})",
        f"        return {single}",
        f"    r = _{group.name}_monomials_n(_columns(x)).T.dot({coef})",
        f"    return {batch}",
        "",
        "",
    ]


_HELPERS = '''
def _dense(shape, rows, cols, values):
    """Coefficient matrix from its sparse entries."""
    coef = np.zeros(shape)
    coef[np.asarray(rows, dtype=np.intp), np.asarray(cols, dtype=np.intp)] = values
    return coef


def _levels(parents, variables, bounds):
    """Per-degree (lo, hi, parent rows, variables) slices of a monomial table."""
    parents = np.asarray(parents, dtype=np.intp)
    variables = np.asarray(variables, dtype=np.intp)
    levels = tuple(
        (lo, hi, parents[lo - 1 : hi - 1], variables[lo - 1 : hi - 1])
        for lo, hi in ((bounds[d], bounds[d + 1]) for d in range(len(bounds) - 1))
    )
    return bounds[-1], levels


def _columns(x):
    """Validate a batch of states and return it transposed, shape (n, N).

    A view: the monomial code reads each state row once, and a contiguous
    copy would cost as much as it saves.
    """
    if x.ndim != 2 or x.shape[1] != NSTATES:
        expected = f"({NSTATES},) or (N, {NSTATES})"
        raise ValueError(f"x has shape {x.shape}, expected {expected}")
    return x.T


def _monomials(xt, table):
    """Monomials at a batch of states, shape (T, N).

    Each degree level is one vectorised product of its parents (one degree
    lower) and one variable, so there is no Python loop over terms.
    """
    size, levels = table
    mono = np.empty((size, xt.shape[1]))
    mono[0] = 1.0
    for lo, hi, parents, variables in levels:
        np.multiply(mono[parents], xt[variables], out=mono[lo:hi])
    return mono


def _states(x):
    """Validate one state or a batch; return it as a float array."""
    x = np.asarray(x, dtype=float)
    if x.shape != _SHAPE:
        _columns(x)
    return x


def _inverse(w):
    """W^-1 from the Cholesky factor W = L L' as L^-T L^-1.

    numpy has no triangular solver, so the factor is inverted with
    np.linalg.inv; the Cholesky step also rejects a W that is not positive
    definite (numpy.linalg.LinAlgError), which can happen outside the domain.
    """
    inv_l = np.linalg.inv(np.linalg.cholesky(w))
    m = np.swapaxes(inv_l, -1, -2) @ inv_l
    return 0.5 * (m + np.swapaxes(m, -1, -2))'''


def _emit_functions(cert: Certificate, groups: dict[str, _Group]) -> list[str]:
    n, m = len(cert.states), len(cert.inputs)
    nn = n * n
    metric = groups["metric"]
    lines: list[str] = []
    planned: list[PlanEntry] = []

    def add(name: str, doc: str, group: _Group, coef: str, single: str, batch: str) -> None:
        lines.extend(_function(name, doc, group, coef, single, batch))
        planned.append((name, group.name, coef, batch))

    add(
        "W",
        f"Dual metric W(x), shape ({n}, {n}) or (N, {n}, {n}).",
        metric,
        "_W_COEF",
        f"r.reshape({n}, {n})",
        f"r.reshape(-1, {n}, {n})",
    )
    add(
        "dW_dx",
        f"dW_dx(x)[..., k, i, j] = d W_ij / d x_k, shape ({n}, {n}, {n}) or (N, {n}, {n}, {n}).",
        metric,
        "_DW_COEF",
        f"r.reshape({n}, {n}, {n})",
        f"r.reshape(-1, {n}, {n}, {n})",
    )
    add(
        "W_and_dW_dx",
        "(W(x), dW_dx(x)) from one shared monomial evaluation.",
        metric,
        "_METRIC_COEF",
        f"r[:{nn}].reshape({n}, {n}), r[{nn}:].reshape({n}, {n}, {n})",
        f"r[:, :{nn}].reshape(-1, {n}, {n}), r[:, {nn}:].reshape(-1, {n}, {n}, {n})",
    )
    lines += [] + _emit_inverse_functions(n)
    if "rho" in groups:
        add(
            "rho",
            "Multiplier rho(x) of the path-integral controller: a float, or shape (N,).",
            groups["rho"],
            "_RHO_VECTOR",
            "r",
            "r",
        )
    if "wrhob" in groups:
        add(
            "W_rho_B",
            "(W(x), rho(x), B(x)) from one shared monomial evaluation.",
            groups["wrhob"],
            "_WRHOB_COEF",
            f"r[:{nn}].reshape({n}, {n}), r[{nn}], r[{nn + 1}:].reshape({n}, {m})",
            f"r[:, :{nn}].reshape(-1, {n}, {n}), r[:, {nn}], r[:, {nn + 1}:].reshape(-1, {n}, {m})",
        )
    add("f", f"Drift f(x), shape ({n},) or (N, {n}).", groups["drift"], "_F_COEF", "r", "r")
    add(
        "A",
        f"Jacobian A(x)[i, j] = d f_i / d x_j, shape ({n}, {n}) or (N, {n}, {n}).",
        groups["drift"],
        "_A_COEF",
        f"r.reshape({n}, {n})",
        f"r.reshape(-1, {n}, {n})",
    )
    add(
        "B",
        f"Input matrix B(x), shape ({n}, {m}) or (N, {n}, {m}).",
        groups["input"],
        "_INPUT_COEF",
        f"r.reshape({n}, {m})",
        f"r.reshape(-1, {n}, {m})",
    )
    if "dist" in groups:
        p = len(groups["dist"].columns) // n
        add(
            "Bw",
            f"Disturbance input matrix Bw(x), shape ({n}, {p}) or (N, {n}, {p}).",
            groups["dist"],
            "_DIST_COEF",
            f"r.reshape({n}, {p})",
            f"r.reshape(-1, {n}, {p})",
        )
    lines += emit_plans(planned)
    lines += _emit_in_domain(cert, groups.get("domain")) + _emit_condition(cert)
    for name in cert.extensions:
        lines += ["", *extension(name).module_source(cert)]
    return lines


def _emit_condition(cert: Certificate) -> list[str]:
    """``condition_matrix(x)``: the claimed inequality as ``C(x) <= -EPS I`` (the form's code)."""
    return [
        "",
        "def condition_matrix(x):",
        '    """C(x) of the certified condition C(x) <= -EPS I, shape (N, k, k) for a batch."""',
        "    x = np.atleast_2d(np.asarray(x, dtype=float))",
        *form(cert.form).condition_source(),
        "    return 0.5 * (C + np.swapaxes(C, 1, 2))",
        "",
    ]


def _emit_inverse_functions(n: int) -> list[str]:
    nn = n * n
    m_doc = f'    """Metric M(x) = W(x)^-1, shape ({n}, {n}) or (N, {n}, {n})."""'
    dm_doc = f'    """dM_dx(x)[..., k, :, :] = -M dW_dx[k] M, shape ({n}, {n}, {n}) or batched."""'
    if n > UNROLL_MAX:
        return [
            "def M(x):",
            m_doc,
            "    return _inverse(W(x))",
            "",
            "",
            "def dM_dx(x):",
            dm_doc,
            "    w, dw = W_and_dW_dx(x)",
            "    m = _inverse(w)[..., None, :, :]",
            "    return -(m @ dw @ m)",
            "",
            "",
        ]
    return emit_inverse_1(n) + [
        "def M(x):",
        m_doc,
        "    x = np.asarray(x, dtype=float)",
        "    if x.shape == _SHAPE:",
        "        return _inverse_1((_metric_monomials_1(x.tolist()) @ _W_COEF).tolist())",
        "    return _inverse(W(x))",
        "",
        "",
        "def dM_dx(x):",
        dm_doc,
        "    x = np.asarray(x, dtype=float)",
        "    if x.shape == _SHAPE:",
        "        r = _metric_monomials_1(x.tolist()) @ _METRIC_COEF",
        f"        m = _inverse_1(r[:{nn}].tolist())",
        f"        return -(m @ r[{nn}:].reshape({n}, {n}, {n}) @ m)",
        "    w, dw = W_and_dW_dx(x)",
        "    m = _inverse(w)[:, None]",
        "    return -(m @ dw @ m)",
        "",
        "",
    ]


def _emit_in_domain(cert: Certificate, group: _Group | None) -> list[str]:
    setup, body = cert.domain.module_test()
    head = [*setup, "", ""] if setup else []
    head += [
        "def in_domain(x):",
        '    """Whether x lies in the certified domain: a bool, or shape (N,) for a batch."""',
        "    x = _states(x)",
    ]
    if group is not None:
        head += [
            "    if x.ndim == 1:",
            "        g = _domain_monomials_1(x.tolist()).dot(_DOMAIN_COEF)",
            "    else:",
            "        g = _domain_monomials_n(_columns(x)).T.dot(_DOMAIN_COEF)",
        ]
    tail = ["    return bool(inside) if x.ndim == 1 else inside", ""]
    return head + body + tail


def _domain_box(cert: Certificate) -> list[list[float]]:
    """``[lower, upper]`` of the domain's scaling box (a bounding box for plots), as floats."""
    center, half = cert.scaling_center, cert.scaling_halfwidth
    return [
        [to_float(c - h, "scaling") for c, h in zip(center, half, strict=True)],
        [to_float(c + h, "scaling") for c, h in zip(center, half, strict=True)],
    ]


def _names(names: Sequence[str], what: str) -> tuple[str, ...]:
    # Validated again here: a Certificate built in Python has not been through the loader.
    return tuple(checked_name(v, f"{what}[{i}]") for i, v in enumerate(names))


def _optional_float(value: Fraction | None, what: str) -> float | None:
    return None if value is None else to_float(value, what)


def _groups(cert: Certificate) -> dict[str, _Group]:
    n = len(cert.states)
    w = _symmetric_w(cert)
    dw = [derivative(w[i], k) for k in range(n) for i in range(n * n)]
    f = [_terms(p) for p in cert.f]
    a = [derivative(f[i], j) for i in range(n) for j in range(n)]
    groups = {
        "metric": _group("metric", w + dw, n),
        "drift": _group("drift", f + a, n),
        "input": _group("input", _matrix_terms(cert.B), n),
    }
    rho_poly = form(cert.form).controller_rho(cert)
    if rho_poly is not None:
        rho = [_terms(rho_poly)]
        groups["rho"] = _group("rho", rho, n)
        # Everything the path-integral controller evaluates at its nodes,
        # from one monomial table and one product.
        groups["wrhob"] = _group("wrhob", w + rho + _matrix_terms(cert.B), n)
    if cert.Bw is not None:
        groups["dist"] = _group("dist", _matrix_terms(cert.Bw), n)
    polys = cert.domain.module_polynomials()
    if polys:
        groups["domain"] = _group("domain", [_terms(p) for p in polys], n)
    return groups


def _emit_group_aliases(groups: dict[str, _Group], n: int) -> list[str]:
    # Column blocks of the shared products, copied so matmul sees
    # contiguous operands.
    nn = n * n
    lines = [
        f"_W_COEF = np.ascontiguousarray(_METRIC_COEF[:, :{nn}])",
        f"_DW_COEF = np.ascontiguousarray(_METRIC_COEF[:, {nn}:])",
        f"_F_COEF = np.ascontiguousarray(_DRIFT_COEF[:, :{n}])",
        f"_A_COEF = np.ascontiguousarray(_DRIFT_COEF[:, {n}:])",
    ]
    if "rho" in groups:
        lines.append("_RHO_VECTOR = np.ascontiguousarray(_RHO_COEF[:, 0])")
    return lines + ["", ""]


def generate_metric_module(
    cert: Certificate | Mapping[str, Any] | os.PathLike[str] | str, report: Any | None = None
) -> str:
    """Return the source of the standalone numpy module for a certificate.

    Parameters
    ----------
    cert : Certificate, dict or path
        The certificate, or anything :func:`sosccm.certificate.load_certificate`
        reads.
    report : VerificationReport, optional
        Result of ``sosccm.verify.check(cert)``. The module says
        ``VERIFIED = True`` only if ``report.proved`` is True and
        ``report.certificate_sha256`` equals ``cert.sha256``.

    Returns
    -------
    str
        Python source that imports numpy only and implements the interface
        of ``docs/metric_module.md``. The same certificate and report give
        the same text.

    Raises
    ------
    CertificateError
        If W is not symmetric, rho is missing for form ``"rho"``, a
        coefficient does not fit in a float, or a value cannot be written
        safely (see ``_emit``): the hash is not 64 hex digits, a name is not
        an identifier, a text is not printable ASCII.

    Notes
    -----
    The returned text is sealed: it ends with the self-check of
    ``_integrity``, which sets ``INTEGRITY_OK`` and ``VERIFIED`` on import.
    """
    if not isinstance(cert, Certificate):
        cert = load_certificate(cert)
    verified = is_verified(cert, report)
    n, m = len(cert.states), len(cert.inputs)
    groups = _groups(cert)
    version = sosccm.__version__
    name = module_name(cert)

    sha = hex_digest(cert.sha256, "sha256")
    lines = [docstring(module_docstring(cert, name, verified, version)), ""]
    if not verified:
        lines += unverified_banner() + [""]
    lines += [
        comment(f"Generated by sosccm {version} from the certificate with SHA-256"),
        comment(f"{sha}."),
        comment("Do not edit: regenerate with sosccm.codegen.write_metric_module."),
        "",
    ]
    imports = ["hashlib", "math", "warnings"] if n <= UNROLL_MAX else ["hashlib", "warnings"]
    lines += [f"import {module}" for module in imports] + ["", "import numpy as np", ""]
    schema = form(cert.form)
    constants = [
        ("STATE_NAMES", _names(cert.states, "system.states")),
        ("INPUT_NAMES", _names(cert.inputs, "system.inputs")),
        ("NSTATES", n),
        ("NINPUTS", m),
        ("FORM", cert.form),
        (
            "CONTROLLER_MODES",
            tuple(schema.controller_modes)
            + tuple(
                mode for name in cert.extensions for mode in extension(name).controller_modes(cert)
            ),
        ),
        ("MARGIN_LABEL", schema.margin_label),
        ("LAMBDA", to_float(cert.lam, "metric.lambda")),
        ("EPS", to_float(cert.eps, "metric.eps")),
        ("ALPHA1", to_float(cert.alpha1, "metric.alpha1")),
        ("ALPHA2", _optional_float(cert.alpha2, "metric.alpha2")),
        ("DOMAIN", cert.domain.module_data()),
        ("DOMAIN_BOX", _domain_box(cert)),
        ("INPUT_GAIN", schema.input_gain(cert)),
        *schema.module_constants(cert).items(),
        *[
            item
            for name in cert.extensions
            for item in extension(name).module_constants(cert).items()
        ],
        ("RATE_CONVENTION", "dV/dt <= -2*LAMBDA*V, V = dx' M(x) dx"),
        ("CERTIFICATE_SHA256", sha),
        ("VERIFIED", verified),
        ("SOSCCM_VERSION", version),
    ]
    functions = ["A", "B", "Bw", "M", "W", "W_and_dW_dx", "W_rho_B", "condition_matrix"]
    functions += ["dM_dx", "dW_dx", "f", "in_domain", "plan", "rho"]
    functions += sorted(
        checked_name(public, f"extensions.{name}: module name")
        for name in cert.extensions
        for public in extension(name).module_names(cert)
    )
    # Constants first, then functions, each sorted, in the order ruff's RUF022 expects.
    exported = sorted([*(k for k, _ in constants), "INTEGRITY_OK"])
    lines += assignment("__all__", exported + functions)
    for key, value in constants:
        lines += assignment(key, value)
    lines += ["", f"_SHAPE = ({n},)", f"_EQUALITY_TOLERANCE = {EQUALITY_TOLERANCE!r}", ""]
    lines += _HELPERS.split("\n")
    lines += PLAN_HELPER.split("\n")
    lines += ["", ""]
    for group in groups.values():
        lines += _emit_group(group)
    lines += _emit_group_aliases(groups, n)
    lines += _emit_functions(cert, groups)
    if "rho" not in groups:
        lines += ["", "rho = None", "W_rho_B = None"]
    if "dist" not in groups:
        lines += ["", "Bw = None"]
    while lines[-1] == "":
        lines.pop()
    lines += ["", ""] + integrity_lines()
    return seal("\n".join(lines) + "\n")


def write_metric_module(
    cert: Certificate | Mapping[str, Any] | os.PathLike[str] | str,
    path_or_dir: str | os.PathLike[str],
    report: Any | None = None,
) -> Path:
    """Write the generated module atomically.

    Parameters
    ----------
    cert : Certificate, dict or path
        As for :func:`generate_metric_module`.
    path_or_dir : path-like
        The file to write, or an existing directory, in which case the file
        is ``<name>_metric.py`` (see :func:`module_name`).
    report : VerificationReport, optional
        As for :func:`generate_metric_module`.

    Returns
    -------
    Path
        The written file. It is first written to a temporary file in the same
        directory and then moved into place with ``os.replace``, so importers
        never see a partial module.
    """
    if not isinstance(cert, Certificate):
        cert = load_certificate(cert)
    target = Path(path_or_dir)
    if target.is_dir():
        target = target / f"{module_name(cert)}.py"
    atomic_write_text(target, generate_metric_module(cert, report))
    return target


def load_metric_module(path: str | os.PathLike[str]) -> ModuleType:
    """Import a generated metric module from its file, without touching ``sys.path``.

    Parameters
    ----------
    path : path-like
        A ``<name>_metric.py`` written by :func:`write_metric_module`.

    Returns
    -------
    module
        The imported module (interface: ``docs/metric_module.md``).

    Raises
    ------
    ImportError
        If the file is not an importable Python file.
    """
    path = Path(path)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path}: not an importable Python file")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
