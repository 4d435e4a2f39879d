"""cvxpy export and the solvers sosccm reaches through cvxpy (SCS, MOSEK).

The export lets a user add their own constraints or pick another solver. It
is built from the same conic data the Clarabel path uses, row block by row
block, so both paths solve the same problem: a zero-cone block is
``A_k x = b_k``, a nonnegative block ``b_k - A_k x >= 0``, a second-order
cone block ``s = b_k - A_k x`` with ``||s[1:]||_2 <= s[0]`` and a PSD block
says that the slack ``s = b_k - A_k x``, Clarabel's scaled upper triangle
(off-diagonal entries times sqrt(2)), is the triangle of a positive
semidefinite matrix. Nothing is assumed about which variables a row holds:
a PSD row may mix Gram entries with, say, the margin variable of
``maximize_gram_margin`` on the diagonal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ...errors import SolverNotInstalled
from ..compile import ConicProblem
from ..svec import svec_weights, triangle_indices
from .base import Solver
from .result import RawResult, Status
from .settings import choice, count, flag, real

__all__ = ["CvxpyExport", "to_cvxpy", "cvxpy_cones", "CvxpySolver", "ScsSolver", "MosekSolver"]

_STATUS = {
    "optimal": Status.OPTIMAL,
    "optimal_inaccurate": Status.OPTIMAL_INACCURATE,
    "infeasible": Status.INFEASIBLE,
    "infeasible_inaccurate": Status.INFEASIBLE_INACCURATE,
    "unbounded": Status.UNBOUNDED,
    "unbounded_inaccurate": Status.UNBOUNDED_INACCURATE,
    "user_limit": Status.USER_LIMIT,
    "solver_error": Status.SOLVER_ERROR,
}

# cvxpy's constraint classes by the cone kind of ConicProblem they express.
_CONE_OF_CONSTRAINT = {
    "Zero": "zero",
    "NonNeg": "nonneg",
    "SOC": "soc",
    "PSD": "psd",
    "SvecPSD": "psd",
}


@dataclass
class CvxpyExport:
    """A compiled program in cvxpy.

    Attributes
    ----------
    problem : cvxpy.Problem
    x : cvxpy.Variable, shape (N,)
        All decision variables in the program's order (Gram entries included,
        and last the margin of ``maximize_gram_margin`` when it is the objective).
    constraints : list of cvxpy.Constraint
        The program's constraints; add yours and rebuild the problem with
        ``cvxpy.Problem(export.problem.objective, export.constraints + mine)``.
    """

    problem: object
    x: object
    constraints: list


def _import():
    try:
        import cvxpy
    except ImportError as exc:  # pragma: no cover - cvxpy is a dependency
        raise SolverNotInstalled("the cvxpy package is not installed (pip install cvxpy)") from exc
    return cvxpy


def _unpack_triangle(size: int) -> sp.csr_array:
    """``vec(X)`` (column-major) from the scaled triangle of a symmetric X.

    Entry ``k`` of the triangle, at ``(i, j)``, is ``w_k X_ij`` with ``w_k``
    1 on the diagonal and sqrt(2) off it; it lands at positions ``(i, j)``
    and ``(j, i)`` of X.
    """
    r, c = triangle_indices(size)
    k = np.arange(r.size)
    w = 1.0 / svec_weights(size)
    off = r != c
    rows = np.concatenate([c * size + r, (r * size + c)[off]])
    cols = np.concatenate([k, k[off]])
    vals = np.concatenate([w, w[off]])
    return sp.csr_array((vals, (rows, cols)), shape=(size * size, r.size))


def to_cvxpy(problem: ConicProblem) -> CvxpyExport:
    """Build a cvxpy problem equivalent to the conic data."""
    cp = _import()
    x = cp.Variable(problem.nvars, name="x")
    A = sp.csr_array(problem.A)
    constraints = []
    row = 0
    for kind, dim in problem.cones:
        rows = dim * (dim + 1) // 2 if kind == "psd" else dim
        A_k, b_k = A[row : row + rows], problem.b[row : row + rows]
        if kind == "zero":
            constraints.append(A_k @ x == b_k)
        elif kind == "nonneg":
            constraints.append(b_k - A_k @ x >= 0)
        elif kind == "soc":
            s = b_k - A_k @ x
            constraints.append(cp.SOC(s[0], s[1:]))
        else:
            unpack = _unpack_triangle(dim)
            vec = unpack @ b_k - sp.csr_array(unpack @ A_k) @ x
            # Symmetric by construction, so X >> 0 (which constrains the
            # symmetric part) constrains X itself.
            constraints.append(cp.reshape(vec, (dim, dim), order="F") >> 0)
        row += rows
    # q is the minimisation form; undo the sign so that ``problem.value`` is the
    # user's objective and the sense reads as the user wrote it.
    user = problem.objective_sign * (problem.q @ x) + problem.objective_offset
    objective = cp.Maximize(user) if problem.objective_sign < 0 else cp.Minimize(user)
    return CvxpyExport(cp.Problem(objective, constraints), x, constraints)


def cvxpy_cones(name: str) -> frozenset[str] | None:
    """Cone kinds cvxpy's interface to solver ``name`` supports (None: cvxpy has none).

    Read from the solver classes' ``SUPPORTED_CONSTRAINTS``; a QP-only solver
    (OSQP) supports equalities and inequalities only.
    """
    try:
        from cvxpy.reductions.solvers.defines import SOLVER_MAP_CONIC, SOLVER_MAP_QP
    except ImportError:  # pragma: no cover - cvxpy is a dependency
        return None
    key = name.upper()
    found = [m[key] for m in (SOLVER_MAP_CONIC, SOLVER_MAP_QP) if key in m]
    if not found:
        return None
    names = {c.__name__ for s in found for c in s.SUPPORTED_CONSTRAINTS}
    return frozenset(_CONE_OF_CONSTRAINT.get(n, n.lower()) for n in names)


class CvxpySolver(Solver):
    """A solver called through cvxpy on :func:`to_cvxpy`'s problem."""

    CVXPY_NAME: str

    @classmethod
    def installed(cls) -> bool:
        try:
            return cls.CVXPY_NAME in _import().installed_solvers()
        except SolverNotInstalled:  # pragma: no cover - cvxpy is a dependency
            return False

    def solver_options(self, settings: dict) -> dict:
        """Keyword arguments of ``Problem.solve`` for checked settings."""
        return dict(settings)

    def _run(self, conic: ConicProblem, settings: dict) -> RawResult:
        cp = _import()
        export = to_cvxpy(conic)
        try:
            export.problem.solve(solver=self.CVXPY_NAME, **self.solver_options(settings))
        except cp.error.SolverError as exc:
            return RawResult(Status.SOLVER_ERROR, "SolverError", None, {"message": str(exc)})
        status = _STATUS.get(export.problem.status, Status.SOLVER_ERROR)
        stats = export.problem.solver_stats
        info = {
            "iterations": getattr(stats, "num_iters", None),
            "solve_time": getattr(stats, "solve_time", None),
            "obj_val": export.problem.value,
        }
        value = export.x.value
        x = None if value is None else np.asarray(value, dtype=float)
        return RawResult(status, str(export.problem.status), x, info)


class ScsSolver(CvxpySolver):
    """SCS (first-order, always installed with cvxpy), through cvxpy."""

    NAME = "scs"
    DISPLAY = "SCS"
    PACKAGE = "scs"
    CVXPY_NAME = "SCS"
    SUPPORTED_CONES = frozenset({"zero", "nonneg", "soc", "psd"})
    SETTINGS = {
        "verbose": flag(),
        "max_iters": count(1),
        "time_limit_secs": real(),
        "eps": real(),
        "eps_abs": real(),
        "eps_rel": real(),
        "eps_infeas": real(),
        "alpha": real(0.0, 2.0, high_open=True),
        "scale": real(),
        "adaptive_scale": flag(),
        "normalize": flag(),
        "rho_x": real(),
        "acceleration_lookback": count(0),
        "acceleration_interval": count(1),
        "linear_solver": choice("auto", "qdldl", "cpu_indirect", "cpu_dense"),
    }
    FILE_SETTINGS = frozenset({"write_data_filename", "log_csv_filename"})
    # For SOS programs (measured on the examples, see docs/system-file.md):
    # SCS's own tolerance 1e-4 (cvxpy's 1e-5) leaves identity residuals the
    # verifier cannot absorb; 1e-6 is reached within the iteration limit,
    # tighter tolerances mostly are not. Anderson acceleration makes the
    # iterates of the min-condition phase diverge (van der Pol: objective
    # 2.6 -> 1.1, Gram eigenvalue -2.5), so it is off.
    DEFAULTS = {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iters": 50_000, "acceleration_lookback": 0}
    ITERATION_SETTING = "max_iters"


class MosekSolver(CvxpySolver):
    """MOSEK (optional, needs a licence), through cvxpy.

    ``max_iter``, ``time_limit`` and ``num_threads`` are sosccm's names for
    MOSEK's interior-point parameters; ``eps`` sets MOSEK's interior-point
    tolerances (cvxpy's keyword).
    """

    NAME = "mosek"
    DISPLAY = "MOSEK"
    PACKAGE = "mosek"
    CVXPY_NAME = "MOSEK"
    SUPPORTED_CONES = frozenset({"zero", "nonneg", "soc", "psd"})
    SETTINGS = {
        "verbose": flag(),
        "eps": real(),
        "max_iter": count(1),
        "time_limit": real(),
        "num_threads": count(0),
    }
    FILE_SETTINGS = frozenset({"save_file"})
    _PARAMS = {
        "max_iter": "MSK_IPAR_INTPNT_MAX_ITERATIONS",
        "time_limit": "MSK_DPAR_OPTIMIZER_MAX_TIME",
        "num_threads": "MSK_IPAR_NUM_THREADS",
    }

    def solver_options(self, settings: dict) -> dict:
        options = {k: v for k, v in settings.items() if k not in self._PARAMS}
        params = {self._PARAMS[k]: v for k, v in settings.items() if k in self._PARAMS}
        if params:
            options["mosek_params"] = params
        return options
