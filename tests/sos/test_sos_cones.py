"""DSOS and SDSOS Gram cones: known optima, certificates, refusals.

Known answers for ``max g  s.t.  (x^2 + x + 1)^2 - g`` in the cone, Gram
basis (1, x, x^2), ``Q_00 = 1 - g``, ``Q_01 = Q_12 = Q_22 = 1``,
``Q_11 + 2 Q_02 = 3``:

* SOS: ``g* = min (x^2 + x + 1)^2 = (3/4)^2 = 9/16``;
* DSOS: row 2 gives ``1 >= |Q_02| + 1``, so ``Q_02 = 0``; row 0 gives
  ``1 - g >= 1``, so ``g* = 0``;
* SDSOS: with ``Q_02 = 0`` the pair (1, 2) needs ``a_12 * 1 >= 1`` of
  ``Q_11 = 3``, leaving at most 2 for pair (0, 1), which needs
  ``(1 - g) * 2 >= 1``: ``g* = 1/2`` (the solvers find no better ``Q_02``).

And the Gram margin of ``4 x^2 + 2 x + 1`` (``Q = [[1, 1], [1, 4]]``, the
only Gram matrix): ``lambda_min = (5 - sqrt 13) / 2`` for SOS and SDSOS (a
2 x 2 SDD matrix is a PSD one), and 0 for DSOS (``1 - t >= |1|``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from sosccm import SOSProgram
from sosccm.errors import ArgumentError
from sosccm.sos.cones import GRAM_CONES, check_cone
from sosccm.sos.solvers.clarabel import ClarabelSolver

x = sp.Symbol("x")
OPTIMUM = {"sos": 9 / 16, "sdsos": 1 / 2, "dsos": 0.0}


def _lower_bound(cone: str, solver: str = "clarabel"):
    prog = SOSProgram([x])
    prog.use_cone(cone)
    g = prog.new_scalar("g")
    prog.add_sos((x**2 + x + 1) ** 2 - g)
    prog.maximize(g)
    return prog, g, prog.solve(solver)


@pytest.mark.parametrize("solver", ["clarabel", "scs"])
@pytest.mark.parametrize("cone", GRAM_CONES)
def test_known_optimum_is_found_and_certified(cone, solver):
    prog, g, sol = _lower_bound(cone, solver)
    assert sol.ok
    assert sol[g] == pytest.approx(OPTIMUM[cone], abs=1e-5)
    assert sol.info["cone"] == cone
    cert = sol.certify()
    assert cert.proved
    # A proved lower bound, within the back-off of the optimum.
    assert cert.certified_value <= OPTIMUM[cone] + 1e-12
    assert cert.certified_value == pytest.approx(OPTIMUM[cone], abs=1e-5)


def test_dsos_infeasible_where_sos_is_feasible():
    for cone, feasible in (("sos", True), ("sdsos", True), ("dsos", False)):
        prog = SOSProgram([x])
        prog.use_cone(cone)
        prog.add_sos((x**2 + x + 1) ** 2 - sp.Rational(3, 10))
        sol = prog.solve()
        assert sol.ok is feasible, cone
        if feasible:
            assert sol.certify().proved
        else:
            assert str(sol.status) == "infeasible"


def test_sdsos_infeasible_where_sos_is_feasible():
    # 0.53 lies between the SDSOS optimum 1/2 and the SOS optimum 9/16.
    for cone, feasible in (("sos", True), ("sdsos", False)):
        prog = SOSProgram([x])
        prog.use_cone(cone)
        prog.add_sos((x**2 + x + 1) ** 2 - sp.Rational(53, 100))
        assert prog.solve().ok is feasible, cone


@pytest.mark.parametrize(
    ("cone", "margin"),
    [("sos", (5 - math.sqrt(13)) / 2), ("sdsos", (5 - math.sqrt(13)) / 2), ("dsos", 0.0)],
)
def test_gram_margin_in_each_cone(cone, margin):
    prog = SOSProgram([x])
    prog.use_cone(cone)
    prog.add_sos(4 * x**2 + 2 * x + 1)
    prog.maximize_gram_margin(10.0)
    sol = prog.solve()
    assert sol.ok
    assert sol.info["gram_margin"] == pytest.approx(margin, abs=1e-6)


def test_compiled_cones_and_auxiliary_variables():
    # One 3 x 3 Gram block: 3 pairs.
    prog = SOSProgram([x])
    prog.add_sos((x**2 + x + 1) ** 2)
    n = prog.nvars
    prog.use_cone("sos")
    sos = prog.compile()
    assert [k for k, _ in sos.cones] == ["zero", "psd"] and sos.nvars == n
    prog.use_cone("sdsos")
    sdsos = prog.compile()
    # links Q_ii = sum of the pairs' parts (3 rows), one SOC(3) per pair
    assert sdsos.cones[1:] == [("zero", 3), ("soc", 3), ("soc", 3), ("soc", 3)]
    assert sdsos.nvars == n + 6 and sdsos.nzero == sos.nzero
    prog.use_cone("dsos")
    dsos = prog.compile()
    # |Q_ij| <= T_ij (2 rows per pair) and Q_ii >= sum_j T_ij (3 rows)
    assert dsos.cones[1:] == [("nonneg", 9)] and dsos.nvars == n + 3


def test_dd_and_sdd_solutions_are_what_they_claim():
    for cone in ("sdsos", "dsos"):
        prog, _, sol = _lower_bound(cone)
        Q = sol.gram(prog.constraints[0]).Q
        off = np.abs(Q - np.diag(np.diag(Q))).sum(axis=1)
        if cone == "dsos":
            assert np.all(np.diag(Q) - off >= -1e-7)
        # SDD and DD matrices are PSD
        assert np.linalg.eigvalsh(Q).min() >= -1e-7


def test_unknown_cone_is_refused():
    with pytest.raises(ArgumentError, match="sos, sdsos, dsos"):
        check_cone("psd")
    with pytest.raises(ArgumentError):
        SOSProgram([x]).use_cone("SOS ")


def test_solver_without_second_order_cones_is_refused_before_compiling(monkeypatch):
    monkeypatch.setattr(ClarabelSolver, "SUPPORTED_CONES", frozenset({"zero", "nonneg", "psd"}))
    prog = SOSProgram([x])
    prog.use_cone("sdsos")
    prog.add_sos(x**2 + 1)

    def no_compile():
        raise AssertionError("compiled before the cone check")

    monkeypatch.setattr(prog, "compile", no_compile)
    with pytest.raises(ArgumentError, match="soc cones"):
        prog.solve()
    # DSOS needs only linear cones
    prog.use_cone("dsos")
    monkeypatch.undo()
    monkeypatch.setattr(ClarabelSolver, "SUPPORTED_CONES", frozenset({"zero", "nonneg", "psd"}))
    assert prog.solve().ok


def test_cvxpy_export_has_second_order_cones():
    cp = pytest.importorskip("cvxpy")
    prog, _, _ = _lower_bound("sdsos")
    export = prog.to_cvxpy()
    assert any(isinstance(c, cp.SOC) for c in export.constraints)
    export.problem.solve(solver="CLARABEL")
    assert export.problem.value == pytest.approx(0.5, abs=1e-6)
