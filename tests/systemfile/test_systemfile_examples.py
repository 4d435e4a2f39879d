"""Every example system file loads with the expected content."""

from pathlib import Path

import pytest
import sympy

from sosccm.ccm import LambdaSearch
from sosccm.certificate.domains import Everywhere
from sosccm.systemfile import (
    SystemSpec,
    load_system_file,
    parse_system_dict,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "systems"


def generators(spec: SystemSpec) -> tuple[sympy.Expr, ...]:
    """The domain's inequality generators as sympy expressions in the states."""
    out = []
    for g in spec.domain.inequalities():
        terms = zip(g.exponents, g.coefficients, strict=True)
        out.append(
            sum(
                sympy.Rational(c.numerator, c.denominator)
                * sympy.Mul(*[x**k for x, k in zip(spec.states, e, strict=True)])
                for e, c in terms
            )
        )
    return tuple(out)


def load(name: str) -> SystemSpec:
    return load_system_file(EXAMPLES / f"{name}.yaml")


def same(a: sympy.Expr, b: sympy.Expr) -> bool:
    return sympy.expand(a - b) == 0


def test_all_examples_load_and_round_trip():
    files = sorted(EXAMPLES.glob("*.yaml"))
    assert len(files) >= 5
    for path in files:
        spec = load_system_file(path)
        assert spec.source == str(path)
        assert spec.name == path.stem
        assert len(spec.f) == spec.nstates
        assert spec.B.shape == (spec.nstates, spec.ninputs)
        assert parse_system_dict(spec.to_dict()) == spec
        # Each example says where it comes from.
        assert path.read_text().startswith("#")


def test_ccm3():
    spec = load("ccm3")
    x1, x2, x3 = spec.states
    assert [str(s) for s in spec.states] == ["x1", "x2", "x3"]
    assert [str(u) for u in spec.inputs] == ["u"]
    expected = (-x1 + x3, x1**2 - x2 - 2 * x1 * x3 + x3, -x2)
    assert all(same(a, b) for a, b in zip(spec.f, expected, strict=True))
    assert spec.B == sympy.Matrix([[0], [0], [1]])
    assert spec.Bw is None
    assert spec.domain.kind == "box"
    assert spec.domain.lower == (-2,) * 3
    assert spec.domain.upper == (2,) * 3
    assert generators(spec) == (4 - x1**2, 4 - x2**2, 4 - x3**2)
    assert spec.domain.compact
    options = spec.options
    assert (options.degree, options.rho_degree, options.form) == (4, 2, "rho")
    assert options.lam == 0.5
    assert options.depends_on == ("x1", "x2")
    assert options.objective == "condition"
    assert options.multiplier_degree == 2
    assert options.solver == "clarabel"
    assert options.solver_options == {"max_iter": 500}
    assert spec.simulation is not None
    assert spec.simulation.x0[0] == (1.5, -1.0, 0.5)


def test_double_integrator():
    spec = load("double_integrator")
    x1, x2 = spec.states
    assert spec.f == (x2, 0)
    assert spec.B == sympy.Matrix([[0], [1]])
    assert spec.domain == Everywhere(("x1", "x2"))
    assert spec.options.degree == 0
    assert spec.options.multiplier_degree == "auto"  # no domain: no multipliers
    assert spec.options.objective == "condition"


def test_hierarchical():
    spec = load("hierarchical")
    y, z1, z2 = spec.states
    assert same(spec.f[0], -y - y**3 + z1)
    assert spec.f[1:] == (z2, 0)
    assert spec.B == sympy.Matrix([[0], [0], [1]])
    # The y-part contracts: d f1 / d y <= -1.
    assert same(sympy.diff(spec.f[0], y), -1 - 3 * y**2)
    assert spec.options.depends_on == ("y",)


def test_van_der_pol():
    spec = load("van_der_pol")
    x1, x2 = spec.states
    assert same(spec.f[1], -x1 + (1 - x1**2) * x2)
    assert spec.options.depends_on == ("x1",)


def test_units_label_states_inputs_and_time_only():
    from sosccm.systemfile import SystemFileError

    base = {"name": "u", "states": ["x"], "inputs": ["v"], "dynamics": {"x": "-x"},
            "input_matrix": [[1]]}  # fmt: skip
    assert parse_system_dict({**base, "units": {"x": "rad", "v": "N m", "t": "s"}}).units == {
        "x": "rad",
        "v": "N m",
        "t": "s",
    }
    assert parse_system_dict(base).units == {}
    with pytest.raises(SystemFileError, match=r"units\.y: unknown key.*allowed keys: x, v, t"):
        parse_system_dict({**base, "units": {"y": "m"}})
    for bad in ("", "x" * 33, "a\nb", 3):
        with pytest.raises(SystemFileError, match=r"units\.x: expected a unit of 1-32 printable"):
            parse_system_dict({**base, "units": {"x": bad}})


def test_pendulum_uses_the_cubic_taylor_polynomial():
    spec = load("pendulum")
    x1, x2 = spec.states
    g = sympy.Rational(981, 100)
    assert same(spec.f[1], g * (x1 - x1**3 / 6) - x2 / 10)
    assert spec.domain.upper == (1, 3)


def test_contraction_without_inputs():
    spec = load("contraction_no_input")
    x1, x2 = spec.states
    assert spec.inputs == ()
    assert spec.B.shape == (2, 0)
    assert spec.options.form == "analysis"  # B-perp of no inputs: the plain condition
    assert spec.options.rho_degree is None
    assert spec.options.depends_on == ("x1", "x2")
    assert spec.domain.kind == "ellipsoid"  # a ball is an ellipsoid
    assert all(
        same(a, b) for a, b in zip(generators(spec), (1 - (x1**2 + x2**2) / 4,), strict=True)
    )


def test_round_trip_of_a_full_dict():
    data = {
        "name": "full",
        "description": "every key",
        "states": ["a", "b"],
        "inputs": ["u", "v"],
        "dynamics": {"b": "a*b", "a": "-a + 0.5*b**2"},
        "input_matrix": [[1, 0], ["a", 1]],
        "disturbance_matrix": [[0], [1]],
        "domain": {"ellipsoid": {"center": [0.5, 0], "shape": [[1, 0.2], [0.2, 2]]}},
        "metric": {
            "degree": 2,
            "depends_on": ["a"],
            "rho_degree": 4,
            "lambda": {"maximize": True, "upper": 5.0, "tol": 0.01},
            "eps": 1e-4,
            "alpha1": 0.5,
            "max_condition": 50,
            "objective": "guaranteed_cost",
            "cost": {"Q": [[1, 0], [0, 1]], "R": [[2, 0], [0, 3]]},
            "multiplier_degree": 4,
        },
        "solver": {"name": "SCS", "max_iters": 1000, "eps_abs": 1e-6, "verbose": False},
        "simulation": {"x0": [[0.5, 0.1]], "horizon": 3, "dt": 0.01},
        "units": {"a": "m", "v": "N", "t": "ms"},
    }
    spec = parse_system_dict(data)
    assert spec.units == {"a": "m", "v": "N", "t": "ms"}
    a, b = spec.states
    assert spec.f == (-a + b**2 / 2, a * b)
    assert spec.B == sympy.Matrix([[1, 0], [a, 1]])
    assert spec.options.lam_search == LambdaSearch(upper=5.0, tol=0.01)
    assert spec.options.cost_R.tolist() == [[2.0, 0.0], [0.0, 3.0]]
    assert spec.options.solver == "scs"
    assert spec.options.solver_options == {"max_iters": 1000, "eps_abs": 1e-6, "verbose": False}
    c = sympy.Rational(1, 2)
    expected = 1 - ((a - c) ** 2 + 2 * sympy.Rational(1, 5) * (a - c) * b + 2 * b**2)
    assert same(generators(spec)[0], expected)
    again = parse_system_dict(spec.to_dict())
    assert again == spec
    assert again.to_dict() == spec.to_dict()


def test_semialgebraic_round_trip():
    data = {
        "name": "semi",
        "states": ["x", "y"],
        "inputs": ["u"],
        "dynamics": {"x": "y", "y": "-x"},
        "input_matrix": [[0], [1]],
        "domain": {"semialgebraic": {"inequalities": ["4 - x**2 - y**2"], "equalities": []}},
    }
    spec = parse_system_dict(data)
    x, y = spec.states
    assert generators(spec) == (4 - x**2 - y**2,)
    assert not spec.domain.compact
    # Compactness of a semialgebraic set is unknown: feasibility by default.
    assert spec.options.objective == "feasibility"
    assert parse_system_dict(spec.to_dict()) == spec


def test_defaults():
    spec = parse_system_dict(
        {
            "name": "d",
            "states": ["x1", "x2"],
            "inputs": ["u"],
            "dynamics": {"x1": "x2", "x2": "-x1"},
            "input_matrix": [[0], [1]],
        }
    )
    m = spec.options
    assert (m.degree, m.form, m.rho_degree, m.lam, m.eps, m.alpha1) == (
        2,
        "rho",
        2,
        0.5,
        1e-3,
        1.0,  # resolved: 1 (eps for guaranteed cost)
    )
    assert m.objective == "feasibility"  # global and W non-constant
    assert m.multiplier_degree == "auto"
    assert m.max_condition is None
    assert m.solver == "clarabel" and m.solver_options == {}
    assert spec.simulation is None


@pytest.mark.parametrize("text", ["eps: 1e-3", "eps: 1.0e-3", "eps: 1E-3"])
def test_yaml_exponent_floats_are_numbers(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\nstates: [x]\ninputs: [u]\ndynamics: {x: -x}\ninput_matrix: [[1]]\n"
        f"metric:\n  {text}\n"
    )
    assert load_system_file(path).options.eps == 1e-3
