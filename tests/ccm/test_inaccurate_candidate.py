"""A final candidate the solver calls inaccurate is judged by the verifier.

Measured: the 12-state cubic chain (global, W and rho of degree 2, lambda
0.5) ends its only solve, a Gram-margin program, with Clarabel's
``AlmostSolved`` at margin 1.0 (the cap); its metric is proved. Here the
status of a 3-state chain's solve is overwritten to the same effect.
"""

from __future__ import annotations

import sympy as sp

from sosccm.ccm import System, synthesize
from sosccm.ccm import synthesis as synthesis_module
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
