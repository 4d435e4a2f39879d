"""A candidate proved only at the 1% standard or above is blended back below it.

Known answers (measured, Clarabel): ccm3 on its box with W of degree 4 and
``max_condition: 100`` has the float optimum 12.00368 (constant
multipliers), and its least mean rho is 3,200 at the optimum, 206 at +1%
(the gains rise steeply toward it). The back-off ladder is cut here to one
slack, 0.25, to stand for a program whose small slacks all fail (the dense
family at n = 8): its candidate, 25% above the optimum, is blended with the
point of least gains 0.5% above it, and the blend is proved at weight 1e-4:
certified 0.5% above the optimum, with a rho like the 1% point's. The full
ladder proves this program at 1% (slack 1e-2, the target), which is
blended in the same way.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from sosccm import Box
from sosccm.ccm import System, synthesize
from sosccm.ccm import synthesis as synthesis_module
from sosccm.ccm.result import Outcome

X = sp.symbols("x1:4")


@pytest.fixture
def only_a_large_slack(monkeypatch):
    monkeypatch.setattr(synthesis_module, "BACK_OFF_SLACKS", (0.25,))


def run(**options):
    f = [-X[0] + X[2], X[0] ** 2 - X[1] - 2 * X[0] * X[2] + X[2], -X[1]]
    box = Box(X, [-2] * 3, [2] * 3)
    system = System(X, ["u"], f, [[0], [0], [1]], domain=box, name="ccm3")
    options = {"max_condition": 100.0, **options}
    return synthesize(system, degree=4, rho_degree=2, lam=0.5, **options)


def test_a_large_slack_is_blended_to_half_the_target(only_a_large_slack):
    result = run()
    assert result.verified, result.message
    o = result.optimum
    assert abs(o["solver_value"] - 12.00368) < 1e-4
    assert o["back_off"] == 0.25
    assert o["blend_weight"] == synthesis_module.BLEND_WEIGHTS[0]
    half = synthesis_module.PRICE_TARGET / 2
    assert half * 0.99 < o["gap"] < half * 1.01
    assert o["certified_value"] == result.alpha2 / result.alpha1
    assert result.solver["blend_weight"] == o["blend_weight"]
    # The least gains at +0.5%: between the +1% point's 206 and +0.1%'s 1,100.
    assert 150 < float(result.rho.evaluate(np.zeros(3))) < 400
    assert not result.warnings


def test_a_blend_the_verifier_refuses_is_not_kept(only_a_large_slack, monkeypatch):
    real = synthesis_module._outcome

    def refuse_blends(ccm, sol, times, candidate=False):
        result = real(ccm, sol, times, candidate)
        if "blend_weight" in sol.info:
            result.status = Outcome.UNVERIFIED
        return result

    monkeypatch.setattr(synthesis_module, "_outcome", refuse_blends)
    result = run()
    assert result.verified, result.message
    o = result.optimum
    assert o["blend_weight"] == 1.0
    assert 0.2 < o["gap"] <= 0.25 * (1 + 1e-9)


def test_the_one_percent_candidate_is_blended_to_half_a_percent():
    # The full ladder proves this program at the slack 1e-2 (1.0%); the blend
    # takes it to 0.5%, with the gains of the least-gain point there.
    result = run()
    assert result.verified, result.message
    o = result.optimum
    assert o["back_off"] == synthesis_module.PRICE_TARGET
    assert o["blend_weight"] < 1.0
    assert 0.004 < o["gap"] < 0.006
    assert 150 < float(result.rho.evaluate(np.zeros(3))) < 400


def test_a_candidate_below_the_target_is_not_blended():
    # Without max_condition the same system is proved at the slack 1e-5.
    result = run(objective="condition", max_condition=None)
    assert result.verified, result.message
    o = result.optimum
    assert o["back_off"] < synthesis_module.PRICE_TARGET
    assert o["blend_weight"] == 1.0
    assert 0 <= o["gap"] <= o["back_off"] * (1 + 1e-9)
