"""``sosccm schema``: the JSON Schema of a system file, generated from its validator.

The keys come from the validator itself: :data:`sosccm.systemfile.SECTION_KEYS`
(the table every mapping of a file is checked against), the registered
domain kinds (each kind's own system-file parser is asked which keys it
takes), the registered forms, objectives and extensions, and each solver's
allow-list of settings (``Solver.SETTINGS``, with its ranges). What the
table cannot say, the JSON type of each value, is :data:`VALUES`, one entry
per key path; a key of the validator without an entry there (or an entry
without a key) is an error when the schema is built, so the two stay one.

The schema is for editors (completion, types, unknown keys); it is not a
second validator. The file is still checked by
:func:`sosccm.systemfile.load_system_file`, which also checks what a schema
cannot (expressions, that the states of ``dynamics`` match ``states``,
positive definite matrices, a point inside the domain).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from typing import Any

from sosccm.ccm.extensions import synthesis_extensions
from sosccm.ccm.forms import synthesis_forms
from sosccm.ccm.objectives import objectives
from sosccm.certificate.domains import system_file_kinds
from sosccm.certificate.jsonpath import IDENTIFIER_RE, NAME_RE
from sosccm.limits import MAX_INPUTS, MAX_METRIC_DEGREE, MAX_STATES, option_maximum
from sosccm.sos.cones import GRAM_CONES
from sosccm.sos.solvers import REGISTRY
from sosccm.systemfile import MEMORY_SIZE_RE, SECTION_KEYS

__all__ = ["STATE", "VALUES", "domain_keys", "system_file_schema", "schema"]

#: Stands for "every state name" in a domain kind's keys (``domain.box``).
STATE = "<state>"

_EXPRESSION = {
    "type": ["string", "number"],
    "description": "a polynomial in the states: numbers, + - * / ** and parentheses",
}
_EXACT = {"type": ["number", "string"], "description": "a number, or a rational such as '1/3'"}
_NUMBERS = {"type": "array", "items": {"type": "number"}}
_POSITIVE = {"type": "number", "exclusiveMinimum": 0}
_NAMES = {"type": "array", "items": {"type": "string", "pattern": f"^{IDENTIFIER_RE.pattern}$"}}
_STATE_SUBSET = {**_NAMES, "uniqueItems": True, "description": "a subset of the states"}


def _matrix(entry: Mapping[str, Any], description: str) -> dict[str, Any]:
    return {
        "type": "array",
        "items": {"type": "array", "items": dict(entry)},
        "description": description,
    }


def _degree(description: str) -> dict[str, Any]:
    return {
        "type": "integer",
        "minimum": 0,
        "maximum": MAX_METRIC_DEGREE,
        "description": description,
    }


def _extensions() -> dict[str, Any]:
    names = sorted(synthesis_extensions())
    return {
        "type": "object",
        "description": "extension name -> its settings: extra certified conditions",
        "properties": {name: {"type": "object"} for name in names},
        "additionalProperties": False,
    }


#: The JSON type of the value of each key path of :data:`SECTION_KEYS` and of
#: the domain kinds (``domain.<kind>`` and its keys). A mapping of the table
#: gets ``properties`` and ``required`` from the table, not from here.
VALUES: dict[str, Callable[[], dict[str, Any]] | dict[str, Any]] = {
    "name": {
        "type": "string",
        "pattern": f"^{NAME_RE.pattern}$",
        "description": "names the output files",
    },
    "description": {"type": ["string", "null"]},
    "parameters": {
        "type": "object",
        "description": "named exact constants usable in every expression and bound",
        "additionalProperties": _EXACT,
    },
    "fit_degree": {
        "type": "integer",
        "minimum": 1,
        "maximum": 12,
        "description": "total degree of the polynomial fits of sin, cos and exp in dynamics",
    },
    "disturbance_fit_degree": {
        "type": "integer",
        "minimum": 1,
        "maximum": 12,
        "description": "total degree of the fits of sin, cos and exp in disturbance_matrix "
        "(default fit_degree)",
    },
    "states": {**_NAMES, "minItems": 1, "maxItems": MAX_STATES, "uniqueItems": True},
    "inputs": {**_NAMES, "type": ["array", "null"], "maxItems": MAX_INPUTS, "uniqueItems": True},
    "dynamics": {
        "type": "object",
        "description": "one expression per state: x_i' = f_i(x)",
        "additionalProperties": {
            "type": ["string", "number"],
            "description": "a polynomial in the states, or (on a box domain) with sin, cos, exp "
            "of polynomials and pi",
        },
    },
    "input_matrix": {
        **_matrix(_EXPRESSION, "B(x): one row per state, one column per input"),
        "type": ["array", "null"],
    },
    "disturbance_matrix": {
        **_matrix(_EXPRESSION, "Bw(x): one row per state; on a box also sin, cos, exp, pi"),
        "type": ["array", "null"],
    },
    "domain": {"description": "where the metric is certified; omit, or 'global', for R^n"},
    "metric": {"type": ["object", "null"], "description": "the metric search"},
    "solver": {"type": ["object", "null"], "description": "the conic solver and its settings"},
    "simulation": {"type": ["object", "null"], "description": "closed-loop runs for the report"},
    "units": {
        "type": ["object", "null"],
        "description": "axis-label units by state or input name, and t for time",
        "additionalProperties": {"type": "string", "minLength": 1, "maxLength": 32},
    },
    "metric.degree": _degree("degree of W(x)"),
    "metric.depends_on": _STATE_SUBSET,
    "metric.form": lambda: {"enum": sorted(synthesis_forms())},
    "metric.rho_degree": _degree("degree of rho(x), form rho"),
    "metric.rho_depends_on": _STATE_SUBSET,
    "metric.lambda": {"type": "object", "description": "search for the largest rate"},
    "metric.lambda.maximize": {"const": True},
    "metric.lambda.upper": _POSITIVE,
    "metric.lambda.tol": _POSITIVE,
    "metric.lambda.lower": {"type": "number", "minimum": 0},
    "metric.eps": {**_POSITIVE, "description": "strictness margin of the condition"},
    "metric.alpha1": {**_POSITIVE, "description": "alpha1 I <= W(x)"},
    "metric.max_condition": {
        "type": "number",
        "exclusiveMinimum": 1,
        "description": "bound on alpha2 / alpha1",
    },
    "metric.objective": lambda: {"enum": sorted(objectives())},
    "metric.cost": {"type": "object", "description": "(Q, R) of the guaranteed cost"},
    "metric.cost.Q": _matrix({"type": "number"}, "n x n, symmetric positive definite"),
    "metric.cost.R": _matrix({"type": "number"}, "m x m, symmetric positive definite"),
    "metric.cost_objective": {"enum": ["trace", "min_eigenvalue"]},
    "metric.multiplier_degree": {
        "anyOf": [{"type": "integer", "minimum": 0, "multipleOf": 2}, {"const": "auto"}],
        "description": "degree of the S-procedure multipliers (even), or auto",
    },
    "metric.cone": {
        "enum": list(GRAM_CONES),
        "default": "sos",
        "description": "cone of the Gram matrices: PSD, scaled or plain diagonally dominant",
    },
    "metric.sparsity": {
        "type": "object",
        "description": "structurally zero entries of W: one of bandwidth, zeros",
        "minProperties": 1,
        "maxProperties": 1,
    },
    "metric.sparsity.bandwidth": {
        "type": "integer",
        "minimum": 0,
        "description": "W_ij = 0 for |i - j| > bandwidth (state order)",
    },
    "metric.sparsity.zeros": {
        "type": "array",
        "items": {**_NAMES, "minItems": 2, "maxItems": 2, "uniqueItems": True},
        "description": "pairs [a, b] of distinct states with W_ab = W_ba = 0",
    },
    "metric.chordal": {
        "type": "boolean",
        "default": False,
        "description": "impose each matrix condition as a sum of SOS matrices on the cliques "
        "of its sparsity graph (a sufficient condition)",
    },
    "metric.extensions": _extensions,
    "solver.name": lambda: {
        "enum": sorted(REGISTRY),
        "default": "clarabel",
        "description": "a registered solver (sosccm also reads the name in any case)",
    },
    "solver.memory_budget": lambda: {
        "description": "bytes one solve may take, e.g. 8e9 or '8 GiB'",
        "anyOf": [
            {"type": "number", "exclusiveMinimum": 0, "maximum": option_maximum("memory_budget")},
            {"type": "string", "pattern": rf"^\s*{MEMORY_SIZE_RE.pattern}\s*$"},
        ],
    },
    "simulation.x0": {
        "type": "array",
        "minItems": 1,
        "items": _NUMBERS,
        "description": "initial states, each inside the domain",
    },
    "simulation.horizon": {**_POSITIVE, "default": 10.0},
    "simulation.dt": {**_POSITIVE, "description": "control period"},
    "domain.box": {"type": "object", "description": "state -> [lower, upper]"},
    f"domain.box.{STATE}": {"type": "array", "items": _EXACT, "minItems": 2, "maxItems": 2},
    "domain.ball": {"type": "object", "description": "|x - center| <= radius"},
    "domain.ball.radius": {**_EXACT},
    "domain.ball.center": {"type": "array", "items": _EXACT},
    "domain.ellipsoid": {"type": "object", "description": "(x - center)' shape (x - center) <= 1"},
    "domain.ellipsoid.shape": _matrix(_EXACT, "n x n, symmetric positive definite"),
    "domain.ellipsoid.center": {"type": "array", "items": _EXACT},
    "domain.semialgebraic": {"type": "object", "description": "{g_i(x) >= 0, h_j(x) = 0}"},
    "domain.semialgebraic.inequalities": {"type": "array", "items": _EXPRESSION},
    "domain.semialgebraic.equalities": {"type": "array", "items": _EXPRESSION},
    "domain.semialgebraic.witness": {"type": "array", "items": _EXACT},
    "domain.semialgebraic.center": {"type": "array", "items": _EXACT},
    "domain.semialgebraic.halfwidth": {"type": "array", "items": _EXACT},
}


class _Keys(Exception):
    """Raised by the recording reader with the keys a domain parser checks."""

    def __init__(self, required: tuple[str, ...], optional: tuple[str, ...]) -> None:
        super().__init__("keys recorded")
        self.required, self.optional = tuple(required), tuple(optional)


class _KeyRecorder:
    """A system-file reader that records a parser's key check and stops there."""

    state_names = (STATE,)

    def mapping(self, value: object, where: str) -> object:
        return value

    def keys(self, data: object, where: str, required=(), optional=()) -> None:
        raise _Keys(required, optional)


def domain_keys() -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """``domain.<kind>`` -> (required, optional) keys, asked of each kind's parser.

    Every registered system-file parser checks its keys first; it is run on an
    empty mapping with a reader that records that check. :data:`STATE` stands
    for the state names (``domain.box`` takes each state once).
    """
    found = {}
    for kind, parse in system_file_kinds().items():
        try:
            parse({}, _KeyRecorder(), f"domain.{kind}")
        except _Keys as keys:
            found[f"domain.{kind}"] = (keys.required, keys.optional)
        else:
            raise RuntimeError(f"the system-file parser of domain kind {kind!r} checks no keys")
    return found


def _value(path: str) -> dict[str, Any]:
    entry = VALUES.get(path)
    if entry is None:
        raise KeyError(f"the validator takes the key {path!r}, but VALUES gives it no type")
    return dict(entry() if callable(entry) else entry)


def _mapping(path: str, keys: tuple[tuple[str, ...], tuple[str, ...]]) -> dict[str, Any]:
    """The object schema of the mapping at `path` with its (required, optional) keys."""
    required, optional = keys
    node = _value(path) if path else {"type": "object"}
    if required == (STATE,):
        node["additionalProperties"] = _value(f"{path}.{STATE}")
        node["minProperties"] = 1
        return node
    node["properties"] = {k: _node(_join(path, k)) for k in (*required, *optional)}
    if required:
        node["required"] = list(required)
    node["additionalProperties"] = False
    return node


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _tables() -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    return {**SECTION_KEYS, **domain_keys()}


def _node(path: str) -> dict[str, Any]:
    if path == "solver":
        return _solver()
    if path == "domain":
        return _domain()
    tables = _tables()
    if path == "metric.lambda":  # a number, or the search's mapping
        return {
            "description": "the contraction rate (energy decays like exp(-2 lambda t)), "
            "or {maximize: true, upper: ...} to search for the largest",
            "anyOf": [_POSITIVE, _mapping(path, tables[path])],
        }
    return _mapping(path, tables[path]) if path in tables else _value(path)


def _domain() -> dict[str, Any]:
    kinds = {path: keys for path, keys in domain_keys().items()}
    one_of: list[dict[str, Any]] = [{"const": "global"}, {"type": "null"}]
    for path, keys in kinds.items():
        kind = path.split(".", 1)[1]
        one_of.append(
            {
                "type": "object",
                "properties": {kind: _mapping(path, keys)},
                "required": [kind],
                "additionalProperties": False,
            }
        )
    return {**_value("domain"), "oneOf": one_of}


def _setting(setting: Any) -> dict[str, Any]:
    """The JSON Schema of one entry of a solver's allow-list (``Setting``)."""
    if setting.kind == "bool":
        return {"type": "boolean"}
    if setting.kind == "choice":
        return {"enum": list(setting.choices)}
    node: dict[str, Any] = {"type": "integer" if setting.kind == "int" else "number"}
    for bound, is_open, plain, strict in (
        (setting.low, setting.low_open, "minimum", "exclusiveMinimum"),
        (setting.high, setting.high_open, "maximum", "exclusiveMaximum"),
    ):
        if bound is not None and math.isfinite(bound):
            node[strict if is_open else plain] = bound
    node["description"] = setting.describe()
    return node


def _solver() -> dict[str, Any]:
    """One branch per registered solver: its name and exactly its settings."""
    required, optional = SECTION_KEYS["solver"]
    branches = []
    for name, cls in sorted(REGISTRY.items()):
        properties = {key: _node(f"solver.{key}") for key in (*required, *optional)}
        properties["name"] = {"const": name}
        properties.update({key: _setting(s) for key, s in sorted(cls.SETTINGS.items())})
        branches.append(
            {
                "properties": properties,
                # Without a name the solver is Clarabel.
                **({} if name == "clarabel" else {"required": ["name"]}),
                "additionalProperties": False,
            }
        )
    node = _value("solver")
    node["properties"] = {"name": _node("solver.name")}
    node["anyOf"] = branches
    return node


def system_file_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a system file.

    Returns
    -------
    dict
        Plain JSON data. Unknown keys are refused at every level, as
        :func:`sosccm.systemfile.load_system_file` refuses them.

    Raises
    ------
    KeyError
        If the validator takes a key that :data:`VALUES` does not type, or
        :data:`VALUES` types a key the validator does not take.
    """
    paths = set()
    for path, (required, optional) in _tables().items():
        paths.update(_join(path, k) for k in (*required, *optional))
        if path:
            paths.add(path)
    extra = sorted(set(VALUES) - paths)
    if extra:
        raise KeyError(f"VALUES types keys the validator does not take: {extra}")
    root = _mapping("", SECTION_KEYS[""])
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "sosccm system file",
        "description": "The YAML input of sosccm synth (docs/system-file.md); generated by "
        "sosccm schema from the validator.",
        **root,
    }


def schema(args: Any, progress: Any) -> int:
    """``sosccm schema``: print the system file's JSON Schema on stdout."""
    print(json.dumps(system_file_schema(), indent=2, sort_keys=False))
    return 0
