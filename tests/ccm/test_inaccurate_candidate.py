"""A final candidate the solver calls inaccurate is judged by the verifier.

Measured: the 12-state cubic chain (global, W and rho of degree 2, lambda
0.5) ends its only solve, a Gram-margin program, with Clarabel's
``AlmostSolved`` at margin 1.0 (the cap); its metric is proved. Here the
status of a 3-state chain's solve is overwritten to the same effect.
"""

from __future__ import annotations

import sympy as sp

from sosccm import Box
from sosccm.ccm import System, synthesize
from sosccm.ccm import synthesis as synthesis_module
from sosccm.ccm.result import Outcome
from sosccm.sos.solution import Status


def chain(n: int) -> System:
    """x_i' = -x_i - x_i^3 + x_{i+1} (i < n), x_n' = u."""
    x = sp.symbols(f"x1:{n + 1}")
    f = [-x[i] - x[i] ** 3 + x[i + 1] for i in range(n - 1)] + [0]
    return System(x, [sp.Symbol("u")], f, [[0]] * (n - 1) + [[1]], name=f"chain{n}")


def test_inaccurate_margin_solve_is_verified(monkeypatch):
    real = synthesis_module._timed_solve

    def almost(ccm, times, tight=False):
        sol = real(ccm, times, tight)
        sol.status, sol.solver_status = Status.OPTIMAL_INACCURATE, "AlmostSolved"
        return sol

    monkeypatch.setattr(synthesis_module, "_timed_solve", almost)
    result = synthesize(chain(3), degree=2, rho_degree=2, lam=0.5)
    assert result.solver["status"] == "optimal_inaccurate"
    assert result.verified, result.message


def test_an_inaccurate_margin_solve_is_not_repeated_tighter(monkeypatch):
    # Tighter tolerances only move where an interior-point path stops: a solve
    # that stopped short of the default ones stops at the same iterate, so the
    # back-off goes on to the next slack instead of solving the same program
    # again. Every back-off candidate is made inaccurate and unproved here.
    real_solve, real_outcome = synthesis_module._timed_solve, synthesis_module._outcome
    calls = []

    def almost(ccm, times, tight=False):
        sol = real_solve(ccm, times, tight)
        calls.append(tight)
        if ccm.backed_off:
            sol.status, sol.solver_status = Status.OPTIMAL_INACCURATE, "AlmostSolved"
        return sol

    def unproved(ccm, sol, times, candidate=False):
        result = real_outcome(ccm, sol, times, candidate)
        result.status = Outcome.UNVERIFIED
        return result

    monkeypatch.setattr(synthesis_module, "_timed_solve", almost)
    monkeypatch.setattr(synthesis_module, "_outcome", unproved)
    monkeypatch.setattr(synthesis_module, "_margin_short", lambda result: True)
    x = sp.symbols("x1:3")
    box = Box(x, [-1, -1], [1, 1])
    system = System(x, [sp.Symbol("u")], [-x[0] + x[1], 0], [[0], [1]], domain=box)
    result = synthesize(system, degree=0, lam=0.5, objective="condition", multiplier_degree=0)
    assert len(result.search["back_off"]) == len(synthesis_module.BACK_OFF_SLACKS)
    assert calls and not any(calls)
