"""Clarabel back end: the only module that imports clarabel.

See ``shared/STYLE.md`` for the facts relied on: CSC data only (a CSR matrix
makes the Rust side panic with a BaseException), an explicit zero P, verbose
off by default and statuses compared against ``clarabel.SolverStatus``.

The allow-list is every field of ``clarabel.DefaultSettings`` in clarabel
0.11.1 that is a plain number, boolean or short word, each with the range the
solver's documentation gives; :data:`EXCLUDED` names the others and why.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ...errors import ArgumentError, SolverNotInstalled
from ..compile import ConicProblem
from .base import Solver
from .result import RawResult, Status
from .settings import choice, count, flag, real

__all__ = ["ClarabelSolver", "solve_clarabel", "STATUS_MAP", "EXCLUDED"]

STATUS_MAP = {
    "Solved": Status.OPTIMAL,
    "AlmostSolved": Status.OPTIMAL_INACCURATE,
    "PrimalInfeasible": Status.INFEASIBLE,
    "AlmostPrimalInfeasible": Status.INFEASIBLE_INACCURATE,
    "DualInfeasible": Status.UNBOUNDED,
    "AlmostDualInfeasible": Status.UNBOUNDED_INACCURATE,
    "MaxIterations": Status.USER_LIMIT,
    "MaxTime": Status.USER_LIMIT,
    "CallbackTerminated": Status.USER_LIMIT,
    "NumericalError": Status.SOLVER_ERROR,
    "InsufficientProgress": Status.SOLVER_ERROR,
    "Unsolved": Status.SOLVER_ERROR,
}

# Fields of clarabel.DefaultSettings that are not on the allow-list.
EXCLUDED = {
    "pardiso_iparm": "a list of 64 integers for the Pardiso solver, not a plain setting",
}

_TOLERANCES = (
    "tol_gap_abs",
    "tol_gap_rel",
    "tol_feas",
    "tol_infeas_abs",
    "tol_infeas_rel",
    "tol_ktratio",
    "reduced_tol_gap_abs",
    "reduced_tol_gap_rel",
    "reduced_tol_feas",
    "reduced_tol_infeas_abs",
    "reduced_tol_infeas_rel",
    "reduced_tol_ktratio",
    "static_regularization_constant",
    "dynamic_regularization_eps",
    "dynamic_regularization_delta",
    "iterative_refinement_reltol",
    "iterative_refinement_abstol",
    "iterative_refinement_stop_ratio",
    "equilibrate_min_scaling",
    "equilibrate_max_scaling",
)
_FLAGS = (
    "verbose",
    "equilibrate_enable",
    "direct_kkt_solver",
    "static_regularization_enable",
    "dynamic_regularization_enable",
    "iterative_refinement_enable",
    "presolve_enable",
    "chordal_decomposition_enable",
    "chordal_decomposition_compact",
    "chordal_decomposition_complete_dual",
    "input_sparse_dropzeros",
    "pardiso_verbose",
)


def _import():
    try:
        import clarabel
    except ImportError as exc:  # pragma: no cover - clarabel is a dependency
        raise SolverNotInstalled(
            "the clarabel package is not installed (pip install clarabel)"
        ) from exc
    return clarabel


class ClarabelSolver(Solver):
    """Clarabel, called directly with the sparse conic data (the default)."""

    NAME = "clarabel"
    DISPLAY = "Clarabel"
    PACKAGE = "clarabel"
    SUPPORTED_CONES = frozenset({"zero", "nonneg", "soc", "psd"})
    SETTINGS = {
        "max_iter": count(1),
        "time_limit": real(allow_inf=True),
        "max_step_fraction": real(0.0, 1.0),
        "equilibrate_max_iter": count(0),
        "iterative_refinement_max_iter": count(0),
        "max_threads": count(0),
        "static_regularization_proportional": real(0.0, low_open=False),
        "linesearch_backtrack_step": real(0.0, 1.0, high_open=True),
        "min_switch_step_length": real(0.0, 1.0, high_open=True),
        "min_terminate_step_length": real(0.0, 1.0, high_open=True),
        # faer and qdldl are built into the wheel; mkl and panua are not.
        "direct_solve_method": choice("auto", "qdldl", "faer"),
        "chordal_decomposition_merge_method": choice("clique_graph", "parent_child", "none"),
        **{name: real() for name in _TOLERANCES},
        **{name: flag() for name in _FLAGS},
    }
    DEFAULTS = {"verbose": False}

    @classmethod
    def installed(cls) -> bool:
        try:
            _import()
        except SolverNotInstalled:
            return False
        return True

    def _run(self, conic: ConicProblem, settings: dict) -> RawResult:
        clarabel = _import()
        options = clarabel.DefaultSettings()
        for key, value in settings.items():
            setattr(options, key, value)
        n = conic.nvars
        A = sp.csc_matrix(conic.A)
        A.sort_indices()
        kinds = {
            "zero": clarabel.ZeroConeT,
            "nonneg": clarabel.NonnegativeConeT,
            "soc": clarabel.SecondOrderConeT,
            "psd": clarabel.PSDTriangleConeT,
        }
        try:
            solver = clarabel.DefaultSolver(
                sp.csc_matrix((n, n)),
                np.asarray(conic.q, float),
                A,
                np.asarray(conic.b, float),
                [kinds[kind](dim) for kind, dim in conic.cones],
                options,
            )
        except Exception as exc:
            # Settings the allow-list admits but Clarabel rejects together
            # come back here as a bare Exception.
            if str(exc).startswith("Bad settings"):
                raise ArgumentError(f"clarabel: {exc}") from exc
            raise
        return _result(solver.solve())


def _result(sol) -> RawResult:
    name = str(sol.status)
    status = STATUS_MAP.get(name, Status.SOLVER_ERROR)
    x = np.asarray(sol.x, dtype=float)
    info = {
        "iterations": int(sol.iterations),
        "solve_time": float(sol.solve_time),
        "r_prim": float(sol.r_prim),
        "r_dual": float(sol.r_dual),
        "obj_val": float(sol.obj_val),
        "obj_val_dual": float(sol.obj_val_dual),
    }
    # A point is kept for every stop but infeasibility (for diagnostics such
    # as facial reduction); only status "optimal" makes a solution usable.
    has_x = status not in (Status.INFEASIBLE, Status.INFEASIBLE_INACCURATE) and bool(
        np.all(np.isfinite(x))
    )
    return RawResult(status, name, x if has_x else None, info)


def solve_clarabel(problem: ConicProblem, **settings) -> RawResult:
    """Solve compiled conic data with Clarabel (``ClarabelSolver().solve``).

    Parameters
    ----------
    problem : ConicProblem
    **settings
        Settings on :attr:`ClarabelSolver.SETTINGS`; ``verbose=True`` prints
        the solver log.
    """
    return ClarabelSolver().solve(problem, settings)
