"""Extension ``explicit``: the seed's two-stage explicit feedback, proved and simulated.

Stage 1 finds the metric of the seed's 3-state system on its box, stage 2 a
linear law ``k(x)`` with the metric fixed (examples/systems/ccm3_explicit.yaml).
The tests check the proof (and that tampering with ``k`` breaks it), the
generated ``k``/``K``, the runtime mode and the claim itself: along the closed
loop ``u = u_ref + k(x) - k(x_ref)`` the geodesic energy decays at least like
``exp(-2 lambda_k t)``, which the open loop (``u = u_ref``) does not.
"""

from __future__ import annotations

import copy
import json
import types
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from sosccm import Box
from sosccm.ccm import System, synthesize
from sosccm.ccm.extensions.explicit import Stage2Program, check_settings, explicit_feedback
from sosccm.certificate import load_certificate, save_certificate
from sosccm.certificate.model import hash_document
from sosccm.cli import main
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.errors import ArgumentError, OptionError
from sosccm.runtime import CCMController
from sosccm.runtime.geodesic import GeodesicSolver
from sosccm.systemfile import load_system_file
from sosccm.verify import check

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples/systems/ccm3_explicit.yaml"


@pytest.fixture(scope="module")
def proved(tmp_path_factory):
    spec = load_system_file(EXAMPLE)
    result = synthesize(spec.to_system(), spec.to_options())
    assert result.verified, result.message
    assert "explicit" in result.certificate.extensions, result.warnings
    folder = tmp_path_factory.mktemp("explicit")
    path = folder / "ccm3_explicit.cert.json"
    save_certificate(result.certificate, path)
    module = load_metric_module(write_metric_module(result.certificate, folder, check(path)))
    return result, path, module


def test_law_is_proved_from_the_file(proved):
    result, path, module = proved
    report = check(path)
    assert report.proved, report.message
    names = {c.condition for c in report.constraints}
    assert {"contraction", "metric_lower", "metric_upper", "explicit_contraction"} == names
    fields = load_certificate(path).extensions["explicit"]
    assert fields["lambda"] == Fraction(1, 2)
    assert result.search["explicit"]["status"] == "verified"
    assert any(c.name == "explicit.constant_B" and c.ok for c in report.checks)
    assert module.VERIFIED is True and "explicit" in module.CONTROLLER_MODES
    assert module.EXPLICIT_LAMBDA == 0.5


def test_tampering_with_k_fails_verification(proved, tmp_path):
    _, path, _ = proved
    doc = json.loads(path.read_text())
    bad = copy.deepcopy(doc)
    k0 = bad["extensions"]["explicit"]["k"][0]
    k0["coefficients"][0] = str(Fraction(k0["coefficients"][0]) * Fraction(1, 10))
    bad["sha256"] = hash_document(bad)  # a consistent hash: only the proof can catch it
    target = tmp_path / "tampered.cert.json"
    target.write_text(json.dumps(bad))
    assert not check(target).proved
    assert main(["-q", "verify", str(target)]) == 1
    assert main(["-q", "verify", str(path)]) == 0


def test_generated_k_and_K(proved):
    result, _, module = proved
    k_exact = result.certificate.extensions["explicit"]["k"][0]
    rng = np.random.default_rng(1)
    X = rng.uniform(-2, 2, size=(50, 3))
    ref = np.zeros(50)
    for e, c in zip(k_exact.exponents, k_exact.coefficients, strict=True):
        ref += float(c) * np.prod(X ** np.asarray(e), axis=1)
    assert np.allclose(module.k(X)[:, 0], ref, atol=1e-12)
    assert np.allclose(module.k(X[0]), ref[0], atol=1e-12)
    h = 1e-6
    fd = np.stack(
        [
            (module.k(X + h * np.eye(3)[j]) - module.k(X - h * np.eye(3)[j]))[:, 0] / (2 * h)
            for j in range(3)
        ],
        axis=1,
    )
    assert np.allclose(module.K(X)[:, 0, :], fd, atol=1e-6)
    assert np.allclose(module.K(X[3]), module.K(X)[3])
    assert np.allclose(module.k_difference(X[0], X[1]), module.k(X[0]) - module.k(X[1]))
    ctrl = CCMController(module, mode="explicit")
    u = ctrl.control(X[0] / 4, X[1] / 4, np.array([0.2]))
    assert np.allclose(u, 0.2 + module.k(X[0] / 4) - module.k(X[1] / 4))
    assert ctrl.last_diagnostics.path == "explicit" and ctrl.last_diagnostics.in_domain
    with pytest.raises(ValueError, match="finite"):
        ctrl.control(np.array([np.nan, 0.0, 0.0]), X[1], np.zeros(1))


def _coefficients(cert):
    k = cert.extensions["explicit"]["k"][0]
    return dict(zip(k.exponents, k.coefficients, strict=True))


def test_degree_two_law_is_proved_by_the_exact_analysis(proved, tmp_path):
    # The exact analysis of stage 2 (sosccm/ccm/explicit_exact.py): on the
    # feasibility metric, 17 terms no Gram product reaches must vanish, which
    # leaves 4 of the 9 coefficients free: a linear part plus q (x3 - x1/2)^2.
    # Without it the solver's law failed on a 1.9e-16 x1^3 x2 x3 y1 y2 residual.
    result, _, _ = proved
    out = explicit_feedback(result.certificate, degree=2, lam=0.5)
    assert out.verified and out.lam == 0.5, out.message
    c = _coefficients(out.certificate)
    q = c[(0, 0, 2)]
    assert q != 0 and c[(1, 0, 1)] == -q and c[(2, 0, 0)] == q / 4
    assert set(c) == {(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 2), (1, 0, 1), (2, 0, 0)}
    assert 0.05 < float(q) < 0.09 and -3.4 < float(c[(0, 0, 1)]) < -3.2
    path = tmp_path / "quadratic.cert.json"
    save_certificate(out.certificate, path)
    assert main(["-q", "verify", str(path)]) == 0
    doc = json.loads(path.read_text())
    for exponent, factor in (([0, 0, 2], Fraction(1) + Fraction(1, 10**12)), ([0, 0, 1], 10)):
        bad = copy.deepcopy(doc)
        k0 = bad["extensions"]["explicit"]["k"][0]
        at = k0["exponents"].index(exponent)
        k0["coefficients"][at] = str(Fraction(k0["coefficients"][at]) * factor)
        bad["sha256"] = hash_document(bad)
        target = tmp_path / f"tampered{at}.cert.json"
        target.write_text(json.dumps(bad))
        assert main(["-q", "verify", str(target)]) == 1


def test_facial_reduction_strands_and_imposes_the_dropped_terms(proved):
    # A Gram matrix that leaves monomials at zero: the next round drops them,
    # and the terms only they reached become exact rows of the analysis.
    result, _, _ = proved
    cert = result.certificate
    settings = check_settings({"degree": 2}, 3, 1, True)
    stage = Stage2Program(cert, 2, 0.5, float(cert.eps), settings)
    basis = stage.affine.basis  # over (z1, z2, z3, y1, y2, y3)
    assert basis.shape == (30, 6) and stage.affine.rows == 17
    assert len(stage.affine.directions) == 4

    def solution(diagonal):
        return types.SimpleNamespace(gram=lambda c: types.SimpleNamespace(Q=np.diag(diagonal)))

    assert stage.facially_reduced(solution(np.ones(30))) is None
    # y3 times the six quadratic monomials in z, left at zero:
    dropped = (basis[:, 5] == 1) & (basis[:, :3].sum(axis=1) == 2)
    assert dropped.sum() == 6
    reduced = stage.facially_reduced(solution(np.where(dropped, 1e-9, 1.0)))
    assert np.array_equal(reduced, basis[~dropped])
    again = Stage2Program(cert, 2, 0.5, float(cert.eps), settings, restrict=reduced)
    assert again.affine.basis.shape[0] == 24 and again.affine.rows == 18
    assert len(again.affine.directions) == 3  # one more coefficient fixed exactly
    # The same for y1: no law cancels what is stranded, said before any solve.
    y1 = (basis[:, 3] == 1) & (basis[:, :3].sum(axis=1) == 2)
    none = Stage2Program(cert, 2, 0.5, float(cert.eps), settings, restrict=basis[~y1])
    assert none.affine is None and none.program is None


def test_degree_three_law_has_its_cubic_terms_cancelled_exactly(proved):
    result, _, _ = proved
    out = explicit_feedback(result.certificate, degree=3, lam=0.5)
    assert out.verified and out.lam == 0.5, out.message
    c = _coefficients(out.certificate)
    assert c and all(sum(e) <= 2 for e in c)  # every cubic coefficient is forced to 0
    assert check(out.certificate).proved


def _closed_loop(module, law, x0, xr0, horizon):
    """Plant and reference together, ``u_ref = 0.3 sin t``, continuous-time law."""
    n = module.NSTATES

    def rhs(t, y):
        x, xr = y[:n], y[n:]
        ur = np.array([0.3 * np.sin(t)])
        u = ur + (law(x, xr) if law is not None else 0.0)
        return np.concatenate([module.f(x) + module.B(x) @ u, module.f(xr) + module.B(xr) @ ur])

    times = np.linspace(0.0, horizon, 41)
    sol = solve_ivp(
        rhs, (0, horizon), np.concatenate([x0, xr0]), t_eval=times, rtol=1e-10, atol=1e-12
    )
    return times, sol.y[:n].T, sol.y[n:].T


def _energies(module, X, Xr):
    solver = GeodesicSolver(module, 6, max_iter=60, tol=1e-12)
    return np.array([solver.solve_checked(xr, x, 60).energy for x, xr in zip(X, Xr, strict=True)])


def test_closed_loop_meets_the_exponential_bound(proved):
    _, _, module = proved
    lam = module.EXPLICIT_LAMBDA
    x0, xr0 = np.array([0.6, -0.5, 0.7]), np.array([0.1, -0.1, 0.05])
    times, X, Xr = _closed_loop(module, module.k_difference, x0, xr0, 8.0)
    assert np.all(module.in_domain(X)) and np.all(module.in_domain(Xr))
    E = _energies(module, X, Xr)
    bound = E[0] * np.exp(-2 * lam * times)
    assert np.all(E <= bound * (1 + 1e-6) + 1e-14), np.max(E / bound)
    assert E[-1] / E[0] < 1e-3  # decayed by more than the bound's factor exp(-8) = 3e-4 allows
    # The Euclidean consequence: |e(t)| <= sqrt(alpha2 / alpha1) exp(-lambda t) |e(0)|.
    err = np.linalg.norm(X - Xr, axis=1)
    kappa = np.sqrt(module.ALPHA2 / module.ALPHA1)
    assert np.all(err <= kappa * np.exp(-lam * times) * err[0] * (1 + 1e-9))
    # Without the law (u = u_ref) the plant drifts away from the reference and leaves the box.
    times, X, Xr = _closed_loop(module, None, x0, xr0, 8.0)
    assert np.linalg.norm(X[-1] - Xr[-1]) > 3 * err[0] and not np.all(module.in_domain(X))


@pytest.fixture(scope="module")
def cubic():
    """The proved stage-1 metric of the cubic system on [-1, 1]^2 (W degree 2, lambda 0.5)."""
    x1, x2 = sp.symbols("x1 x2")
    system = System(
        [x1, x2],
        ["u"],
        [-x1 + x2, -(x1**3) - x2],
        [[0], [1]],
        domain=Box([x1, x2], [-1, -1], [1, 1]),
        name="cubic",
    )
    result = synthesize(system, degree=2, lam=0.5)
    assert result.verified, result.message
    return result


def test_stage_two_infeasible_keeps_stage_one(cubic):
    result = cubic
    # A linear law cannot cancel the cubic term at a rate this high.
    out = explicit_feedback(result.certificate, degree=1, lam=5.0)
    assert out.status == "infeasible" and not out.verified
    assert "open question" in out.message and "stage-1 metric is kept" in out.message
    assert "explicit" not in out.certificate.extensions and check(out.certificate).proved
    # A cubic one can, and bisection finds its rate.
    best = explicit_feedback(result.certificate, degree=3, lam=2.0, maximize=True, tol=0.05)
    assert best.verified and 0.9 < best.lam < 1.05, best.steps


def test_equilibrium_constraint_is_exact(cubic):
    # Equilibrium x_eq = (0.5, 0.5) of f + B k needs k(x_eq) = -f_2(x_eq) / 1 + ...
    result = cubic
    out = explicit_feedback(result.certificate, degree=3, lam=0.5, equilibrium=[0.5, 0.5])
    assert out.verified, out.message
    report = out.verification
    assert any(c.name == "explicit.equilibrium" and c.ok for c in report.checks)
    k = out.certificate.extensions["explicit"]["k"][0]
    value = sum(
        c * Fraction(1, 2) ** sum(e) for e, c in zip(k.exponents, k.coefficients, strict=True)
    )
    assert value == Fraction(1, 8) + Fraction(1, 2)  # f_2(x_eq) + k(x_eq) = 0 exactly


def test_equilibrium_outside_the_range_of_B_is_infeasible_exactly(cubic):
    result = cubic
    # f_1(x_eq) = -0.5 + 0.25 != 0 and B = e_2: no k gives f + B k = 0 there.
    out = explicit_feedback(result.certificate, degree=2, lam=0.5, equilibrium=[0.5, 0.25])
    assert out.status == "infeasible" and out.steps == [{"lambda": 0.5, "status": "infeasible"}]
    assert "no law of this degree satisfies the exact conditions" in out.message
    assert "stage-1 metric is kept" in out.message and check(out.certificate).proved


def test_two_inputs_quadratic_law():
    # Two inputs, each k_a of degree 2 over its own coefficient columns.
    x1, x2, x3 = sp.symbols("x1 x2 x3")
    system = System(
        [x1, x2, x3],
        ["u1", "u2"],
        [-x1 + x2, -(x1**3) - x2 + x3, -x3],
        [[0, 0], [1, 0], [0, 1]],
        domain=Box([x1, x2, x3], [-1, -1, -1], [1, 1, 1]),
        name="two_inputs",
    )
    result = synthesize(system, degree=2, lam=0.5)
    assert result.verified, result.message
    out = explicit_feedback(result.certificate, degree=2, lam=0.5)
    assert out.verified and out.lam == 0.5, out.message
    k1, k2 = out.certificate.extensions["explicit"]["k"]
    assert k1.exponents and k2.exponents and check(out.certificate).proved


def test_state_dependent_B_is_refused():
    x1, x2 = sp.symbols("x1 x2")
    system = System(
        [x1, x2],
        ["u"],
        [x2, -x1],
        [[0], [1 + x1**2]],
        domain=Box([x1, x2], [-1, -1], [1, 1]),
        name="sdb",
    )
    with pytest.raises(OptionError, match="constant B"):
        synthesize(system, degree=0, extensions={"explicit": {"degree": 1}})


def test_cli_explicit(proved, tmp_path):
    _, path, _ = proved
    out = tmp_path / "out"
    assert (
        main(["-q", "explicit", str(path), "--degree", "1", "--lambda", "0.25", "-o", str(out)])
        == 0
    )
    cert = load_certificate(out / "ccm3_explicit.cert.json")
    assert cert.extensions["explicit"]["lambda"] == Fraction(1, 4)
    assert (out / "ccm3_explicit_metric.py").is_file()
    assert (
        main(
            [
                "-q",
                "explicit",
                str(path),
                "--degree",
                "1",
                "--lambda",
                "50",
                "-o",
                str(tmp_path / "none"),
            ]
        )
        == 1
    )
    assert not (tmp_path / "none").exists()
    with pytest.raises(ArgumentError):
        explicit_feedback(cert, degree=0)
