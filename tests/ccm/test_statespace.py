"""python-control interop: ``System.from_statespace`` and ``TrackingResult.to_time_response``.

python-control is the optional extra ``sosccm[control]``: the tests that
need it skip when it is not installed; the matrix form needs numpy only.
"""

import numpy as np
import pytest

from sosccm.ccm import System, synthesize
from sosccm.errors import ArgumentError, DimensionError

A_DI = np.array([[0.0, 1.0], [0.0, 0.0]])
B_DI = np.array([[0.0], [1.0]])
NO_CONTROL = "python-control is an optional extra: pip install 'sosccm[control]'"


def _control():
    return pytest.importorskip("control", minversion="0.10", reason=NO_CONTROL)


def _drift_matrix(system):
    """``A`` read back from the polynomials ``f`` (linear: the gradient at 0)."""
    origin = np.zeros(system.nstates)
    return np.array([[fi.diff(x).evaluate(origin) for x in system.states] for fi in system.f])


def test_matrices_give_the_linear_system_with_default_names():
    rng = np.random.default_rng(4)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    system = System.from_statespace(A, B)
    assert system.states == ("x1", "x2", "x3") and system.inputs == ("u1", "u2")
    assert system.name == "system" and system.domain is None
    assert all(fi.degree <= 1 for fi in system.f)
    np.testing.assert_array_equal(_drift_matrix(system), A)
    np.testing.assert_array_equal(system.B_numeric(), B)
    x = rng.normal(size=(5, 3))
    np.testing.assert_allclose(np.stack([fi.evaluate(x) for fi in system.f], axis=1), x @ A.T)
    single = System.from_statespace(A_DI, B_DI, states=["p", "v"], name="di")
    assert single.inputs == ("u",) and single.states == ("p", "v") and single.name == "di"


def test_matrix_errors_are_one_line_and_name_the_function():
    with pytest.raises(DimensionError, match=r"System.from_statespace: A must be square"):
        System.from_statespace(np.ones((2, 3)), np.ones((2, 1)))
    with pytest.raises(DimensionError, match="as many rows"):
        System.from_statespace(A_DI, np.ones((3, 1)))
    with pytest.raises(DimensionError, match="NaN or infinite"):
        System.from_statespace(np.array([[np.nan]]), [[1.0]])
    with pytest.raises(DimensionError, match="1 state names for 2 states"):
        System.from_statespace(A_DI, B_DI, states=["p"])
    with pytest.raises(ArgumentError, match="expected a control.StateSpace or the matrices"):
        System.from_statespace("not a system")


def test_statespace_labels_and_name_are_taken_over():
    control = _control()
    sys = control.ss(A_DI, B_DI, np.eye(2), 0, states=["p", "v"], inputs=["F"], name="cart")
    system = System.from_statespace(sys)
    assert (system.states, system.inputs, system.name) == (("p", "v"), ("F",), "cart")
    np.testing.assert_array_equal(_drift_matrix(system), A_DI)
    np.testing.assert_array_equal(system.B_numeric(), B_DI)
    # Keywords override the StateSpace's labels.
    renamed = System.from_statespace(sys, states=["q", "w"], name="other")
    assert (renamed.states, renamed.inputs, renamed.name) == (("q", "w"), ("F",), "other")


def test_generated_labels_give_sosccm_default_names():
    control = _control()
    sys = control.ss(A_DI, B_DI, np.eye(2), 0)  # labels x[0], x[1], u[0], name sys[k]
    assert sys.state_labels == ["x[0]", "x[1]"]
    system = System.from_statespace(sys)
    assert (system.states, system.inputs, system.name) == (("x1", "x2"), ("u",), "system")


def test_discrete_time_and_unusable_labels_are_clear_errors():
    control = _control()
    discrete = control.ss(A_DI + np.eye(2), B_DI, np.eye(2), 0, dt=0.1)
    with pytest.raises(ArgumentError, match=r"discrete-time \(dt = 0.1\).*continuous-time"):
        System.from_statespace(discrete)
    with pytest.raises(ArgumentError, match="discrete-time"):
        System.from_statespace(control.ss(A_DI, B_DI, np.eye(2), 0, dt=True))
    odd = control.ss(A_DI, B_DI, np.eye(2), 0, states=["pos x", "v"])
    with pytest.raises(ArgumentError, match=r"\['pos x'\] are not Python identifiers"):
        System.from_statespace(odd)
    assert System.from_statespace(odd, states=["p", "v"]).states == ("p", "v")
    with pytest.raises(ArgumentError, match="control.ss"):
        System.from_statespace(control.tf([1], [1, 1]))


def test_unspecified_timebase_is_accepted_as_continuous():
    control = _control()
    sys = control.ss(A_DI, B_DI, np.eye(2), 0, dt=None)
    assert System.from_statespace(sys).nstates == 2


@pytest.fixture(scope="module")
def closed_loop(tmp_path_factory):
    """Double integrator from a StateSpace: synthesis, module, closed loop."""
    control = _control()
    from sosccm.codegen import load_metric_module, write_metric_module
    from sosccm.runtime import CCMController, simulate_tracking

    sys = control.ss(A_DI, B_DI, np.eye(2), 0, states=["p", "v"], inputs=["F"], name="cart")
    result = synthesize(System.from_statespace(sys), degree=0, rho_degree=0, lam=0.5)
    assert result.verified, result.message
    path = write_metric_module(result.certificate, tmp_path_factory.mktemp("cart"))
    metric = load_metric_module(path)
    # The loop is sampled (zero-order hold), so the step must resolve the
    # fastest closed-loop pole of u = -rho/2 B' W^-1 x: the synthesis is free
    # to pick a large constant rho (hundreds), which makes a fixed 0.02 s step
    # unstable. h |s_max| <= 0.5 keeps the sampled loop stable and converged by 8 s.
    W, rho = metric.W(np.zeros(2)), float(metric.rho(np.zeros(2)))
    fastest = np.abs(np.linalg.eigvals(A_DI - 0.5 * rho * B_DI @ B_DI.T @ np.linalg.inv(W))).max()
    timepts = np.linspace(0.0, 8.0, max(401, int(np.ceil(8.0 * fastest / 0.5)) + 1))
    zeros = (np.zeros((timepts.size, 2)), np.zeros((timepts.size, 1)))
    ctrl = CCMController(metric, "line")
    res = simulate_tracking(metric, ctrl, zeros, [1.0, -0.5], timepts, substeps=4)
    return control, metric, res


def test_time_response_holds_the_closed_loop_signals(closed_loop):
    control, metric, res = closed_loop
    resp = res.to_time_response(metric.STATE_NAMES, metric.INPUT_NAMES, sysname="cart")
    assert isinstance(resp, control.TimeResponseData)
    np.testing.assert_array_equal(resp.time, res.timepts)
    np.testing.assert_array_equal(resp.states, res.states.T)
    np.testing.assert_array_equal(resp.outputs, res.states.T)
    np.testing.assert_array_equal(np.reshape(resp.inputs, (1, -1)), res.inputs.T)
    assert resp.state_labels == resp.output_labels == ["p", "v"]
    assert resp.input_labels == ["F"] and resp.sysname == "cart"
    np.testing.assert_array_equal(resp.outputs[resp.output_labels.index("v")], res.states[:, 1])
    default = res.to_time_response()
    assert default.state_labels == ["x[0]", "x[1]"] and default.input_labels == ["u[0]"]


def test_time_response_matches_python_controls_own_simulation(closed_loop):
    # A constant metric makes the controller the linear gain K = -rho/2 B' W^-1;
    # under the zero-order hold the loop is x_{k+1} = (Ad + Bd K) x_k, which
    # python-control simulates independently of sosccm's RK4.
    control, metric, res = closed_loop
    W, rho = metric.W(np.zeros(2)), float(metric.rho(np.zeros(2)))
    K = -0.5 * rho * B_DI.T @ np.linalg.inv(W)
    dt = res.timepts[1] - res.timepts[0]
    sampled = control.sample_system(control.ss(A_DI, B_DI, np.eye(2), 0), dt, method="zoh")
    loop = control.ss(sampled.A + sampled.B @ K, np.zeros((2, 1)), np.eye(2), 0, dt=dt)
    expected = control.initial_response(loop, res.timepts, [1.0, -0.5])
    resp = res.to_time_response()
    np.testing.assert_allclose(resp.states, expected.states, atol=1e-8)
    np.testing.assert_allclose(np.reshape(resp.inputs, (1, -1)), K @ expected.states, atol=1e-8)
    assert np.abs(resp.states[:, -1]).max() < 0.1  # converged


def test_time_response_without_control_is_a_clear_import_error(monkeypatch):
    import sys

    from sosccm.runtime import Reference, TrackingResult

    t = np.linspace(0.0, 1.0, 3)
    X, U = np.zeros((3, 2)), np.zeros((3, 1))
    res = TrackingResult(t, X, U, Reference(t, X, U), np.zeros(3), np.zeros(3), [None] * 3)
    monkeypatch.setitem(sys.modules, "control", None)  # as if not installed
    with pytest.raises(ImportError, match=r"pip install 'sosccm\[control\]'"):
        res.to_time_response()


def test_float_entries_are_certified_as_their_exact_binary_values():
    from fractions import Fraction

    from sosccm.poly import to_exact

    system = System.from_statespace(np.array([[0.0, 1.0], [-0.1, 0.0]]), B_DI)
    exact = to_exact(system.f[1], system.states)
    assert exact.coefficients == (Fraction(-0.1),)  # the double, not the decimal
    assert Fraction(-0.1) == Fraction(-3602879701896397, 2**55) != Fraction(-1, 10)
