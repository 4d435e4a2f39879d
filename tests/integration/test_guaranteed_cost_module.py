"""A guaranteed-cost metric end to end: proved, exported, and the controller is LQR."""

import numpy as np
import scipy.linalg as sla
import sympy as sp

from sosccm.ccm import System, synthesize
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.report import contraction_margin
from sosccm.runtime import CCMController


def test_guaranteed_cost_module_gives_the_lqr_gain(tmp_path):
    rng = np.random.default_rng(5)
    A, B = rng.normal(size=(2, 2)), rng.normal(size=(2, 1))
    Q, R = np.diag([1.0, 2.0]), np.array([[0.5]])
    xs = sp.symbols("p q")
    system = System(xs, ["u"], list(sp.Matrix(A) * sp.Matrix(xs)), B, name="lq")
    result = synthesize(system, degree=0, objective="guaranteed_cost", cost=(Q, R), eps=1e-7)
    assert result.verified, result.message
    path = write_metric_module(result.certificate, tmp_path, report=result.verification)
    metric = load_metric_module(path)
    assert metric.FORM == "guaranteed_cost" and metric.VERIFIED and metric.LAMBDA == 0.0
    assert np.allclose(metric.INPUT_GAIN, np.linalg.inv(R))
    # Constant W: the geodesic is the line, and u = u* - R^-1 B' M (x - x*),
    # with M = W^-1 within the back-off of the Riccati solution P.
    ctrl = CCMController(metric, mode="line")
    x, x_ref, u_ref = np.array([0.3, -0.7]), np.array([0.1, 0.2]), np.array([0.4])
    u = ctrl.control(x, x_ref, u_ref)
    M = np.linalg.inv(metric.W(x))
    assert np.allclose(u, u_ref - np.linalg.inv(R) @ B.T @ M @ (x - x_ref), atol=1e-10)
    # The proved W is backed off from the optimum (by at most 1e-2 of the
    # trace), so the gain is the LQR gain to within about that.
    P = sla.solve_continuous_are(A, B, Q, R)
    lqr = u_ref - np.linalg.inv(R) @ B.T @ P @ (x - x_ref)
    assert np.allclose(u, lqr, rtol=1e-2)
    # The report's margin is the certified guaranteed-cost matrix (with
    # COST_Q exported), not the contraction matrix of a rho = 2 metric.
    assert np.array_equal(metric.COST_Q, Q)
    W = metric.W(x)
    certified = np.block(
        [[-W @ A.T - A @ W + B @ np.linalg.inv(R) @ B.T, W], [W, np.linalg.inv(Q)]]
    )
    points = rng.uniform(-1, 1, size=(5, 2))
    margin = contraction_margin(metric, points)
    np.testing.assert_allclose(margin, -np.linalg.eigvalsh(certified)[0], rtol=1e-9)
    assert np.all(margin <= -metric.EPS * (1 - 1e-9))
