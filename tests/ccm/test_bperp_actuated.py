"""Form bperp with W depending on an actuated state (examples/systems/actuated_metric.yaml).

The form needs only ``Bperp' (d_{b_j} W - (db_j/dx) W - W (db_j/dx)') Bperp
= 0`` (Manchester and Slotine, IEEE TAC 2017, (C2)), not ``dW/dx B = 0`` on
all of W. For ``x1' = x1 (x2^2 - 1) + x2^2 / 2``, ``x2' = u`` on ``|x1| <=
0.4``, ``|x2| <= 2`` (B = e2) the example file proves by hand:

* every W independent of x2 (the strong condition) has ``lambda < 5/9``;
* ``W = [[1, -5 x2], [-5 x2, 1 + 50 x2^2]]`` works for every ``lambda < 1``,
  and ``lambda < 1`` is necessary.

So at the shipped rate 0.8 the strong search is infeasible and the weak one
is proved; the rate searches land in ``(1/2, 5/9)`` and ``[0.95, 1)``.
"""

from __future__ import annotations

import dataclasses
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from sosccm import Box
from sosccm.ccm import System, maximize_lambda, synthesize
from sosccm.ccm.extensions.explicit import explicit_feedback
from sosccm.certificate import ExactPolynomial, certificate_sha256
from sosccm.cli import main
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.errors import ArgumentError
from sosccm.runtime import CCMController, simulate_tracking
from sosccm.systemfile import load_system_file
from sosccm.verify import check
from sosccm.verify.structure import killing, projected_killing

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "systems" / "actuated_metric.yaml"


@pytest.fixture(scope="module")
def spec():
    return load_system_file(EXAMPLE)


@pytest.fixture(scope="module")
def weak(spec):
    result = synthesize(spec.to_system(), spec.to_options())
    assert result.verified, result.message
    return result


def _depends_on_x2(p: ExactPolynomial) -> bool:
    return any(e[1] > 0 for e, c in zip(p.exponents, p.coefficients, strict=True) if c)


def test_strong_condition_is_infeasible_and_the_weak_one_is_proved_at_the_shipped_rate(spec, weak):
    # W independent of x2: dW/dx B = 0 on all of W, the only option before.
    strong = synthesize(spec.to_system(), spec.to_options(depends_on=("x1",)))
    assert strong.status == "infeasible" and not strong.verified
    assert "try depends_on: [x1, x2]" in strong.message  # the advice names the weak option
    assert weak.lam == 0.8 and weak.alpha1 == 1.0
    # The condition objective, measured: 46.69 (solver optimum 46.690).
    assert weak.condition_number == pytest.approx(46.69, rel=1e-3)
    cert = weak.certificate
    assert not _depends_on_x2(cert.W[0][0])  # the projected block: W11(x1)
    assert _depends_on_x2(cert.W[0][1])  # W12 depends on the actuated state
    assert projected_killing(cert).ok and weak.verification.check("killing").ok
    assert not killing(cert).ok  # the full dW/dx B = 0 fails: it was not imposed


def test_rate_searches_land_where_the_hand_bounds_say(spec):
    system = spec.to_system()
    common = {"objective": "feasibility", "max_condition": 1000.0, "upper": 3.0, "tol": 1e-2}
    strong = maximize_lambda(system, spec.to_options(depends_on=("x1",)), **common)
    weak = maximize_lambda(system, spec.to_options(), **common)
    assert strong.verified and weak.verified
    # Measured: 0.5508 and 0.9961.
    assert 0.5 < strong.lam < 5 / 9
    assert 0.95 <= weak.lam < 1.0


def test_form_rho_still_imposes_dW_dx_B_on_all_of_W(spec):
    # The multiplier's path integral needs the full condition: form rho with
    # x2 in depends_on gets a W that does not depend on x2 at all.
    options = spec.to_options(form="rho", lam=0.5, rho_degree=2, objective="feasibility")
    result = synthesize(spec.to_system(), options)
    assert result.verified, result.message
    assert not any(_depends_on_x2(p) for row in result.certificate.W for p in row)
    assert killing(result.certificate).ok


def test_projected_rows_hold_exactly_for_a_non_dyadic_null_space():
    # B = (3, 1)': Bperp = (-1/3, 1) is not a float vector, and W depends on
    # both (actuated) states; the rows are rationals, so the verifier's
    # exact N' (d_b W) N = 0 holds.
    x1, x2 = sp.symbols("x1 x2")
    system = System(
        [x1, x2],
        ["u"],
        [x2, -x1 - x2 + x1**2 / 4],
        [[3], [1]],
        domain=Box([x1, x2], [-1, -1], [1, 1]),
        name="skew",
    )
    result = synthesize(system, form="bperp", degree=2, lam=0.2, objective="feasibility")
    assert result.verified, result.message
    assert result.verification.check("killing").ok
    assert projected_killing(result.certificate).ok


def _poly(terms: dict[tuple[int, int], int]) -> ExactPolynomial:
    return ExactPolynomial(tuple(terms), tuple(Fraction(v) for v in terms.values()), 2)


def test_projected_check_alone(weak):
    # W12 = x2 passes the projected check and fails the full one; W11 = 1 + x2 fails both.
    cert = weak.certificate
    one, w12 = _poly({(0, 0): 1}), _poly({(0, 1): 1})
    ok = dataclasses.replace(cert, W=((one, w12), (w12, one)))
    assert projected_killing(ok).ok and not killing(ok).ok
    bad = dataclasses.replace(cert, W=((_poly({(0, 0): 1, (0, 1): 1}), w12), (w12, one)))
    result = projected_killing(bad)
    assert not result.ok and "entry [0][0] of Bperp' K Bperp" in result.message


def test_a_certificate_whose_projected_block_moves_along_the_input_is_refused(weak, tmp_path):
    # Tamper: W11 gets a term in the actuated state x2, hash resealed.
    doc = weak.certificate.to_dict()
    w11 = doc["metric"]["W"][0][0]
    w11["exponents"].append([0, 1])
    w11["coefficients"].append("1/1000")
    doc["sha256"] = certificate_sha256(doc)
    path = tmp_path / "tampered.cert.json"
    path.write_text(json.dumps(doc))
    report = check(doc)
    assert not report.proved
    assert "entry [0][0] of Bperp' K Bperp nonzero" in report.check("killing").message
    assert main(["verify", str(path), "--quiet"]) == 1


def test_min_norm_closed_loop_decays_at_the_certified_rate(weak, tmp_path):
    path = write_metric_module(weak.certificate, tmp_path, report=weak.verification)
    metric = load_metric_module(path)
    assert metric.VERIFIED is True and tuple(metric.CONTROLLER_MODES) == ("min_norm",)
    with pytest.raises(ValueError, match="needs a certified multiplier rho") as info:
        CCMController(metric, "geodesic")
    assert "\n" not in str(info.value)
    assert "CCMController(metric, 'min_norm')" in metric.__doc__  # the usage example runs
    assert main(["simulate", str(path), "--mode", "line", "--quiet"]) == 2
    dt, horizon = 0.01, 6.0
    t = np.arange(0.0, horizon + 0.5 * dt, dt)
    x_ref, u_ref = np.zeros((t.size, 2)), np.zeros((t.size, 1))
    for x0 in ([0.3, 1.0], [-0.3, -1.0]):
        res = simulate_tracking(metric, CCMController(metric, "min_norm"), (x_ref, u_ref), x0, t)
        assert metric.in_domain(res.states).all()
        assert all(d.in_domain for d in res.diagnostics) and res.fallback_count == 0
        E = res.energies
        envelope = E[0] * np.exp(-2 * metric.LAMBDA * t)
        # Zero-order hold at 0.01 s: measured at most 1.002 times the envelope.
        assert np.all(E <= 1.01 * envelope + 1e-12), float(np.max(E / envelope))
        assert E[-1] < 1e-3 * E[0]  # exp(-2 * 0.8 * 6) = 6.8e-5


def test_the_explicit_extension_asks_for_dW_dx_B_on_all_of_W(spec, weak):
    # Its tracking loop x' = f + B k + B (u_ref - k(x_ref)) moves W along B,
    # so with extension explicit W is kept free of x2: proved at 0.5 < 5/9,
    # infeasible at the shipped 0.8 (the strong bound).
    explicit = {"explicit": {"degree": 1, "lambda": 0.3}}
    low = synthesize(spec.to_system(), spec.to_options(lam=0.5, extensions=explicit))
    assert low.verified, low.message
    cert = low.certificate
    assert not any(_depends_on_x2(p) for row in cert.W for p in row)
    assert low.verification.check("explicit.killing").ok
    high = synthesize(spec.to_system(), spec.to_options(extensions=explicit))
    assert high.status == "infeasible"
    # Stage 2 alone on the weak metric is refused, and a certificate that
    # pairs the weak metric with an explicit law fails explicit.killing.
    with pytest.raises(ArgumentError, match="needs dW/dx B = 0 on all of W"):
        explicit_feedback(weak.certificate, degree=1, lam=0.3)
    (law,) = [c for c in cert.constraints if c.condition == "explicit_contraction"]
    paired = dataclasses.replace(
        weak.certificate,
        extensions=dict(cert.extensions),
        constraints=(*weak.certificate.constraints, law),
        sha256="",
    )
    doc = paired.to_dict()
    doc["sha256"] = certificate_sha256(doc)
    report = check(doc)
    assert not report.proved and not report.check("explicit.killing").ok
