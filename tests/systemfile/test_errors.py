"""Every invalid system file gives one SystemFileError naming the key path."""

import copy
from pathlib import Path

import pytest

from sosccm.errors import SOSCCMError
from sosccm.systemfile import SystemFileError, load_system_file, parse_system_dict

BASE = {
    "name": "ccm3",
    "states": ["x1", "x2", "x3"],
    "inputs": ["u"],
    "dynamics": {"x1": "-x1 + x3", "x2": "x1**2 - x2 - 2*x1*x3 + x3", "x3": "-x2"},
    "input_matrix": [[0], [0], [1]],
    "domain": {"box": {"x1": [-2, 2], "x2": [-2, 2], "x3": [-2, 2]}},
    "metric": {"degree": 4, "rho_degree": 2, "lambda": 0.5},
}


def with_(path: str, value: object, base: dict = BASE) -> dict:
    """Copy of `base` with the dotted `path` set to `value` (DELETE removes it)."""
    data = copy.deepcopy(base)
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node.setdefault(key, {})
    if value is DELETE:
        del node[last]
    else:
        node[last] = value
    return data


DELETE = object()


def error_of(data: object) -> SystemFileError:
    with pytest.raises(SystemFileError) as info:
        parse_system_dict(data, source="ccm3.yaml")
    return info.value


CASES = [
    # structure and keys
    (with_("name", DELETE), "name", "missing required key"),
    (with_("dynamics", DELETE), "dynamics", "missing required key"),
    (
        with_("dommain", {}),
        "dommain",
        "unknown key (did you mean 'domain'?); allowed keys: name, states, dynamics, "
        "description, parameters, fit_degree, disturbance_fit_degree, inputs, input_matrix, "
        "disturbance_matrix, domain, metric, solver, simulation, units",
    ),
    (
        with_("metric.lamda", 0.5),
        "metric.lamda",
        "unknown key (did you mean 'lambda'?); allowed keys: degree, depends_on, form, "
        "rho_degree, rho_depends_on, lambda, eps, alpha1, max_condition, objective, cost, "
        "cost_objective, multiplier_degree, cone, sparsity, chordal, extensions",
    ),
    (with_("name", "ccm 3"), "name", None),
    # names
    (with_("states", ["x1", "x1", "x3"]), "states[1]", "duplicate state name 'x1'"),
    (with_("states", ["x1", "2x", "x3"]), "states[1]", None),
    (
        with_("states", ["x1", "lambda", "x3"]),
        "states[1]",
        "invalid state name 'lambda': a Python keyword",
    ),
    (with_("states", []), "states", "at least one state is needed"),
    (with_("inputs", ["x1"]), "inputs[0]", "'x1' is already a state name"),
    (
        with_("inputs", [True]),
        "inputs[0]",
        "input names must be strings, got boolean True (YAML reads yes/no/on/off/true/false "
        "as booleans: quote the name)",
    ),
    # dynamics
    (
        with_("dynamics", {"x1": "-x1", "x2": "x1"}),
        "dynamics.x3",
        "missing required key",
    ),
    (
        with_("dynamics.x4", "0"),
        "dynamics.x4",
        "unknown key; allowed keys: x1, x2, x3",
    ),
    (
        with_("dynamics.x2", "tan(x1)"),
        "dynamics.x2",
        "function 'tan' is not supported (allowed: cos, exp, sin): tan(x1)",
    ),
    (
        with_("dynamics.x2", "x1**0.5"),
        "dynamics.x2",
        "exponent 1/2 is not an integer, so this is not polynomial: x1**0.5",
    ),
    (
        with_("dynamics.x2", "1/x1"),
        "dynamics.x2",
        "division by a non-constant is not polynomial: 1/x1",
    ),
    (
        with_("dynamics.x2", "x1 + y"),
        "dynamics.x2",
        "unknown symbol y; allowed symbols: x1, x2, x3",
    ),
    (
        with_("dynamics.x3", "-x2 + u"),
        "dynamics.x3",
        "input 'u' may not appear here: the system is x' = f(x) + B(x) u, so f, B and the "
        "domain depend on the states only",
    ),
    # input matrix
    (with_("input_matrix", DELETE), "input_matrix", "missing required key (B is 3 x 1)"),
    (with_("input_matrix", [[0], [1]]), "input_matrix", "expected 3 rows (one per state), got 2"),
    (
        with_("input_matrix", [[0], [0, 1], [1]]),
        "input_matrix[1]",
        "expected 1 entries (as in row 0), got 2",
    ),
    (with_("input_matrix", [0, 0, 1]), "input_matrix[0]", "expected a list, got int 0"),
    (
        with_("input_matrix", [[0], [0], ["cos(x1)"]]),
        "input_matrix[2][0]",
        "function call not allowed in a polynomial: cos(x1)",
    ),
    (
        with_("disturbance_matrix", [[0], [1]]),
        "disturbance_matrix",
        "expected 3 rows (one per state), got 2",
    ),
    (with_("inputs", []), "input_matrix", "there are no inputs, so omit input_matrix (or give [])"),
    # domain
    (
        with_("domain.box.x1", [2, -2]),
        "domain.box.x1",
        "lower bound 2 is not below upper bound -2",
    ),
    (with_("domain.box.x1", [1, 1]), "domain.box.x1", "lower bound 1 is not below upper bound 1"),
    (with_("domain.box.x1", [1]), "domain.box.x1", "expected [lower, upper], got 1 items"),
    (with_("domain.box", {"x1": [-1, 1], "x2": [-1, 1]}), "domain.box.x3", "missing required key"),
    (with_("domain.ball", {"radius": 1}), "domain", None),
    (
        with_("domain", {"ball": {"radius": -1}}),
        "domain.ball.radius",
        "radius must be positive, got -1",
    ),
    (
        with_("domain", {"ellipsoid": {"shape": [[1, 2], [0, 1], [0, 0]]}}),
        "domain.ellipsoid.shape[0]",
        "expected 3 numbers, got 2",
    ),
    (
        with_("domain", {"ellipsoid": {"shape": [[1, 0, 0], [0, -1, 0], [0, 0, 1]]}}),
        "domain.ellipsoid.shape",
        "matrix is not positive definite (smallest eigenvalue -1)",
    ),
    (
        with_("domain", {"semialgebraic": {"inequalities": ["4 - x1**2", "exp(x2)"]}}),
        "domain.semialgebraic.inequalities[1]",
        "function call not allowed in a polynomial: exp(x2)",
    ),
    (with_("domain", "everywhere"), "domain", None),
    # metric
    (with_("metric.degree", -1), "metric.degree", "must be an integer in [0, 20], got -1"),
    (with_("metric.degree", 2.5), "metric.degree", "expected an integer, got float 2.5"),
    (with_("metric.degree", "4"), "metric.degree", "expected an integer, got string '4'"),
    (
        with_("metric.multiplier_degree", 3),
        "metric.multiplier_degree",
        "must be even (SOS multipliers have even degree), got 3",
    ),
    (with_("metric.lambda", 0), "metric.lambda", "lambda must be positive, got 0"),
    (with_("metric.lambda", -0.5), "metric.lambda", "lambda must be positive, got -0.5"),
    (
        with_("metric.lambda", {"maximize": True, "upper": -1}),
        "metric.lambda.upper",
        "upper must be positive, got -1",
    ),
    (
        with_("metric.lambda", {"maximize": False, "upper": 1}),
        "metric.lambda.maximize",
        "must be true (for a fixed rate write lambda: <number>)",
    ),
    (with_("metric.eps", 0), "metric.eps", "eps must be positive, got 0"),
    (with_("metric.eps", -1e-3), "metric.eps", "eps must be positive, got -0.001"),
    (
        with_("metric", {"form": "bperp", "rho_degree": 2}),
        "metric.rho_degree",
        "only used with form rho (form is bperp)",
    ),
    (
        with_("metric.form", "bperb"),
        "metric.form",
        "must be one of analysis, bperp, guaranteed_cost, rho, transverse, got string 'bperb' (did you mean 'bperp'?)",
    ),
    (
        with_("metric.depends_on", ["x1", "xx2"]),
        "metric.depends_on[1]",
        "'xx2' is not a state (did you mean 'x2'?); states: x1, x2, x3",
    ),
    (
        with_("metric.max_condition", 1),
        "metric.max_condition",
        "must be > 1 (it bounds alpha2/alpha1 >= 1), got 1",
    ),
    (
        with_("metric.max_condition", 0.5),
        "metric.max_condition",
        "must be > 1 (it bounds alpha2/alpha1 >= 1), got 0.5",
    ),
    (
        with_("metric.objective", "guaranteed_cost"),
        "metric.cost",
        "missing required key (objective is guaranteed_cost)",
    ),
    (
        with_("metric.cost", {"Q": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "R": [[1]]}),
        "metric.cost",
        "only used with objective guaranteed_cost (objective is condition)",
    ),
    (
        with_(
            "metric", {"objective": "guaranteed_cost", "cost": {"Q": [[1, 0], [0, 1]], "R": [[1]]}}
        ),
        "metric.cost.Q",
        "has shape (2, 2) but should be (3, 3)",
    ),
    (
        with_(
            "metric",
            {
                "objective": "guaranteed_cost",
                "cost": {"Q": [[1, 1, 0], [0, 1, 0], [0, 0, 1]], "R": [[1]]},
            },
        ),
        "metric.cost.Q",
        "matrix is not symmetric",
    ),
    (
        with_(
            "metric",
            {
                "objective": "guaranteed_cost",
                "cost": {"Q": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "R": [[0]]},
            },
        ),
        "metric.cost.R",
        "matrix is not positive definite (smallest eigenvalue 0)",
    ),
    (
        with_("metric.objective", "condition", with_("domain", DELETE)),
        "metric.objective",
        "condition needs a bounded W: give a domain, or degree 0; a non-constant polynomial W "
        "is unbounded on R^n",
    ),
    (
        with_("metric.multiplier_degree", 2, with_("domain", DELETE)),
        "metric.multiplier_degree",
        "only used with a domain (the global problem has no S-procedure multipliers)",
    ),
    (
        with_("input_matrix", [[0], [0], ["1 + x1**2"]], with_("metric", {"form": "bperp"})),
        "metric.form",
        "form bperp needs a constant input_matrix, but B depends on x1; use form rho",
    ),
    # solver
    (
        with_("solver", {"name": "clarabel", "max_itr": 5}),
        "solver.max_itr",
        "unknown Clarabel setting (did you mean 'max_iter'?)",
    ),
    (
        with_("solver", {"name": "clarabel", "max_iter": 5.5}),
        "solver.max_iter",
        "expected an integer, got float 5.5",
    ),
    (
        with_("solver", {"name": "scs", "eps": [1, 2]}),
        "solver.eps",
        "settings must be numbers, booleans or strings, got a list",
    ),
    (
        with_("solver", {"name": "clarabel", "memory_budget": "eight"}),
        "solver.memory_budget",
        "expected bytes or a size such as '8 GiB', got 'eight'",
    ),
    (
        with_("solver", {"name": "clarabel", "memory_budget": 0}),
        "solver.memory_budget",
        "must be positive and at most 2**60 bytes, got 0",
    ),
    # simulation
    (
        with_("simulation", {"x0": [[3, 0, 0]]}),
        "simulation.x0[0]",
        "initial state [3.0, 0.0, 0.0] lies outside the domain (the box lower <= x <= upper with lower = [-2.0, -2.0, -2.0] and upper = [2.0, 2.0, 2.0])",
    ),
    (with_("simulation", {"x0": [[0, 0]]}), "simulation.x0[0]", "expected 3 numbers, got 2"),
    (
        with_("simulation", {"x0": [[0, 0, 0]], "horizon": 0}),
        "simulation.horizon",
        "horizon must be positive, got 0",
    ),
]


@pytest.mark.parametrize(("data", "where", "problem"), CASES, ids=[c[1] for c in CASES])
def test_bad_input(data, where, problem):
    err = error_of(data)
    assert err.source == "ccm3.yaml"
    assert err.where == where
    if problem is not None:
        assert err.problem == problem
        assert str(err) == f"ccm3.yaml: {where}: {problem}"
    assert isinstance(err, SOSCCMError) and isinstance(err, ValueError)


def test_base_case_is_valid():
    parse_system_dict(BASE)


def test_not_a_mapping():
    err = error_of([1, 2])
    assert str(err) == "ccm3.yaml: the top level must be a mapping (name, states, ...), got a list"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "ccm3.yaml"
    path.write_text(text)
    return path


def test_bad_yaml_gives_the_line(tmp_path):
    path = write(tmp_path, "name: ccm3\nstates: [x1, x2\ndynamics: {}\n")
    with pytest.raises(SystemFileError) as info:
        load_system_file(path)
    assert str(info.value).startswith(f"{path}: invalid YAML at line 3, column ")


def test_duplicate_yaml_key(tmp_path):
    path = write(tmp_path, "name: a\nstates: [x]\ndynamics:\n  x: -x\n  x: x\n")
    with pytest.raises(SystemFileError) as info:
        load_system_file(path)
    assert str(info.value) == f"{path}: invalid YAML at line 5, column 3: found duplicate key 'x'"


def test_empty_file(tmp_path):
    with pytest.raises(SystemFileError, match="the file is empty"):
        load_system_file(write(tmp_path, "# nothing\n"))


def test_missing_file(tmp_path):
    with pytest.raises(SystemFileError, match="cannot read the file: No such file"):
        load_system_file(tmp_path / "nope.yaml")


def test_expression_injection_has_no_side_effect(tmp_path):
    marker = tmp_path / "hacked"
    text = f"""
name: ccm3
states: [x1, x2, x3]
inputs: [u]
dynamics:
  x1: -x1 + x3
  x2: "__import__('os').system('echo hacked > {marker}')"
  x3: -x2
input_matrix: [[0], [0], [1]]
"""
    with pytest.raises(SystemFileError) as info:
        load_system_file(write(tmp_path, text))
    assert info.value.where == "dynamics.x2"
    assert info.value.problem.startswith(
        "attribute call not allowed (allowed functions: cos, exp, sin): "
        "__import__('os').system('echo hacked"
    )
    assert not marker.exists()


def test_yaml_tag_injection_has_no_side_effect(tmp_path):
    marker = tmp_path / "hacked"
    text = f"name: !!python/object/apply:os.system ['echo hacked > {marker}']\n"
    with pytest.raises(SystemFileError, match="invalid YAML at line 1"):
        load_system_file(write(tmp_path, text))
    assert not marker.exists()


def test_the_brief_example_message(tmp_path):
    text = """
name: ccm3
states: [x1, x2, x3]
inputs: [u]
dynamics: {x1: -x1 + x3, x2: x1**2 - x2 - 2*x1*x3 + x3, x3: -x2}
input_matrix: [[0], [0], [1]]
domain:
  box: {x1: [2, -2], x2: [-2, 2], x3: [-2, 2]}
"""
    path = write(tmp_path, text)
    with pytest.raises(SystemFileError) as info:
        load_system_file(path)
    assert str(info.value) == f"{path}: domain.box.x1: lower bound 2 is not below upper bound -2"


@pytest.mark.parametrize(
    ("value", "nbytes"), [("8 GiB", 8 * 2**30), ("512MiB", 2**29), (4096, 4096.0)]
)
def test_memory_budget_reaches_the_options(value, nbytes):
    spec = parse_system_dict(with_("solver", {"name": "clarabel", "memory_budget": value}))
    assert spec.options.memory_budget == nbytes
    # and survives the round trip through a system file
    again = parse_system_dict(spec.to_dict())
    assert again.options.memory_budget == nbytes
