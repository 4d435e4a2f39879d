"""System files: the YAML input of ``sosccm synth``, strictly validated.

A system file describes a polynomial control-affine system
``x' = f(x) + B(x) u (+ Bw(x) w)``, the region where a control contraction
metric is sought, the metric's options, the solver and an optional
simulation for the report. :func:`load_system_file` turns it into a frozen
:class:`SystemSpec` of plain, validated data, or raises one
:class:`SystemFileError` of the form ``"<file>: <key path>: <problem>"``.

The schema, every key, its type and default, and the expression grammar are
documented in ``docs/system-file.md``. Expressions are parsed by
:mod:`sosccm.expression` without ``eval``. The file is untrusted input: its
size, nesting, numbers, lists, names and expressions are bounded by
:mod:`sosccm.limits` (``docs/security.md``), and YAML aliases are refused,
so that every file is answered in well under a second.
"""

from __future__ import annotations

import difflib
import keyword
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import sympy
import yaml

from sosccm._files import InputFileError, read_input_text
from sosccm.ccm.options import CCMOptions, LambdaSearch
from sosccm.ccm.remainder import DEFAULT_FIT_DEGREE
from sosccm.ccm.system import System
from sosccm.certificate.domains import Domain, Everywhere, system_file_kinds
from sosccm.certificate.jsonpath import IDENTIFIER_RE, NAME_RE
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import ArgumentError, OptionError, SolverNotInstalled, SOSCCMError
from sosccm.expression import (
    ExpressionError,
    expand_exactly,
    parse_analytic_expression,
    parse_constant,
    parse_expression,
    parse_number,
    parse_parameters,
    parse_polynomial,
    rational_enclosure,
)
from sosccm.limits import (
    MAX_DISTURBANCES,
    MAX_INPUTS,
    MAX_LIST_LENGTH,
    MAX_MAGNITUDE,
    MAX_NAME_LENGTH,
    MAX_NUMBER_DIGITS,
    MAX_SIMULATION_STEPS,
    MAX_STATES,
    MAX_SYSTEM_FILE_BYTES,
    MAX_TOTAL_TERMS,
    MAX_YAML_DEPTH,
    OUT_OF_REACH,
    domain_extent_problem,
    option_maximum,
)
from sosccm.sos.solvers import SettingError, solver_class

__all__ = [
    "MEMORY_SIZE_RE",
    "MEMORY_UNITS",
    "METRIC_KEYS",
    "SECTION_KEYS",
    "SystemFileError",
    "SimulationSpec",
    "SystemSpec",
    "apply_overrides",
    "load_system_file",
    "load_yaml_text",
    "parse_system_dict",
]

# Output files are named after `name`; no leading "-" so a name is never
# mistaken for a command-line option.
_NAME_RE = NAME_RE
# Symbol names become Python identifiers in generated code: ASCII only.
_SYMBOL_RE = IDENTIFIER_RE
# Most names of each kind (the problem size: see sosccm.limits).
_NAME_LIMITS = {"state": MAX_STATES, "input": MAX_INPUTS}
# Tolerance for "x0 lies in the domain": generators are exact, x0 is typed
# by hand, so only rounding-level violations are forgiven.
_DOMAIN_TOL = 1e-9


class SystemFileError(SOSCCMError, ValueError):
    """A system file is malformed or inconsistent.

    Parameters
    ----------
    source : str
        The file (as given to :func:`load_system_file`) or ``"<dict>"``.
    where : str
        Key path of the offending value, e.g. ``"domain.box.x1"`` or
        ``"input_matrix[2][0]"``; empty for file-level problems.
    problem : str
        What is wrong.

    Attributes
    ----------
    source, where, problem : str
        As given. ``str(err)`` is ``"<source>: <where>: <problem>"``.
    """

    def __init__(self, source: str, where: str, problem: str) -> None:
        prefix = f"{source}: {where}: " if where else f"{source}: "
        super().__init__(prefix + problem)
        self.source = source
        self.where = where
        self.problem = problem


@dataclass(frozen=True)
class SolverSpec:
    """The conic solver and its settings.

    Attributes
    ----------
    name : str
        Lower-case name of a registered solver (``"clarabel"``, ``"scs"``,
        ``"mosek"``; see :mod:`sosccm.sos.solvers`).
    settings : dict of str to (bool, int, float or str)
        Settings on the solver's allow-list (``Solver.SETTINGS``), each in
        its range; settings that name files are refused.
    memory_budget : float or None
        Bytes one solve may take (``solver.memory_budget``; None: half the
        memory available), see :class:`~sosccm.ccm.options.CCMOptions`.
    """

    name: str = "clarabel"
    settings: dict[str, bool | int | float | str] = field(default_factory=dict, hash=False)
    memory_budget: float | None = None


@dataclass(frozen=True)
class SimulationSpec:
    """Closed-loop simulations for the ``sosccm synth`` report.

    Attributes
    ----------
    x0 : tuple of tuple of float
        Initial states, each of length n and inside the domain.
    horizon : float
        Simulated time, > 0.
    dt : float or None
        Output sample time (> 0, below `horizon`); None lets the
        integrator choose.
    """

    x0: tuple[tuple[float, ...], ...]
    horizon: float = 10.0
    dt: float | None = None


@dataclass(frozen=True)
class SystemSpec:
    """A validated system file.

    Attributes
    ----------
    name : str
        Used for output file names.
    states : tuple of sympy.Symbol
        The state variables x, in order (plain symbols, no assumptions).
    inputs : tuple of sympy.Symbol
        The inputs u (may be empty: contraction analysis).
    f : tuple of sympy.Expr
        Drift f(x), one expression per state: a polynomial, or (on a box
        domain) polynomials in ``sin``, ``cos``, ``exp`` of polynomials and
        ``pi``, with the file's ``parameters`` substituted exactly.
    B : sympy.ImmutableMatrix, shape (n, m)
        Input matrix B(x), polynomial in the states.
    Bw : sympy.ImmutableMatrix, shape (n, p), or None
        Disturbance input matrix, if given.
    domain : Domain
        Where the metric is certified: one of the kinds of
        :mod:`sosccm.certificate.domains` (``Everywhere`` for the global problem).
    options : CCMOptions
        The search: the ``metric`` and ``solver`` sections, validated and
        resolved for the system (every default filled in), exactly what
        :func:`sosccm.ccm.synthesize` takes.
    simulation : SimulationSpec or None
        Report simulations, if requested.
    description : str or None
        Free text from the file.
    units : dict of str to str
        Units for plot labels, by state or input name or ``"t"`` (time),
        e.g. ``{"x1": "rad", "t": "s"}``; only the given ones.
    source : str
        The file the spec was read from (``"<dict>"`` for dicts); ignored
        by ``==``.
    fit_degree : int
        Total degree of the polynomial fits of non-polynomial terms of f.
    disturbance_fit_degree : int or None
        Total degree of the fits of a non-polynomial Bw (None: `fit_degree`).
    """

    name: str
    states: tuple[sympy.Symbol, ...]
    inputs: tuple[sympy.Symbol, ...]
    f: tuple[sympy.Expr, ...]
    B: sympy.ImmutableMatrix
    Bw: sympy.ImmutableMatrix | None
    domain: Domain
    options: CCMOptions
    simulation: SimulationSpec | None = None
    description: str | None = None
    units: dict[str, str] = field(default_factory=dict)
    source: str = field(default="<dict>", compare=False)
    fit_degree: int = DEFAULT_FIT_DEGREE
    disturbance_fit_degree: int | None = None

    @property
    def nstates(self) -> int:
        """Number of states n."""
        return len(self.states)

    @property
    def ninputs(self) -> int:
        """Number of inputs m."""
        return len(self.inputs)

    def to_system(self) -> System:
        """The :class:`~sosccm.ccm.System` the file describes."""
        return System(
            self.states,
            self.inputs,
            self.f,
            self.B,
            self.Bw,
            domain=self.domain,
            name=self.name,
            fit_degree=self.fit_degree,
            Bw_fit_degree=self.disturbance_fit_degree,
        )

    def to_options(self, **overrides: Any) -> CCMOptions:
        """The search options (with keyword `overrides`, re-validated for the system)."""
        if not overrides:
            return self.options
        return CCMOptions.from_keywords(self.options, **overrides).resolve(self.to_system())

    def to_dict(self) -> dict[str, Any]:
        """Return the spec as system-file data.

        Returns
        -------
        dict
            Plain data (str, int, float, lists, dicts) that
            :func:`parse_system_dict` turns back into an equal spec; every
            default is written out explicitly.
        """
        return _spec_to_dict(self)


def load_system_file(path: str | os.PathLike[str]) -> SystemSpec:
    """Read and validate a YAML system file.

    Parameters
    ----------
    path : str or path-like
        The file. Error messages quote it as given.

    Returns
    -------
    SystemSpec
        The validated content.

    Raises
    ------
    SystemFileError
        If the file cannot be read, is not valid YAML (the message gives the
        line and column), or fails any check of :func:`parse_system_dict`.
    """
    source = os.fspath(path)
    try:
        text = read_input_text(source, MAX_SYSTEM_FILE_BYTES)
    except InputFileError as exc:
        raise SystemFileError(source, "", str(exc)) from None
    try:
        data = load_yaml_text(text, source)
    except yaml.YAMLError as exc:
        raise SystemFileError(source, "", _yaml_problem(exc)) from None
    return parse_system_dict(data, source=source)


def load_yaml_text(text: str, source: str = "<text>") -> object:
    """Parse YAML text as a system file is parsed: plain data, bounded.

    Parameters
    ----------
    text : str
        The YAML (a system file, or the value of a ``--set`` override).
    source : str, optional
        Name used in error messages.

    Returns
    -------
    object
        Plain data (dicts, lists, strings, numbers, booleans, None).

    Raises
    ------
    yaml.YAMLError
        If the text is not YAML, repeats a key or uses a tag that builds
        objects (a SafeLoader).
    SystemFileError
        If it uses an alias (``*name``: a "billion laughs" document of a
        kilobyte expands to gigabytes), nests deeper than
        :data:`~sosccm.limits.MAX_YAML_DEPTH` or has an integer literal of
        more than :data:`~sosccm.limits.MAX_NUMBER_DIGITS` digits (converting
        it costs quadratic time, and printing it fails beyond 4,300 digits);
        the message names the key. All this is checked on the composed
        nodes, before any value is built.
    """
    loader = _StrictLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:  # the pure-Python composer recurses per level
            raise SystemFileError(
                source, "", f"nested deeper than the limit of {MAX_YAML_DEPTH} levels"
            ) from None
        if node is None:
            return None
        _check_yaml_tree(node, source)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def parse_system_dict(data: object, source: str = "<dict>") -> SystemSpec:
    """Validate system-file data that is already parsed.

    Parameters
    ----------
    data : object
        The content, normally a dict as produced by a YAML loader.
    source : str, optional
        Name used in error messages and stored as ``SystemSpec.source``.

    Returns
    -------
    SystemSpec
        The validated content.

    Raises
    ------
    SystemFileError
        On the first problem found, naming the key path.
    """
    return _Parser(source).system(data)


# --------------------------------------------------------------------------
# YAML loading


# libyaml's parser (when PyYAML has it) is several times faster than the
# pure-Python one, and refuses nesting beyond 1000 levels itself; both build
# the same nodes and use the same (Python) constructors below.
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _StrictLoader(_SafeLoader):
    """SafeLoader that refuses duplicate keys, bounds integers and reads 1e-3 as a number."""


# PyYAML follows YAML 1.1, where "1e-3" (no dot) is a *string*; users write
# eps: 1e-3 and mean a number, so add the YAML 1.2 float forms. Copy the
# resolver table first: add_implicit_resolver would otherwise change
# SafeLoader for everyone.
_StrictLoader.yaml_implicit_resolvers = {
    key: list(value) for key, value in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    # PyYAML silently keeps the last of two equal keys; a repeated state in
    # `dynamics` would then vanish without a word, so refuse it.
    loader.flatten_mapping(node)
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            duplicate = key in seen
        except TypeError:
            duplicate = False
        if duplicate:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping",
                node.start_mark,
                f"found duplicate key {key!r}",
                key_node.start_mark,
            )
        try:
            seen.add(key)
        except TypeError:
            pass
    return loader.construct_mapping(node, deep=True)


_StrictLoader.add_constructor("tag:yaml.org,2002:map", _construct_mapping)


_INT_TAG = "tag:yaml.org,2002:int"


def _check_yaml_tree(root: yaml.Node, source: str) -> None:
    """Refuse aliases, deep nesting and long integers in a composed YAML document.

    An alias is a node reached twice: the composer shares the anchored node
    rather than copying it, so the walk (which stops at the first repeat)
    stays linear in the file even for a "billion laughs" document. Nodes are
    visited in document order, so the repeat found is the alias, not the
    anchor.
    """
    seen: set[int] = set()
    stack: list[tuple[yaml.Node, str, int]] = [(root, "", 0)]
    while stack:
        node, where, depth = stack.pop()
        if id(node) in seen:
            raise SystemFileError(
                source,
                where,
                "YAML aliases (*name) are not allowed in system files: write the value out "
                f"(its anchor is on line {node.start_mark.line + 1})",
            )
        seen.add(id(node))
        if depth > MAX_YAML_DEPTH:
            raise SystemFileError(
                source, where, f"nested deeper than the limit of {MAX_YAML_DEPTH} levels"
            )
        if isinstance(node, yaml.ScalarNode) and node.tag == _INT_TAG:
            # Refused before it is converted: int() is quadratic in the digits,
            # and printing a Python int fails beyond 4,300 digits.
            digits = len(node.value.lstrip("+-").replace("_", ""))
            if digits > MAX_NUMBER_DIGITS:
                raise SystemFileError(
                    source,
                    where,
                    f"integer literal of {digits} digits; the limit is {MAX_NUMBER_DIGITS}",
                )
        children: list[tuple[yaml.Node, str, int]] = []
        if isinstance(node, yaml.SequenceNode):
            children = [(item, _join(where, i), depth + 1) for i, item in enumerate(node.value)]
        elif isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                label = key.value if isinstance(key, yaml.ScalarNode) else "<key>"
                children += [(key, where, depth + 1), (value, _join(where, label), depth + 1)]
        stack.extend(reversed(children))


def _yaml_problem(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    text = f"{context}: {problem}" if context and "duplicate" not in problem else problem
    if mark is not None:
        return f"invalid YAML at line {mark.line + 1}, column {mark.column + 1}: {text}"
    return f"invalid YAML: {text}"


# --------------------------------------------------------------------------
# Validation


# metric keys -> CCMOptions fields (the rate is "lambda" in files, a Python keyword).
METRIC_KEYS = {
    "degree": "degree",
    "depends_on": "depends_on",
    "form": "form",
    "rho_degree": "rho_degree",
    "rho_depends_on": "rho_depends_on",
    "lambda": "lam",
    "eps": "eps",
    "alpha1": "alpha1",
    "max_condition": "max_condition",
    "objective": "objective",
    "cost": "cost",
    "cost_objective": "cost_objective",
    "multiplier_degree": "multiplier_degree",
    "cone": "cone",
    "sparsity": "sparsity",
    "chordal": "chordal",
    "extensions": "extensions",
}
#: The keys of each mapping of a system file: key path -> (required, optional).
#: The parser checks every mapping against this table, and ``sosccm schema``
#: (:mod:`sosccm.cli.schema`) publishes it, so the two cannot disagree. Keys
#: that depend on the file (the states under ``dynamics``, a solver's
#: settings, a domain kind's keys) are checked by their own readers.
SECTION_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "": (
        ("name", "states", "dynamics"),
        (
            "description",
            "parameters",
            "fit_degree",
            "disturbance_fit_degree",
            "inputs",
            "input_matrix",
            "disturbance_matrix",
            "domain",
            "metric",
            "solver",
            "simulation",
            "units",
        ),
    ),
    "metric": ((), tuple(METRIC_KEYS)),
    "metric.lambda": (("maximize", "upper"), ("tol", "lower")),
    "metric.cost": (("Q", "R"), ()),
    "metric.sparsity": ((), ("bandwidth", "zeros")),
    "solver": ((), ("name", "memory_budget")),
    "simulation": (("x0",), ("horizon", "dt")),
}


def _join(path: str, key: object) -> str:
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else str(key)


def _option_key_path(key: str) -> str:
    """The system-file key path of a CCMOptions key (the solver's under ``solver``)."""
    if key == "solver" or key.startswith("solver."):
        return key
    return "solver.memory_budget" if key == "memory_budget" else f"metric.{key}"


#: Units of ``solver.memory_budget`` given as text (``"8 GiB"``), in bytes.
MEMORY_UNITS = {"KiB": 2.0**10, "MiB": 2.0**20, "GiB": 2.0**30, "TiB": 2.0**40}
MEMORY_SIZE_RE = re.compile(r"(\d{1,6}(?:\.\d{1,6})?)\s?(KiB|MiB|GiB|TiB)", re.ASCII)


def _kind(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {value}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, str):
        return f"string {_short(repr(value))}"
    if isinstance(value, Sequence):
        return "a list"
    return f"{type(value).__name__} {_short(repr(value))}"


def _short(text: str, limit: int = 80) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _Parser:
    """Validation state: the source name, for error messages."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.inputs: tuple[str, ...] = ()
        # Named exact constants (the file's ``parameters``), usable everywhere.
        self.parameters: dict[str, sympy.Rational] = {}
        # Terms of all expressions read so far, as estimated before expanding.
        self.terms = 0

    def error(self, where: str, problem: str) -> SystemFileError:
        return SystemFileError(self.source, where, problem)

    # -- generic checks ----------------------------------------------------

    def mapping(self, value: object, where: str) -> Mapping[Any, Any]:
        if not isinstance(value, Mapping):
            raise self.error(where, f"expected a mapping, got {_kind(value)}")
        return value

    def keys(
        self,
        data: Mapping[Any, Any],
        where: str,
        required: Sequence[str] = (),
        optional: Sequence[str] = (),
    ) -> None:
        known = [*required, *optional]
        for key in data:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.error(
                    _join(where, key), f"unknown key{hint}; allowed keys: {', '.join(known)}"
                )
        for key in required:
            if key not in data:
                raise self.error(_join(where, key), "missing required key")

    def list(self, value: object, where: str, maximum: int | None = MAX_LIST_LENGTH) -> list[Any]:
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise self.error(where, f"expected a list, got {_kind(value)}")
        if maximum is not None and len(value) > maximum:
            raise self.error(where, f"{len(value)} items; the limit is {maximum} per list")
        return list(value)

    def number(self, value: object, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(where, f"expected a number, got {_kind(value)}")
        try:
            number = float(value)
        except OverflowError:
            raise self.error(where, "number is too large") from None
        if not math.isfinite(number):
            raise self.error(where, f"must be finite, got {value!r}")
        self.in_range(abs(number), where, value)
        return number

    def in_range(self, magnitude: float, where: str, value: object) -> None:
        """Refuse ``|value| = magnitude`` beyond MAX_MAGNITUDE (sosccm.limits)."""
        if magnitude > MAX_MAGNITUDE:
            raise self.error(
                where,
                f"{_short(repr(value))} is out of range: the limit is {MAX_MAGNITUDE:g} in "
                "absolute value (see docs/security.md)",
            )

    def positive(self, value: object, where: str, what: str) -> float:
        number = self.number(value, where)
        if number <= 0:
            raise self.error(where, f"{what} must be positive, got {value!r}")
        return number

    def exact(self, value: object, where: str) -> sympy.Rational:
        """A number read exactly: a YAML number, or a constant expression such as ``"1/3"``."""
        if isinstance(value, str):
            try:
                expr = parse_expression(value, {}, where, parameters=self.parameters)
            except ExpressionError as exc:
                raise self.error(exc.where, exc.problem) from None
            if not expr.is_Rational:
                raise self.error(where, f"expected a rational constant, got {value!r}")
            self.in_range(float(abs(expr)), where, value)
            return expr
        self.number(value, where)
        try:
            return parse_number(value, where)
        except ExpressionError as exc:
            raise self.error(exc.where, exc.problem) from None

    def vector(self, value: object, where: str, n: int) -> tuple[float, ...]:
        items = self.list(value, where)
        if len(items) != n:
            raise self.error(where, f"expected {n} numbers, got {len(items)}")
        return tuple(self.number(v, _join(where, i)) for i, v in enumerate(items))

    def number_matrix(
        self, value: object, where: str, rows: int, cols: int
    ) -> tuple[tuple[float, ...], ...]:
        items = self.list(value, where)
        if len(items) != rows:
            raise self.error(where, f"expected {rows} rows ({rows} x {cols}), got {len(items)}")
        return tuple(self.vector(row, _join(where, i), cols) for i, row in enumerate(items))

    def spd(self, matrix: tuple[tuple[float, ...], ...], where: str) -> None:
        array = np.array(matrix, dtype=float)
        if array.size == 0:
            return
        if not np.allclose(array, array.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(array).max())):
            raise self.error(where, "matrix is not symmetric")
        smallest = float(np.linalg.eigvalsh(array).min())
        if smallest <= 0:
            raise self.error(
                where,
                f"matrix is not positive definite (smallest eigenvalue {smallest:.3g})",
            )

    def choice(self, value: object, where: str, options: Sequence[str]) -> str:
        if not isinstance(value, str) or value not in options:
            close = difflib.get_close_matches(str(value), options, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise self.error(
                where, f"must be one of {', '.join(options)}, got {_kind(value)}{hint}"
            )
        return value

    def expression(
        self, value: object, where: str, states: Mapping[str, sympy.Symbol], inputs: Sequence[str]
    ) -> sympy.Expr:
        if isinstance(value, str):
            for name in inputs:
                if re.search(rf"\b{re.escape(name)}\b", value):
                    raise self.error(
                        where,
                        f"input {name!r} may not appear here: the system is "
                        "x' = f(x) + B(x) u, so f, B and the domain depend on the states only",
                    )
        try:
            parsed = parse_polynomial(value, states, where, parameters=self.parameters)
        except ExpressionError as exc:
            raise self.error(exc.where, exc.problem) from None
        self.terms += parsed.terms
        if self.terms > MAX_TOTAL_TERMS:
            raise self.error(
                where,
                f"the expressions of this file expand to more than {MAX_TOTAL_TERMS} terms in "
                "all (estimated before expanding)",
            )
        return parsed.expr

    def expr_matrix(
        self,
        value: object,
        where: str,
        rows: int,
        cols: int | None,
        states: Mapping[str, sympy.Symbol],
        inputs: Sequence[str],
        analytic: bool = False,
    ) -> sympy.ImmutableMatrix:
        """A matrix of polynomial entries (or, if `analytic`, sin/cos/exp of polynomials too)."""
        read = self.analytic if analytic else self.expression
        items = self.list(value, where)
        if len(items) != rows:
            raise self.error(where, f"expected {rows} rows (one per state), got {len(items)}")
        parsed: list[list[sympy.Expr]] = []
        for i, row in enumerate(items):
            row_where = _join(where, i)
            entries = self.list(row, row_where)
            if cols is None:
                cols = len(entries)
                if cols == 0:
                    raise self.error(row_where, "rows must not be empty")
            if len(entries) != cols:
                raise self.error(
                    row_where, f"expected {cols} entries (as in row 0), got {len(entries)}"
                )
            parsed.append(
                [read(v, _join(row_where, j), states, inputs) for j, v in enumerate(entries)]
            )
        return sympy.ImmutableMatrix(rows, cols or 0, [e for row in parsed for e in row])

    def names(self, value: object, where: str, what: str, allow_empty: bool) -> tuple[str, ...]:
        items = self.list(value, where, maximum=None)
        if not items and not allow_empty:
            raise self.error(where, f"at least one {what} is needed")
        limit = _NAME_LIMITS[what]
        if len(items) > limit:
            raise self.error(
                where, f"{len(items)} {what}s; at most {limit} are supported ({OUT_OF_REACH})"
            )
        seen: set[str] = set()
        for i, name in enumerate(items):
            item_where = _join(where, i)
            if not isinstance(name, str):
                hint = (
                    " (YAML reads yes/no/on/off/true/false as booleans: quote the name)"
                    if isinstance(name, bool)
                    else ""
                )
                raise self.error(
                    item_where, f"{what} names must be strings, got {_kind(name)}{hint}"
                )
            if len(name) > MAX_NAME_LENGTH or not _SYMBOL_RE.fullmatch(name):
                raise self.error(
                    item_where,
                    f"invalid {what} name {_short(repr(name))}: use up to {MAX_NAME_LENGTH} "
                    "letters, digits and _ (ASCII, not starting with a digit)",
                )
            if keyword.iskeyword(name):
                raise self.error(item_where, f"invalid {what} name {name!r}: a Python keyword")
            if name in seen:
                raise self.error(item_where, f"duplicate {what} name {name!r}")
            seen.add(name)
        return tuple(items)

    # -- sections ----------------------------------------------------------

    def system(self, data: object) -> SystemSpec:
        if data is None:
            raise self.error("", "the file is empty; expected a mapping with name, states, ...")
        if not isinstance(data, Mapping):
            raise self.error(
                "", f"the top level must be a mapping (name, states, ...), got {_kind(data)}"
            )
        self.keys(data, "", *SECTION_KEYS[""])

        name = data["name"]
        if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
            raise self.error(
                "name",
                f"must be 1-64 characters from A-Z a-z 0-9 _ - (not starting with -), "
                f"got {_kind(name)}",
            )
        description = data.get("description")
        if description is not None and not isinstance(description, str):
            raise self.error("description", f"expected a string, got {_kind(description)}")

        state_names = self.names(data["states"], "states", "state", allow_empty=False)
        input_names = self.names(data.get("inputs", []) or [], "inputs", "input", True)
        for i, input_name in enumerate(input_names):
            if input_name in state_names:
                raise self.error(_join("inputs", i), f"{input_name!r} is already a state name")
        states = {name: sympy.Symbol(name) for name in state_names}
        if "parameters" in data:
            try:
                self.parameters = parse_parameters(
                    data["parameters"], "parameters", reserved=(*state_names, *input_names)
                )
            except ExpressionError as exc:
                raise self.error(exc.where, exc.problem) from None
        fit_degree = self.fit_degree(data.get("fit_degree", DEFAULT_FIT_DEGREE))
        bw_degree = data.get("disturbance_fit_degree")
        if bw_degree is not None:
            bw_degree = self.fit_degree(bw_degree, "disturbance_fit_degree")

        f = self.dynamics(data["dynamics"], states, input_names)
        B = self.input_matrix(data, states, input_names)
        Bw = self.disturbance_matrix(data.get("disturbance_matrix"), states, input_names)
        self.inputs = input_names
        domain = self.domain(data.get("domain"), states)
        self.domain_extent(domain, data.get("domain"))
        self.analytic_domain(f, domain, state_names, Bw)
        try:
            system = System(
                tuple(states.values()),
                input_names,
                f,
                B,
                Bw,
                domain=domain,
                name=name,
                fit_degree=fit_degree,
                Bw_fit_degree=bw_degree,
            )
        except SOSCCMError as exc:
            raise self.error("", str(exc)) from None
        options = self.metric(data.get("metric"), system, self.solver(data.get("solver")))
        simulation = None
        if data.get("simulation") is not None:
            simulation = self.simulation(data["simulation"], states, domain)
        units = self.units(data.get("units"), (*state_names, *input_names))
        return SystemSpec(
            name=name,
            states=tuple(states.values()),
            inputs=tuple(sympy.Symbol(u) for u in input_names),
            f=f,
            B=B,
            Bw=Bw,
            domain=domain,
            options=options,
            simulation=simulation,
            description=description,
            units=units,
            source=self.source,
            fit_degree=fit_degree,
            disturbance_fit_degree=bw_degree,
        )

    def fit_degree(self, value: object, where: str = "fit_degree") -> int:
        """``fit_degree`` (or `where`): the total degree of the fits of sin, cos and exp terms."""
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 12:
            raise self.error(where, f"expected an integer in 1..12, got {_kind(value)}")
        return value

    def analytic_domain(
        self,
        f: Sequence[sympy.Expr],
        domain: Domain,
        state_names: Sequence[str],
        Bw: sympy.ImmutableMatrix | None = None,
    ) -> None:
        """Non-polynomial dynamics or Bw need a box: the fits' remainders are bounded on it."""
        named = [(f"dynamics.{name}", fi) for name, fi in zip(state_names, f, strict=True)]
        if Bw is not None:
            named += [
                (f"disturbance_matrix[{i}][{j}]", Bw[i, j])
                for i in range(Bw.rows)
                for j in range(Bw.cols)
            ]
        for name, fi in named:
            calls = sorted(
                {str(a.func) for a in fi.atoms(sympy.sin, sympy.cos, sympy.exp)}
                | ({"pi"} if fi.atoms(sympy.NumberSymbol) else set())
            )
            if calls and domain.kind != "box":
                what = "the global problem" if domain.kind == "global" else f"a {domain.kind}"
                raise self.error(
                    "domain",
                    f"{name} uses {', '.join(calls)}: non-polynomial dynamics are "
                    "replaced by polynomial fits with remainders bounded on a compact box; "
                    f"give domain.box, not {what}",
                )

    def analytic(
        self, value: object, where: str, states: Mapping[str, sympy.Symbol], inputs: Sequence[str]
    ) -> sympy.Expr:
        """One component of f: a polynomial, or sin, cos, exp of polynomials and pi."""
        # Inputs are known symbols only where the text names one: then a
        # function of an input is refused by name (sin(u)), and any other
        # use of it below; otherwise an unknown name lists the states.
        named = [u for u in inputs if isinstance(value, str) and re.search(rf"\b{u}\b", value)]
        symbols = {**states, **{u: sympy.Symbol(u) for u in named}}
        try:
            parsed = parse_analytic_expression(
                value, symbols, where, parameters=self.parameters, polynomial_in=tuple(named)
            )
        except ExpressionError as exc:
            raise self.error(exc.where, exc.problem) from None
        if parsed.is_polynomial or named:
            # The polynomial path: its term limits, and its refusal of inputs.
            return self.expression(value, where, states, inputs)
        return parsed.expr

    def dynamics(
        self, value: object, states: Mapping[str, sympy.Symbol], inputs: Sequence[str]
    ) -> tuple[sympy.Expr, ...]:
        data = self.mapping(value, "dynamics")
        # Keys are the state names, so the general key check gives the
        # "did you mean" hint for a misspelt state as well.
        self.keys(data, "dynamics", tuple(states))
        return tuple(
            self.analytic(data[name], f"dynamics.{name}", states, inputs) for name in states
        )

    def input_matrix(
        self, data: Mapping[Any, Any], states: Mapping[str, sympy.Symbol], inputs: Sequence[str]
    ) -> sympy.ImmutableMatrix:
        n, m = len(states), len(inputs)
        value = data.get("input_matrix")
        if m == 0:
            if value not in (None, []):
                raise self.error(
                    "input_matrix", "there are no inputs, so omit input_matrix (or give [])"
                )
            return sympy.ImmutableMatrix.zeros(n, 0)
        if value is None:
            raise self.error("input_matrix", f"missing required key (B is {n} x {m})")
        return self.expr_matrix(value, "input_matrix", n, m, states, inputs)

    def disturbance_matrix(
        self, value: object, states: Mapping[str, sympy.Symbol], inputs: Sequence[str]
    ) -> sympy.ImmutableMatrix | None:
        """``Bw(x)``: n rows of 1 to MAX_DISTURBANCES entries, polynomials or sin/cos/exp of them.

        A non-polynomial Bw needs a box domain (checked by :meth:`analytic_domain`):
        it is fitted there, and the tube's gain carries the fit's remainder.
        """
        if value is None:
            return None
        where = "disturbance_matrix"
        rows = self.list(value, where)
        if rows and isinstance(rows[0], Sequence) and len(rows[0]) > MAX_DISTURBANCES:
            raise self.error(
                _join(where, 0),
                f"{len(rows[0])} disturbance inputs; at most {MAX_DISTURBANCES} are supported",
            )
        return self.expr_matrix(rows, where, len(states), None, states, inputs, analytic=True)

    def domain_extent(self, domain: Domain, value: object) -> None:
        """Refuse a domain beyond +-MAX_MAGNITUDE or narrower than MIN_RELATIVE_WIDTH.

        `value` is the file's ``domain`` entry, whose kind names the key.
        """
        where = f"domain.{next(iter(value))}" if isinstance(value, Mapping) else "domain"
        try:
            center, halfwidth = domain.scaling()
            problem = domain_extent_problem(
                domain.variables, [float(c) for c in center], [float(h) for h in halfwidth]
            )
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            # An ellipsoid whose shape is positive definite exactly but
            # singular in floating point has no float bounding box.
            problem = "the domain's extent cannot be computed in floating point (nearly singular)"
        if problem is not None:
            raise self.error(where, problem)

    def domain(self, value: object, states: Mapping[str, sympy.Symbol]) -> Domain:
        """Read ``domain`` with the parser its kind registered (sosccm.certificate.domains)."""
        names = tuple(states)
        if value is None or value == "global":
            return Everywhere(names)
        parsers = system_file_kinds()
        if isinstance(value, str):
            raise self.error(
                "domain",
                f"the only string value is 'global', got {value!r}; or give one of "
                f"{', '.join(parsers)}",
            )
        data = self.mapping(value, "domain")
        self.keys(data, "domain", (), tuple(parsers))
        if len(data) != 1:
            given = ", ".join(str(k) for k in data) or "none"
            raise self.error(
                "domain",
                f"give exactly one of {', '.join(parsers)} (or omit domain for the "
                f"global problem), got {given}",
            )
        kind = next(iter(data))
        return parsers[kind](data[kind], _DomainReader(self, states), f"domain.{kind}")

    def metric(self, value: object, system: System, solver: SolverSpec) -> CCMOptions:
        """Read ``metric`` (and the solver) into CCMOptions, validated by CCMOptions itself."""
        data = self.mapping({} if value is None else value, "metric")
        self.keys(data, "metric", *SECTION_KEYS["metric"])
        kwargs: dict[str, Any] = {METRIC_KEYS[k]: v for k, v in data.items()}
        if isinstance(data.get("lambda"), Mapping):
            kwargs.pop("lam")
            kwargs["lam_search"] = self.rate_search(data["lambda"])
        if "cost" in data:
            cost = self.mapping(data["cost"], "metric.cost")
            self.keys(cost, "metric.cost", *SECTION_KEYS["metric.cost"])
            kwargs["cost"] = (cost["Q"], cost["R"])
        if "sparsity" in data:
            sparsity = self.mapping(data["sparsity"], "metric.sparsity")
            self.keys(sparsity, "metric.sparsity", *SECTION_KEYS["metric.sparsity"])
        options = CCMOptions(
            solver=solver.name,
            solver_options=solver.settings,
            memory_budget=solver.memory_budget,
            **kwargs,
        )
        try:
            return options.resolve(system)
        except OptionError as exc:
            where = _option_key_path(exc.key)
            raise self.error(where, exc.problem) from None

    def rate_search(self, value: Mapping[Any, Any]) -> LambdaSearch:
        where = "metric.lambda"
        self.keys(value, where, *SECTION_KEYS[where])
        if value["maximize"] is not True:
            raise self.error(
                f"{where}.maximize", "must be true (for a fixed rate write lambda: <number>)"
            )
        defaults = LambdaSearch(upper=1.0)
        return LambdaSearch(
            upper=value["upper"],
            tol=value.get("tol", defaults.tol),
            lower=value.get("lower", defaults.lower),
        )

    def solver(self, value: object) -> SolverSpec:
        """The solver and its settings, checked against the solver's allow-list.

        Settings reach native code and some solver settings write files
        (SCS's ``write_data_filename``), so only what the solver class lists
        in ``SETTINGS`` is accepted, with its range; a solver that cannot
        solve semidefinite programs is refused here, before any output
        directory is made.
        """
        data = self.mapping({} if value is None else value, "solver")
        name = data.get("name", "clarabel")
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_]+", name):
            raise self.error("solver.name", f"expected a solver name, got {_kind(name)}")
        try:
            backend = solver_class(name)
        except ArgumentError as exc:
            raise self.error("solver.name", str(exc)) from None
        settings: dict[str, bool | int | float | str] = {}
        budget = None
        if "memory_budget" in data:
            budget = self.memory_size(data["memory_budget"], "solver.memory_budget")
        for key, setting in data.items():
            if key in SECTION_KEYS["solver"][1]:
                continue
            where = _join("solver", key)
            if not isinstance(key, str):
                raise self.error(where, f"setting names must be strings, got {_kind(key)}")
            self.check_setting_type(setting, where)
            try:
                settings.update(backend.check_settings({key: setting}))
            except SettingError as exc:
                raise self.error(where, exc.problem) from None
        try:
            backend.require_installed()
        except SolverNotInstalled as exc:
            raise self.error("solver.name", str(exc)) from None
        return SolverSpec(name=backend.NAME, settings=settings, memory_budget=budget)

    def memory_size(self, value: object, where: str) -> float:
        """Bytes: a number, or a string ``<number> <unit>`` with unit KiB, MiB, GiB or TiB."""
        if isinstance(value, str):
            match = MEMORY_SIZE_RE.fullmatch(value.strip())
            if match is None:
                raise self.error(
                    where, f"expected bytes or a size such as '8 GiB', got {_short(repr(value))}"
                )
            number, unit = match.groups()
            value = float(number) * MEMORY_UNITS[unit]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(where, f"expected bytes or a size such as '8 GiB', got {_kind(value)}")
        # Bytes are large numbers: CCMOptions bounds them (sosccm.limits), not MAX_MAGNITUDE.
        if not 0 < value <= option_maximum("memory_budget"):
            raise self.error(
                where, f"must be positive and at most 2**60 bytes, got {_short(repr(value))}"
            )
        return float(value)

    def check_setting_type(self, setting: object, where: str) -> None:
        """Only scalars are settings; the solver class checks the rest."""
        if not isinstance(setting, bool | int | float | str):
            raise self.error(
                where, f"settings must be numbers, booleans or strings, got {_kind(setting)}"
            )

    def units(self, value: object, names: Sequence[str]) -> dict[str, str]:
        """``units``: a label of at most 32 printable characters per state, input or ``t``."""
        if value is None:
            return {}
        data = self.mapping(value, "units")
        self.keys(data, "units", (), (*names, "t"))
        out = {}
        for key, unit in data.items():
            if not isinstance(unit, str) or not unit.isprintable() or not 0 < len(unit) <= 32:
                raise self.error(
                    _join("units", key),
                    f"expected a unit of 1-32 printable characters (e.g. 'rad/s'), got {_kind(unit)}",
                )
            out[str(key)] = unit
        return out

    def simulation(
        self, value: object, states: Mapping[str, sympy.Symbol], domain: Domain
    ) -> SimulationSpec:
        data = self.mapping(value, "simulation")
        self.keys(data, "simulation", *SECTION_KEYS["simulation"])
        n = len(states)
        points = self.list(data["x0"], "simulation.x0")
        if not points:
            raise self.error("simulation.x0", "give at least one initial state")
        if all(isinstance(p, int | float) for p in points):
            raise self.error(
                "simulation.x0",
                f"expected a list of initial states (lists of {n} numbers), "
                f"e.g. [[{', '.join(['0'] * n)}]]",
            )
        x0 = tuple(self.vector(p, _join("simulation.x0", i), n) for i, p in enumerate(points))
        inside = domain.contains(np.array(x0, dtype=float), tol=_DOMAIN_TOL)
        for i, point in enumerate(x0):
            if not inside[i]:
                raise self.error(
                    _join("simulation.x0", i),
                    f"initial state {list(point)} lies outside the domain ({domain.describe()})",
                )
        horizon = self.positive(data.get("horizon", 10.0), "simulation.horizon", "horizon")
        dt = None
        if data.get("dt") is not None:
            dt = self.positive(data["dt"], "simulation.dt", "dt")
            if dt >= horizon:
                raise self.error("simulation.dt", f"must be below the horizon {horizon!r}")
            # Checked here, before any work: the report simulates last, after
            # the certificate and the module are written.
            steps = len(x0) * horizon / dt
            if steps > MAX_SIMULATION_STEPS:
                raise self.error(
                    "simulation.dt",
                    f"{dt!r} asks for {steps:.3g} control steps ({len(x0)} run(s) of horizon "
                    f"{horizon!r}); the limit is {MAX_SIMULATION_STEPS} in all",
                )
        return SimulationSpec(x0=x0, horizon=horizon, dt=dt)


class _DomainReader:
    """What a domain kind's system-file parser may ask (sosccm.certificate.domains).

    Numbers come back exact (sympy rationals), generators as exact
    polynomials in the states, errors with the file name and key path.
    """

    def __init__(self, parser: _Parser, states: Mapping[str, sympy.Symbol]) -> None:
        self.parser = parser
        self.states = states
        self.state_names = tuple(states)
        self.error = parser.error
        self.mapping = parser.mapping
        self.keys = parser.keys
        self.list = parser.list
        self.exact = parser.exact

    def bound(self, value: object, where: str, side: str) -> sympy.Rational:
        """A box bound: a number, a parameter or a constant with ``pi`` (``-pi/3``).

        A bound that is not rational is rounded outward (``side`` is
        ``"lower"`` or ``"upper"``) to a multiple of 2^-40, from a guaranteed
        enclosure, so the certified box contains the written one.
        """
        if not isinstance(value, str):
            return self.exact(value, where)
        try:
            expr = parse_constant(value, where, parameters=self.parser.parameters)
            lo, hi = rational_enclosure(expr, where)
        except ExpressionError as exc:
            raise self.error(exc.where, exc.problem) from None
        self.parser.in_range(float(abs(hi)) if side == "upper" else float(abs(lo)), where, value)
        if lo == hi:
            return sympy.Rational(lo.numerator, lo.denominator)
        scale = 2**40
        if side == "lower":
            return sympy.Rational(math.floor(lo * scale), scale)
        return sympy.Rational(math.ceil(hi * scale), scale)

    def exact_vector(self, value: object, where: str, n: int) -> list[sympy.Rational]:
        items = self.list(value, where)
        if len(items) != n:
            raise self.error(where, f"expected {n} numbers, got {len(items)}")
        return [self.exact(v, _join(where, i)) for i, v in enumerate(items)]

    def exact_matrix(
        self, value: object, where: str, rows: int, cols: int
    ) -> list[list[sympy.Rational]]:
        items = self.list(value, where)
        if len(items) != rows:
            raise self.error(where, f"expected {rows} rows ({rows} x {cols}), got {len(items)}")
        return [self.exact_vector(row, _join(where, i), cols) for i, row in enumerate(items)]

    def generator(self, value: object, where: str) -> ExactPolynomial:
        # Expanded exactly here (in C: the parser's size limits bound the cost).
        expr = self.parser.expression(value, where, self.states, self.parser.inputs)
        if not expr.free_symbols:
            raise self.error(where, f"{expr} is a constant; a generator must depend on the states")
        terms = expand_exactly(expr, self.state_names)
        return ExactPolynomial(tuple(terms), tuple(terms.values()), len(self.state_names))


# --------------------------------------------------------------------------
# Serialisation


def _spec_to_dict(spec: SystemSpec) -> dict[str, Any]:
    def expr(e: sympy.Expr) -> int | str:
        return int(e) if e.is_Integer else str(e)

    def matrix(M: sympy.ImmutableMatrix) -> list[list[int | str]]:
        return [[expr(M[i, j]) for j in range(M.shape[1])] for i in range(M.shape[0])]

    def rows(t: tuple[tuple[float, ...], ...]) -> list[list[float]]:
        return [list(r) for r in t]

    names = [str(s) for s in spec.states]
    domain = spec.domain.to_system_file()
    metric = _options_to_dict(spec.options)
    out: dict[str, Any] = {
        "name": spec.name,
        "states": names,
        "inputs": [str(u) for u in spec.inputs],
        "dynamics": {s: expr(fi) for s, fi in zip(names, spec.f, strict=True)},
    }
    if spec.description is not None:
        out["description"] = spec.description
    if spec.fit_degree != DEFAULT_FIT_DEGREE:
        out["fit_degree"] = spec.fit_degree
    if spec.disturbance_fit_degree is not None:
        out["disturbance_fit_degree"] = spec.disturbance_fit_degree
    if spec.inputs:
        out["input_matrix"] = matrix(spec.B)
    if spec.Bw is not None:
        out["disturbance_matrix"] = matrix(spec.Bw)
    out["domain"] = domain
    out["metric"] = metric
    out["solver"] = {"name": spec.options.solver, **spec.options.solver_options}
    if spec.options.memory_budget is not None:
        out["solver"]["memory_budget"] = spec.options.memory_budget
    if spec.simulation is not None:
        sim = spec.simulation
        out["simulation"] = {"x0": rows(sim.x0), "horizon": sim.horizon}
        if sim.dt is not None:
            out["simulation"]["dt"] = sim.dt
    if spec.units:
        out["units"] = dict(spec.units)
    return out


def _options_to_dict(o: CCMOptions) -> dict[str, Any]:
    """The ``metric`` section of resolved options, every default written out."""
    metric: dict[str, Any] = {
        "degree": o.degree,
        "depends_on": list(o.depends_on),
        "form": o.form,
        "eps": o.eps,
        "alpha1": o.alpha1,
        "objective": o.objective,
        "cost_objective": o.cost_objective,
        "multiplier_degree": o.multiplier_degree,
        "cone": o.cone,
        "chordal": o.chordal,
    }
    if o.sparsity is not None:
        metric["sparsity"] = dict(o.sparsity)
    if o.rho_degree is not None:
        metric["rho_degree"] = o.rho_degree
        metric["rho_depends_on"] = list(o.rho_depends_on)
    if o.lam_search is not None:
        s = o.lam_search
        metric["lambda"] = {"maximize": True, "upper": s.upper, "tol": s.tol, "lower": s.lower}
    else:
        metric["lambda"] = o.lam
    if o.max_condition is not None:
        metric["max_condition"] = o.max_condition
    if o.cost is not None:
        metric["cost"] = {"Q": o.cost_Q.tolist(), "R": o.cost_R.tolist()}
    if o.extensions:
        metric["extensions"] = {name: dict(settings) for name, settings in o.extensions.items()}
    return metric


def apply_overrides(spec: SystemSpec, overrides: Sequence[str] = ()) -> SystemSpec:
    """Apply ``key.path=value`` overrides (``sosccm synth --set``) to a loaded spec.

    Values are YAML, read like the file (``1e-3`` is a number); the
    validated spec is turned back into a dict, edited and parsed again, so an
    override cannot smuggle in anything the file could not hold.

    Raises
    ------
    SystemFileError
        For a malformed override, or one the file's validation refuses.
    """
    if not overrides:
        return spec
    data = spec.to_dict()
    for item in overrides:
        keys, value = _override(item, spec.source)
        node = data
        for depth, key in enumerate(keys[:-1]):
            child = node.get(key) if isinstance(node, dict) else None
            if child is None:
                child = node[key] = {}
            if not isinstance(child, dict):
                where = ".".join(keys[: depth + 1])
                raise SystemFileError(
                    spec.source, where, "is not a mapping; cannot --set inside it"
                )
            node = child
        node[keys[-1]] = value
    return parse_system_dict(data, source=spec.source)


def _override(item: str, source: str) -> tuple[list[str], Any]:
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        raise SystemFileError(source, "--set", f"expected KEY=VALUE, found {item!r}")
    try:
        # The file's loader: plain data, numbers as in files, the same limits.
        parsed = load_yaml_text(value, source)
    except yaml.YAMLError:
        raise SystemFileError(source, f"--set {key}", f"cannot read the value {value!r}") from None
    except SystemFileError as exc:  # a limit: name the key being set
        inner = exc.where if not exc.where or exc.where.startswith("[") else f".{exc.where}"
        raise SystemFileError(source, key.strip() + inner, exc.problem) from None
    return key.strip().split("."), parsed
