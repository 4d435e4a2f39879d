"""Closed loop on the seed's 3-state system with a synthesised, verified metric.

The metric is synthesised here (``synthesize``, about 5-10 s), written as a
generated module and imported, so the runtime is tested on what a user
gets, not on a hand-made fixture. The reference ``x*(t)`` is a solution of
the system from a point near 0 under ``u*(t) = 0.3 sin(t)``; the initial
states are ``x*(0)`` plus offsets with entries in ``[-0.5, 0.5]``. Every
state and every path the controller uses stays in the certified box, which
is asserted, so the certificate's bounds apply:

* energy: ``E(t) <= E(0) exp(-2 LAMBDA t)`` (CCM, ``docs/metric_module.md``);
* error: ``|e(t)|^2 <= ALPHA2 E(t)`` and ``E(0) <= |e(0)|^2 / ALPHA1``, so
  ``|e(t)| <= sqrt(ALPHA2 / ALPHA1) exp(-LAMBDA t) |e(0)|``, which is below
  ``1e-4 |e(0)|`` from ``T = (ln 1e4 + ln(ALPHA2 / ALPHA1) / 2) / LAMBDA``.

Sampling matters for the path-integral law ``u = u* - 1/2 int rho B' M
gamma_s``: its gain grows with the synthesised ``rho``, and a zero-order
hold of ``dt`` is stable only for closed-loop poles below about ``2 / dt``
(an earlier synthesis gave ``rho ~ 8e4``, a pole near -900 1/s, and a
0.01 s hold diverged). The issue's ``dt = 0.01`` runs therefore use
``mode="min_norm"``, the smallest correction that enforces ``dE/dt <= -2
LAMBDA E``, whose gain stays of order one for any ``rho``. The
path-integral law along the geodesic is run with ``dt`` cut to a tenth of
the fastest closed-loop time constant when ``rho`` requires it.
"""

import types

import numpy as np
import pytest
import sympy as sp

from sosccm import Box
from sosccm.ccm import System, synthesize
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.runtime import CCMController, generate_reference, simulate_tracking

DT = 0.01
REF_START = np.array([0.1, -0.1, 0.05])
NSTATES_DEFAULT = 5  # of the 20 initial states; the other 15 are marked slow
OFFSETS = np.random.default_rng(20240607).uniform(-0.5, 0.5, size=(20, 3))
ENERGY_FACTOR, ENERGY_FLOOR = 1.05, 1e-9


@pytest.fixture(scope="module")
def ccm3(tmp_path_factory):
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u")
    system = System(
        [x1, x2, x3],
        [u],
        [-x1 + x3, x1**2 - x2 - 2 * x1 * x3 + x3, -x2],
        [[0], [0], [1]],
        domain=Box([x1, x2, x3], [-2] * 3, [2] * 3),
        name="ccm3",
    )
    result = synthesize(system, degree=2, rho_degree=2, lam=0.5, max_condition=100)
    assert result.verified, result.message
    path = write_metric_module(
        result.certificate, tmp_path_factory.mktemp("ccm3"), report=result.verification
    )
    module = load_metric_module(path)
    assert module.VERIFIED is True
    assert module.LAMBDA == pytest.approx(result.lam)
    assert module.ALPHA1 == pytest.approx(result.alpha1)
    assert module.ALPHA2 == pytest.approx(result.alpha2)
    return module


def horizon(metric) -> float:
    """Time after which the certified bound puts ``|e|`` below ``1e-4 |e(0)|``."""
    return (np.log(1e4) + 0.5 * np.log(metric.ALPHA2 / metric.ALPHA1)) / metric.LAMBDA


def reference(metric, dt, duration):
    timepts = np.arange(0.0, duration + 0.5 * dt, dt)
    # substeps=1 as in simulate_tracking, so x* is exactly a trajectory of
    # the sampled plant and the error can fall to round-off.
    ref = generate_reference(metric, lambda t: [0.3 * np.sin(t)], REF_START, timepts, substeps=1)
    # Margin to the box edge (2) for the offsets below.
    assert np.abs(ref.states).max() < 1.0
    return ref


@pytest.fixture(scope="module")
def ccm3_reference(ccm3):
    return reference(ccm3, DT, 1.1 * horizon(ccm3))


def check_run(metric, res, offset, error_horizon=None):
    """Assert the certified energy and error bounds along one closed-loop run."""
    assert metric.in_domain(res.states).all()
    assert all(d.in_domain for d in res.diagnostics), "a geodesic left the certified box"
    assert res.fallback_count == 0
    assert all(d.converged for d in res.diagnostics)

    t = res.timepts
    E = res.energies
    E0 = E[0]
    err = res.tracking_error
    e0 = err[0]
    assert e0 == pytest.approx(np.linalg.norm(offset))
    assert E0 <= e0**2 / metric.ALPHA1 * (1 + 1e-9)  # the line is a path in the box

    energy_bound = ENERGY_FACTOR * E0 * np.exp(-2 * metric.LAMBDA * t) + ENERGY_FLOOR
    worst = np.argmax(E / energy_bound)
    assert np.all(E <= energy_bound), (
        f"E({t[worst]:.2f}) = {E[worst]:.3e} > bound {energy_bound[worst]:.3e}"
    )
    assert np.all(err <= np.sqrt(metric.ALPHA2 * energy_bound))

    if error_horizon is not None:
        late = t >= error_horizon
        assert late.any()
        assert np.all(err[late] <= 1e-4 * e0), (
            f"|e| / |e(0)| = {err[late].max() / e0:.2e} after T = {error_horizon:.1f} s"
        )


def _offset_cases():
    for i in range(len(OFFSETS)):
        marks = () if i < NSTATES_DEFAULT else (pytest.mark.slow,)
        yield pytest.param(i, marks=marks, id=f"x0-{i}")


@pytest.mark.parametrize("index", list(_offset_cases()))
def test_min_norm_tracks_within_the_certified_bounds(ccm3, ccm3_reference, index):
    offset = OFFSETS[index]
    ctrl = CCMController(ccm3, "min_norm")
    res = simulate_tracking(
        ccm3, ctrl, ccm3_reference, ccm3_reference.states[0] + offset, ccm3_reference.timepts
    )
    check_run(ccm3, res, offset, error_horizon=horizon(ccm3))


def path_integral_step(metric) -> float:
    """Hold step for the path-integral law: ``DT``, or 0.1 / fastest pole."""
    x = REF_START
    B = metric.B(x)
    gain = 0.5 * metric.rho(x) * (B.T @ metric.M(x))
    fastest = np.abs(np.linalg.eigvals(metric.A(x) - B @ gain)).max()
    return min(DT, 0.1 / fastest)


def test_path_integral_along_the_geodesic(ccm3):
    # Full horizon when the dt suffices (the current synthesis);
    # otherwise the fine step makes the full horizon a slow case.
    dt = path_integral_step(ccm3)
    full = dt == DT
    ref = reference(ccm3, dt, 1.1 * horizon(ccm3) if full else 2.0)
    offset = OFFSETS[0]
    ctrl = CCMController(ccm3, "geodesic")
    res = simulate_tracking(ccm3, ctrl, ref, ref.states[0] + offset, ref.timepts)
    check_run(ccm3, res, offset, error_horizon=horizon(ccm3) if full else None)


@pytest.mark.slow
@pytest.mark.parametrize("index", [1, 2, 3, 4])
def test_path_integral_along_the_geodesic_full_horizon(ccm3, index):
    dt, T = path_integral_step(ccm3), horizon(ccm3)
    ref = reference(ccm3, dt, 1.1 * T)
    offset = OFFSETS[index]
    ctrl = CCMController(ccm3, "geodesic")
    res = simulate_tracking(ccm3, ctrl, ref, ref.states[0] + offset, ref.timepts)
    check_run(ccm3, res, offset, error_horizon=T)


def _without_plan(module):
    """The module's interface minus ``plan`` (what older generated code offers)."""
    names = [k for k in dir(module) if not k.startswith("__") and k != "plan"]
    return types.SimpleNamespace(**{k: getattr(module, k) for k in names})


def test_planned_geodesic_equals_the_unplanned_one(ccm3):
    # The solver keeps evaluations across line-search trials, so it copies
    # what a plan returns; any aliasing would change the iterates. Same
    # floats in, same floats out, along a warm-started sequence of steps.
    planned, plain = CCMController(ccm3, "geodesic"), CCMController(_without_plan(ccm3), "geodesic")
    assert planned.geodesic._fused is not ccm3.W_and_dW_dx
    assert plain.geodesic._fused is plain.metric.W_and_dW_dx
    rng = np.random.default_rng(11)
    x_ref = np.array([0.1, -0.1, 0.05])
    iterations = 0
    for _ in range(25):
        x_ref = x_ref + rng.uniform(-0.05, 0.05, 3)
        x = x_ref + rng.uniform(-1.2, 1.2, 3)
        u_ref = rng.normal(size=1)
        np.testing.assert_array_equal(
            planned.control(x, x_ref, u_ref), plain.control(x, x_ref, u_ref)
        )
        a, b = planned.last_diagnostics, plain.last_diagnostics
        assert (a.energy, a.iterations, a.path) == (b.energy, b.iterations, b.path) == (
            a.energy, a.iterations, "geodesic")  # fmt: skip
        iterations += a.iterations
    assert iterations > 25  # the steps really iterated
    # The invariant itself: an evaluation stays valid after later ones.
    solver = planned.geodesic
    first = solver._evaluate(np.zeros((solver.degree - 1, 3)), x_ref, x)
    solver._evaluate(np.full((solver.degree - 1, 3), 0.1), x_ref, x)
    W, dW = ccm3.W_and_dW_dx(first.points)
    np.testing.assert_array_equal(first.W, W)
    np.testing.assert_array_equal(first.dW, dW)


def test_line_quadrature_and_fused_evaluation_on_the_generated_module(ccm3):
    # The generated module has W_rho_B; the line controller uses it, agrees
    # with the separate W, rho, B calls, and its default quadrature is
    # within 1e-6 (relative) of a 41-node reference on offsets up to 1.5.
    assert callable(ccm3.W_rho_B)
    fused = CCMController(ccm3, "line")
    fine = CCMController(ccm3, "line", line_nodes=41)
    separate = CCMController(ccm3, "line")
    separate._fused = None
    assert fused._fused is not None
    # A module without plan (older generated code): its unplanned W_rho_B
    # gives the same floats as the plan.
    unplanned_module = _without_plan(ccm3)
    unplanned = CCMController(unplanned_module, "line")
    assert unplanned._fused is unplanned_module.W_rho_B and fused._fused is not ccm3.W_rho_B
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(30):
        x_ref = rng.uniform(-0.5, 0.5, 3)
        x = x_ref + rng.uniform(-1.5, 1.5, 3)
        u_ref = rng.normal(size=1)
        u = fused.control(x, x_ref, u_ref)
        np.testing.assert_allclose(u, separate.control(x, x_ref, u_ref), rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(u, unplanned.control(x, x_ref, u_ref))
        assert fused.last_diagnostics.energy == unplanned.last_diagnostics.energy
        k, k_fine = u - u_ref, fine.control(x, x_ref, u_ref) - u_ref
        worst = max(worst, np.abs(k - k_fine).max() / np.abs(k_fine).max())
        assert fused.last_diagnostics.energy == pytest.approx(
            fine.last_diagnostics.energy, rel=1e-6
        )
    assert worst < 1e-6, worst
