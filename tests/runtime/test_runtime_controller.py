"""CCM controllers: linear gain, min-norm correction, closed loop, robustness."""

import warnings

import numpy as np
import pytest
from runtime_fixtures import (
    BperpMetric,
    BrokenGradientMetric,
    ChainCCM,
    SingularMetric,
    TiltedMetric,
    double_integrator,
)

from sosccm.runtime import (
    CCMController,
    GeodesicSolver,
    OutsideDomainWarning,
    generate_reference,
    simulate_tracking,
)


@pytest.mark.parametrize("mode", ["geodesic", "line"])
def test_constant_metric_controller_is_the_linear_gain(mode):
    metric = double_integrator()
    ctrl = CCMController(metric, mode)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, x_ref, u_ref = rng.normal(size=2), rng.normal(size=2), rng.normal(size=1)
        u = ctrl.control(x, x_ref, u_ref)
        expected = u_ref - 0.5 * metric.rho_value * metric.Bz.T @ metric.Mz @ (x - x_ref)
        np.testing.assert_allclose(u, expected, rtol=0, atol=1e-12)
        d = ctrl.last_diagnostics
        dx = x - x_ref
        assert d.energy == pytest.approx(dx @ metric.Mz @ dx, rel=1e-12)
        assert not d.fallback and d.in_domain and d.mode == mode


def test_path_integral_equals_linear_controller_in_z_coordinates():
    # For the pulled-back CCM, u = u_ref - rho/2 Bz' Mz (z - z_ref) exactly.
    metric = ChainCCM(3, [0.5, 0.8])
    ctrl = CCMController(metric, "geodesic", tol=1e-12)
    x_ref, x = np.array([0.3, -0.4, 0.2]), np.array([-0.6, 0.5, 0.9])
    u = ctrl.control(x, x_ref, np.array([0.1]))
    dz = metric.z(x) - metric.z(x_ref)
    expected = 0.1 - 0.5 * metric.rho_value * metric.Bz.T @ metric.Mz @ dz
    np.testing.assert_allclose(u, expected, atol=1e-8)
    # Here B' M = Bz' Mz dz/dx is a gradient, so the integral is path
    # independent: the line gives the same input but a larger energy.
    line = CCMController(metric, "line")
    np.testing.assert_allclose(line.control(x, x_ref, np.array([0.1])), expected, atol=1e-8)
    assert line.last_diagnostics.energy > ctrl.last_diagnostics.energy * (1 + 1e-3)


def _min_norm_case():
    metric = TiltedMetric()
    return metric, np.array([0.8, 1.2]), np.array([0.1, -0.3]), np.array([0.4])


def test_min_norm_enforces_the_rate_and_is_zero_when_satisfied():
    metric, x, x_ref, u_ref = _min_norm_case()
    ctrl = CCMController(metric, "min_norm", tol=1e-12, rate=2.0)
    u = ctrl.control(x, x_ref, u_ref)
    d = ctrl.last_diagnostics
    k = u - u_ref
    assert np.abs(k).max() > 1e-3  # the constraint was active
    # Active constraint: equality, up to round-off.
    assert d.energy_rate == pytest.approx(d.required_rate, rel=1e-10)
    assert d.required_rate == pytest.approx(-2 * 2.0 * d.energy)
    # The predicted rate is the true first variation of the geodesic energy:
    # step the endpoints along their velocities and re-solve.
    h = 1e-6
    xdot = metric.f(x) + metric.B(x) @ u
    xrdot = metric.f(x_ref) + metric.B(x_ref) @ u_ref
    solver = GeodesicSolver(metric, tol=1e-14, max_iter=50)
    e_plus = solver.solve(x_ref + h * xrdot, x + h * xdot).energy
    e_minus = solver.solve(x_ref - h * xrdot, x - h * xdot).energy
    assert (e_plus - e_minus) / (2 * h) == pytest.approx(d.energy_rate, rel=1e-5)


def test_min_norm_correction_is_zero_exactly_when_the_rate_already_holds():
    metric, x, x_ref, _ = _min_norm_case()
    u_ref = np.zeros(1)
    probe = CCMController(metric, "min_norm", rate=0.0, tol=1e-12)
    u = probe.control(x, x_ref, u_ref)
    r0, energy = probe.last_diagnostics.energy_rate, probe.last_diagnostics.energy
    assert r0 < 0 and np.array_equal(u, u_ref)  # the open loop already contracts here
    threshold = -r0 / (2 * energy)  # largest rate met without correction
    below = CCMController(metric, "min_norm", rate=0.9 * threshold, tol=1e-12)
    np.testing.assert_array_equal(below.control(x, x_ref, u_ref), u_ref)
    above = CCMController(metric, "min_norm", rate=1.1 * threshold, tol=1e-12)
    k = above.control(x, x_ref, u_ref) - u_ref
    assert np.abs(k).max() > 1e-6
    d = above.last_diagnostics
    assert d.energy_rate == pytest.approx(d.required_rate, rel=1e-10)


def test_min_norm_is_the_only_mode_for_bperp():
    metric = BperpMetric()
    with pytest.raises(ValueError, match="min_norm"):
        CCMController(metric, "geodesic")
    _, x, x_ref, u_ref = _min_norm_case()
    ctrl = CCMController(metric, "min_norm")
    u = ctrl.control(x, x_ref, u_ref)
    assert ctrl.last_diagnostics.energy_rate <= ctrl.last_diagnostics.required_rate + 1e-9
    assert np.isfinite(u).all()


def _decay_check(result, lam, slack):
    t, E = result.timepts, result.energies
    bound = E[0] * np.exp(-2 * lam * t)
    assert np.all(E <= bound * (1 + slack) + 1e-12), np.max(E / bound)


@pytest.mark.parametrize("mode", ["line", "geodesic", "min_norm"])
def test_double_integrator_closed_loop_energy_decays_at_certified_rate(mode):
    metric = double_integrator(lam=0.5)
    timepts = np.arange(0, 6.0 + 1e-9, 0.01)
    ref = generate_reference(metric, lambda t: np.array([np.sin(t)]), [0.0, 1.0], timepts)
    ctrl = CCMController(metric, mode)
    res = simulate_tracking(metric, ctrl, ref, [1.5, -0.5], timepts, substeps=2)
    _decay_check(res, 0.5, slack=1e-3)
    # exp(-2 * 0.5 * 6) = 2.5e-3: the bound is met at the final time too.
    assert res.energies[-1] < 3e-3 * res.energies[0]
    assert res.fallback_count == 0


@pytest.mark.parametrize("max_iter", [1, 20])
def test_nonconstant_ccm_closed_loop_decays_at_certified_rate(max_iter):
    # ChainCCM is a CCM by construction (see runtime_fixtures), so the
    # exponential bound is a real guarantee here; max_iter=1 is the
    # dynamic realisation, whose path-independent integral keeps it too.
    metric = ChainCCM(3, [0.5, 0.8], lam=0.5)
    timepts = np.arange(0, 4.0 + 1e-9, 0.02)
    ref = generate_reference(metric, lambda t: np.array([0.3 * np.cos(t)]), [0, 0.2, 0], timepts)
    ctrl = CCMController(metric, "geodesic", max_iter=max_iter)
    res = simulate_tracking(metric, ctrl, ref, [0.6, -0.3, 0.5], timepts)
    exact = np.array([metric.energy(r, x) for r, x in zip(ref.states, res.states, strict=True)])
    if max_iter == 20:
        np.testing.assert_allclose(res.energies, exact, rtol=1e-7)
    else:
        # One iteration per step: the carried path is not a geodesic on the
        # first (cold) steps, then it tracks the geodesic.
        assert np.all(res.energies >= exact * (1 - 1e-12))
        np.testing.assert_allclose(res.energies[5:], exact[5:], rtol=1e-6)
    t = res.timepts
    assert np.all(exact <= exact[0] * np.exp(-2 * 0.5 * t) * (1 + 1e-3))
    assert exact[-1] < 0.05 * exact[0]


def test_bad_arguments_raise_value_error_naming_them():
    ctrl = CCMController(double_integrator(), "line")
    ok_x, ok_u = np.zeros(2), np.zeros(1)
    with pytest.raises(ValueError, match=r"x must have shape \(2,\), found shape \(3,\)"):
        ctrl.control(np.zeros(3), ok_x, ok_u)
    with pytest.raises(ValueError, match=r"x_ref must have shape \(2,\), found shape \(2, 1\)"):
        ctrl.control(ok_x, np.zeros((2, 1)), ok_u)
    with pytest.raises(ValueError, match=r"u_ref must have shape \(1,\), found shape \(2,\)"):
        ctrl.control(ok_x, ok_x, [0.0, 1.0])
    with pytest.raises(ValueError, match=r"x must be finite, found NaN or inf at index \[1\]"):
        ctrl.control([0.0, np.nan], ok_x, ok_u)
    with pytest.raises(ValueError, match="u_ref must be finite"):
        ctrl.control(ok_x, ok_x, [np.inf])
    with pytest.raises(ValueError, match="mode"):
        CCMController(double_integrator(), "lqr")


def test_out_of_domain_is_flagged_every_time_and_warned_once():
    metric = TiltedMetric(box=1.0)
    ctrl = CCMController(metric, "geodesic")
    u_ref = np.zeros(1)
    ctrl.control([0.5, 0.5], [0.0, 0.0], u_ref)
    assert ctrl.last_diagnostics.in_domain
    with pytest.warns(OutsideDomainWarning, match="certified domain"):
        ctrl.control([1.5, 0.5], [0.0, 0.0], u_ref)
    assert not ctrl.last_diagnostics.in_domain
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u = ctrl.control([1.6, 0.5], [0.0, 0.0], u_ref)
    assert not ctrl.last_diagnostics.in_domain and np.isfinite(u).all()


def test_geodesic_failure_falls_back_to_the_line():
    metric = BrokenGradientMetric()
    x, x_ref, u_ref = np.array([0.8, 1.2]), np.array([0.1, -0.3]), np.array([0.4])
    for mode in ("geodesic", "min_norm"):
        ctrl = CCMController(metric, mode)
        u = ctrl.control(x, x_ref, u_ref)
        d = ctrl.last_diagnostics
        assert d.fallback and d.path == "line" and "geodesic failed" in d.fallback_reason
        assert np.isfinite(u).all() and np.isfinite(d.energy)
    # In geodesic mode the fallback is exactly the line controller.
    u_line = CCMController(TiltedMetric(), "line").control(x, x_ref, u_ref)
    u_fb = CCMController(metric, "geodesic").control(x, x_ref, u_ref)
    np.testing.assert_allclose(u_fb, u_line, atol=1e-14)


def test_singular_metric_on_the_path_returns_finite_reference_input():
    metric = SingularMetric()
    # W = diag(x1^2, 1) is singular at x1 = 0, the middle node of the line.
    x, x_ref, u_ref = np.array([1.0, 0.3]), np.array([-1.0, 0.0]), np.array([0.7])
    for mode in ("geodesic", "line", "min_norm"):
        ctrl = CCMController(metric, mode)
        u = ctrl.control(x, x_ref, u_ref)
        d = ctrl.last_diagnostics
        np.testing.assert_array_equal(u, u_ref)
        assert d.fallback and d.path == "none" and "positive definite" in d.fallback_reason
        assert np.isnan(d.energy)
    # Away from x1 = 0 the same metric works without fallback.
    ctrl = CCMController(metric, "geodesic")
    ctrl.control([1.0, 0.3], [0.5, 0.0], u_ref)
    assert not ctrl.last_diagnostics.fallback


def test_line_nodes_set_the_line_quadrature_only():
    metric = ChainCCM(3, [0.5, 0.8])
    x, x_ref, u_ref = np.array([-0.6, 0.5, 0.9]), np.array([0.3, -0.4, 0.2]), np.array([0.1])
    fine = CCMController(metric, "line", line_nodes=41)
    coarse = CCMController(metric, "line", line_nodes=7)
    assert coarse.line_nodes == 7 and coarse.geodesic.nnodes == 11
    # M is polynomial along lines for this fixture, so 7 nodes are exact.
    np.testing.assert_allclose(
        coarse.control(x, x_ref, u_ref), fine.control(x, x_ref, u_ref), atol=1e-12
    )
    assert coarse.last_diagnostics.energy == pytest.approx(fine.last_diagnostics.energy, rel=1e-12)
    with pytest.raises(ValueError, match="line_nodes"):
        CCMController(metric, "line", line_nodes=1)


def test_constant_input_matrix_is_detected_and_can_be_overridden():
    assert CCMController(ChainCCM(3, [0.5, 0.8])).constant_B

    class VaryingB(TiltedMetric):
        def B(self, x):
            x = np.asarray(x, dtype=float)
            return np.stack([np.ones_like(x[..., 0]), 0.5 * x[..., 0]], axis=-1)[..., None]

    varying = VaryingB()
    assert not CCMController(varying).constant_B
    x, x_ref, u_ref = np.array([0.8, 1.2]), np.array([0.1, -0.3]), np.array([0.4])
    for mode in ("geodesic", "line", "min_norm"):
        auto = CCMController(TiltedMetric(), mode)
        forced = CCMController(TiltedMetric(), mode, constant_B=False)
        assert auto.constant_B and not forced.constant_B
        np.testing.assert_allclose(
            auto.control(x, x_ref, u_ref), forced.control(x, x_ref, u_ref), atol=1e-14
        )
        d_auto, d_forced = auto.last_diagnostics, forced.last_diagnostics
        assert d_auto.energy_rate == pytest.approx(d_forced.energy_rate, rel=1e-13)
    # A state-dependent B is evaluated along the path.
    u = CCMController(varying, "line").control(x, x_ref, u_ref)
    u_const = CCMController(varying, "line", constant_B=True).control(x, x_ref, u_ref)
    assert np.abs(u - u_const).max() > 1e-3


def test_verified_metric_skips_the_definiteness_test_only_inside_its_domain():
    def certified(metric):
        metric.VERIFIED, metric.ALPHA2 = True, 3.0  # ALPHA1 = 0.5
        return metric

    x_ref, u_ref = np.array([0.1, -0.3]), np.array([0.4])
    trusted = CCMController(certified(TiltedMetric(box=1.0)), "line")
    plain = CCMController(TiltedMetric(box=1.0), "line")
    assert trusted._pd_certified and not plain._pd_certified
    for x in (np.array([0.8, 0.9]), np.array([1.5, 0.9])):  # inside, then outside the box
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OutsideDomainWarning)
            np.testing.assert_allclose(
                trusted.control(x, x_ref, u_ref), plain.control(x, x_ref, u_ref), atol=1e-14
            )
        assert trusted.last_diagnostics.in_domain == plain.last_diagnostics.in_domain
    assert not trusted.last_diagnostics.in_domain

    # Outside the domain the test is done: a singular W still falls back.
    ctrl = CCMController(certified(SingularMetric(box=0.5)), "line")
    with pytest.warns(OutsideDomainWarning):
        u = ctrl.control(np.array([1.0, 0.3]), np.array([-1.0, 0.0]), u_ref)
    np.testing.assert_array_equal(u, u_ref)
    assert ctrl.last_diagnostics.path == "none"


class _FusedTilted(TiltedMetric):
    """TiltedMetric with a fused ``W_rho_B`` and a state-dependent ``B``.

    Counts the calls of ``W`` and ``W_rho_B`` to show which path ran.
    """

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.calls = {"W": 0, "W_rho_B": 0}

    def W(self, x):
        self.calls["W"] += 1
        return super().W(x)

    def B(self, x):
        x = np.asarray(x, dtype=float)
        return np.stack([np.ones_like(x[..., 0]), 0.5 * x[..., 0]], axis=-1)[..., None]

    def W_rho_B(self, x):
        self.calls["W_rho_B"] += 1
        w = TiltedMetric.W(self, x)
        return w, self.rho(x), self.B(x)


@pytest.mark.parametrize("constant_B", [None, True])
def test_line_uses_the_fused_function_and_agrees_with_separate_calls(constant_B):
    x, x_ref, u_ref = np.array([0.8, 1.2]), np.array([0.1, -0.3]), np.array([0.4])
    fused = _FusedTilted()
    separate = _FusedTilted()
    separate.W_rho_B = None  # as a FORM 'bperp' module has it
    for mode in ("line", "geodesic"):
        a = CCMController(fused, mode, constant_B=constant_B)
        b = CCMController(separate, mode, constant_B=constant_B)
        np.testing.assert_allclose(
            a.control(x, x_ref, u_ref), b.control(x, x_ref, u_ref), rtol=1e-14, atol=1e-14
        )
        da, db = a.last_diagnostics, b.last_diagnostics
        assert da.energy == pytest.approx(db.energy, rel=1e-14)
        assert da.energy_rate == pytest.approx(db.energy_rate, rel=1e-13)
    # The line controller evaluated W only through the fused function.
    fused.calls.update(W=0, W_rho_B=0)
    CCMController(fused, "line").control(x, x_ref, u_ref)
    assert fused.calls == {"W": 0, "W_rho_B": 1}
    # min_norm needs no rho: it keeps the plain W.
    fused.calls.update(W=0, W_rho_B=0)
    CCMController(fused, "min_norm").control(x, x_ref, u_ref)
    assert fused.calls["W_rho_B"] == 0


def test_line_falls_back_without_the_fused_function():
    # TiltedMetric, like modules generated before W_rho_B, has no attribute.
    class Fused(TiltedMetric):
        def W_rho_B(self, x):
            return self.W(x), self.rho(x), self.B(x)

    metric = TiltedMetric()
    assert not hasattr(metric, "W_rho_B")
    x, x_ref, u_ref = np.array([0.8, 1.2]), np.array([0.1, -0.3]), np.array([0.4])
    for constant_B in (None, False):
        plain = CCMController(metric, "line", constant_B=constant_B)
        fused = CCMController(Fused(), "line", constant_B=constant_B)
        assert plain._fused is None and fused._fused is not None
        np.testing.assert_allclose(
            plain.control(x, x_ref, u_ref), fused.control(x, x_ref, u_ref), rtol=1e-14, atol=1e-14
        )


def test_fused_line_with_a_singular_metric_returns_the_reference_input():
    class FusedSingular(SingularMetric):
        def W_rho_B(self, x):
            return self.W(x), self.rho(x), self.B(x)

    u_ref = np.array([0.7])
    ctrl = CCMController(FusedSingular(), "line")
    u = ctrl.control(np.array([1.0, 0.3]), np.array([-1.0, 0.0]), u_ref)
    np.testing.assert_array_equal(u, u_ref)
    assert ctrl.last_diagnostics.path == "none" and u is not u_ref


def test_a_scalar_reference_input_is_accepted_for_one_input():
    metric = double_integrator()
    x, x_ref = np.array([0.4, -0.2]), np.zeros(2)
    u_vec = CCMController(metric, "line").control(x, x_ref, np.array([0.3]))
    for scalar in (0.3, np.float64(0.3), np.array(0.3)):
        np.testing.assert_array_equal(
            CCMController(metric, "line").control(x, x_ref, scalar), u_vec
        )
    # In simulations too: u_ref(t) returning a scalar, and arrays of shape (T,).
    timepts = np.linspace(0.0, 1.0, 11)
    ctrl = CCMController(metric, "line")
    ref = (lambda t: np.zeros(2), lambda t: 0.0)
    scalar = simulate_tracking(metric, ctrl, ref, x, timepts)
    arrays = simulate_tracking(
        metric, CCMController(metric, "line"), (np.zeros((11, 2)), np.zeros(11)), x, timepts
    )
    np.testing.assert_array_equal(scalar.states, arrays.states)
    np.testing.assert_array_equal(
        generate_reference(metric, np.zeros(11), x, timepts).states,
        generate_reference(metric, np.zeros((11, 1)), x, timepts).states,
    )


def test_per_step_flags_say_when_the_guarantee_does_not_apply():
    # Inside the box: in the domain, feedback computed, guaranteed.
    ctrl = CCMController(SingularMetric(), "line")
    ctrl.control([0.5, 0.3], [0.2, 0.0], np.zeros(1))
    d = ctrl.last_diagnostics
    assert d.in_domain and d.feedback and d.guaranteed and not d.fallback
    # W singular on the line: no feedback, u = u_ref, with the reason in words.
    ctrl.control([1.0, 0.3], [-1.0, 0.0], np.array([0.7]))
    d = ctrl.last_diagnostics
    assert d.fallback and not d.feedback and not d.guaranteed and d.path == "none"
    assert "no feedback: returned u = u_ref" in d.fallback_reason
    # Outside the domain: a feedback, but not guaranteed.
    ctrl = CCMController(TiltedMetric(box=1.0), "line")
    with pytest.warns(OutsideDomainWarning):
        ctrl.control([1.5, 0.5], [0.0, 0.0], np.zeros(1))
    d = ctrl.last_diagnostics
    assert d.feedback and not d.in_domain and not d.guaranteed and not d.fallback


def test_tracking_result_counts_the_flagged_steps():
    metric = TiltedMetric(box=1.0)
    timepts = np.linspace(0.0, 2.0, 41)
    x0 = [2.0, 0.5]  # outside the box [-1, 1]^2; the line controller brings it in
    with pytest.warns(OutsideDomainWarning):
        res = simulate_tracking(
            metric, CCMController(metric, "line"), (np.zeros((41, 2)), np.zeros(41)), x0, timepts
        )
    outside = ~res.in_domain
    expected = sum(not (np.abs(x) <= 1.0).all() for x in res.states)
    assert res.outside_domain_count == int(outside.sum()) == expected > 0
    assert outside[0] and not outside[-1]  # it entered the domain
    np.testing.assert_array_equal(res.guaranteed, res.in_domain)  # no fallback here
    assert res.fallback_count == 0 and res.fallback_reasons() == {}
