"""Pseudospectral geodesic solver for a Riemannian metric ``M(x) = W(x)^-1``.

The path ``gamma(s)``, ``s in [0, 1]``, from ``x_ref`` (``s = 0``) to ``x``
(``s = 1``) is a Chebyshev polynomial of degree ``D``,

    gamma(s) = x_ref + s (x - x_ref) + sum_k phi_k(s) c_k,

with basis functions ``phi_k`` that vanish at both ends (see
:mod:`.chebyshev`), so the endpoints are exact and only the interior
coefficients ``c_k in R^n`` are optimised. The energy

    E = int_0^1 gamma_s' M(gamma) gamma_s ds

is evaluated at ``N`` Chebyshev-Gauss-Lobatto nodes with Clenshaw-Curtis
weights. With ``v = M gamma_s`` (one batched solve with ``W``) and
``dM/dx_k = -M dW/dx_k M`` its gradient is

    dE/dc_k = sum_i w_i [2 phi_k'(s_i) v_i - phi_k(s_i) (v_i' dW/dx (gamma_i) v_i)],

and the step is a Newton step (see :meth:`GeodesicSolver._newton_hessian`),
globalised by an Armijo backtracking line search. Trial paths on which ``W`` is not positive
definite are rejected by the line search.

The curvature model is the expensive part (its second-derivative term needs
``n`` extra ``dW_dx`` evaluations per node), and in closed loop consecutive
calls solve nearly the same problem. So the inverse model is kept and
reused, across iterations and calls, as long as it keeps working: it is
rebuilt at the current path when it predicts a decrease above
``_CHORD_RADIUS`` times the energy (far from the geodesic, where chord
steps converge poorly), when its step fails the full-step Armijo test,
when it reduces the predicted decrease by less than a factor
``1 / _SLOW_DECREASE`` per iteration, or after ``_MAX_MODEL_AGE`` calls (a
chord method with a restart rule; ``reuse_hessian=False`` rebuilds it on
every iteration). The last iteration a budget allows always uses a fresh
model: no stopping test follows it to vouch for a chord step, which is
less accurate than a Newton step (with ``max_iter=1``, the dynamic
realisation, every step is a Newton step).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import as_vector, check_metric, planned
from ._linalg import all_finite, spd_check, spd_inverse, spd_solve
from .chebyshev import clenshaw_curtis_weights, interior_basis, lobatto_nodes

__all__ = ["GeodesicError", "GeodesicResult", "GeodesicSolver"]

_ARMIJO = 1e-4
_MAX_BACKTRACK = 30
# Reuse rules of the curvature model (see the module docstring): rebuild it
# when an iteration reduces the predicted decrease by less than this factor,
# and after this many calls.
_SLOW_DECREASE = 0.1
_MAX_MODEL_AGE = 3
# A kept model is used only while it predicts a decrease below this
# fraction of the energy (near the geodesic).
_CHORD_RADIUS = 1e-3


class GeodesicError(RuntimeError):
    """The metric could not be evaluated on the initial path.

    Raised when ``W`` is not positive definite or not finite at a node of
    the starting path, or when ``dW_dx`` returns non-finite values.
    """


@dataclass
class GeodesicResult:
    """Path returned by :meth:`GeodesicSolver.solve`.

    Attributes
    ----------
    points : ndarray, shape (N, n)
        ``gamma`` at the nodes; ``points[0] = x_ref``, ``points[-1] = x``.
    tangents : ndarray, shape (N, n)
        ``gamma_s`` at the nodes.
    metric_tangents : ndarray, shape (N, n)
        ``M(gamma) gamma_s`` at the nodes (the covector the controllers use).
    energy : float
        Riemannian energy of the path (quadrature).
    line_energy : float
        Energy of the straight line between the same endpoints when it was
        evaluated (no usable warm start); NaN otherwise.
    iterations : int
        Newton iterations taken.
    converged : bool
        Whether the stopping test was met (rather than a budget).
    status : str
        ``"converged"``, ``"max_iter"``, ``"time_budget"`` or ``"no_descent"``.
    solve_time : float
        Wall-clock seconds spent in :meth:`GeodesicSolver.solve`.
    coefficients : ndarray, shape (D - 1, n)
        Interior coefficients (zero for the straight line).
    model_builds : int
        Curvature models built in this call (0 when the kept one served).
    """

    points: np.ndarray
    tangents: np.ndarray
    metric_tangents: np.ndarray
    energy: float
    line_energy: float
    iterations: int
    converged: bool
    status: str
    solve_time: float
    coefficients: np.ndarray
    model_builds: int = 0


@dataclass
class _Eval:
    """Path quantities at the nodes for one coefficient set."""

    coef: np.ndarray
    points: np.ndarray
    tangents: np.ndarray
    W: np.ndarray
    v: np.ndarray
    energy: float
    dW: np.ndarray | None = None


class GeodesicSolver:
    """Minimum-energy path between two states under ``M(x) = W(x)^-1``.

    Parameters
    ----------
    metric : module or object
        Generated metric module (interface in ``docs/metric_module.md``);
        only ``W`` and ``dW_dx`` are used, through the fused
        ``W_and_dW_dx`` when the module has it.
    degree : int, optional
        Polynomial degree ``D`` of the path. Default 5.
    nnodes : int, optional
        Number of quadrature nodes ``N``; default ``2 * degree + 1``.
    max_iter : int, optional
        Newton iterations per :meth:`solve`. ``max_iter=1`` with
        ``warm_start=True`` gives the dynamic realisation (a path carried
        from call to call and corrected once per call). Default 20.
    tol : float, optional
        Stop when the decrease ``g' H^-1 g / 2`` predicted by the curvature
        model ``H`` is below ``tol * E``. Default 1e-8.
    time_budget : float or None, optional
        Seconds per :meth:`solve`; checked after each iteration, the best
        path so far is returned on exhaustion. Default None (no limit).
    warm_start : bool, optional
        Start from the previous call's interior coefficients, i.e. the
        previous path shifted to the new endpoints (the straight line on the
        first call, after :meth:`reset`, or if W fails on the shifted path).
        Default True.
    hessian : {"newton", "gauss_newton"}, optional
        Curvature model of the step (see :meth:`_newton_hessian`). Newton adds
        the second-derivative term of ``W`` by differencing ``dW_dx``
        (``n`` extra points per node, quadratic convergence); Gauss-Newton
        skips it (cheaper iterations, linear convergence). Default "newton".
    reuse_hessian : bool, optional
        Keep the inverse curvature model across iterations and calls while
        it works (see the module docstring). Default True.

    Attributes
    ----------
    s : ndarray, shape (N,)
        Nodes in ``[0, 1]``.
    weights : ndarray, shape (N,)
        Clenshaw-Curtis weights.
    nstates : int
        ``n``.
    """

    def __init__(
        self,
        metric: Any,
        degree: int = 5,
        nnodes: int | None = None,
        *,
        max_iter: int = 20,
        tol: float = 1e-8,
        time_budget: float | None = None,
        warm_start: bool = True,
        hessian: str = "newton",
        reuse_hessian: bool = True,
    ) -> None:
        self.nstates, _ = check_metric(metric, require_inputs=False)  # W alone: no inputs needed
        degree = int(degree)
        if degree < 1:
            raise ValueError(f"degree must be at least 1, found {degree}")
        nnodes = 2 * degree + 1 if nnodes is None else int(nnodes)
        if nnodes < degree + 1:
            raise ValueError(f"nnodes must be at least degree + 1 = {degree + 1}, found {nnodes}")
        if hessian not in ("newton", "gauss_newton"):
            raise ValueError(f"hessian must be 'newton' or 'gauss_newton', found {hessian!r}")
        if int(max_iter) < 0:
            raise ValueError(f"max_iter must be non-negative, found {max_iter}")
        if time_budget is not None and not time_budget > 0:
            raise ValueError(f"time_budget must be positive or None, found {time_budget}")
        self.metric = metric
        self.degree = degree
        self.nnodes = nnodes
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.time_budget = time_budget
        self.warm_start = bool(warm_start)
        self.hessian = hessian
        self.reuse_hessian = bool(reuse_hessian)
        # Planned evaluations (docs/metric_module.md) at the node count, and
        # of dW_dx at the shifted nodes of the Newton Hessian.
        fused = getattr(metric, "W_and_dW_dx", None)
        self._fused = planned(metric, "W_and_dW_dx", nnodes) if callable(fused) else None
        self._dW_shifted = planned(metric, "dW_dx", nnodes * self.nstates)
        self.s = lobatto_nodes(nnodes)
        self.weights = clenshaw_curtis_weights(nnodes)
        self._phi, self._dphi = interior_basis(degree, self.s)
        self._nbasis = degree - 1
        self._w2 = 2.0 * self.weights
        self._eye = np.eye(self.nstates)
        self._diag = np.diag_indices(self._nbasis * self.nstates)
        self._dphi_eye = self._dphi[:, None, :, None] * self._eye[None, :, None, :]
        self._phi_w_outer = (
            self._phi[:, :, None] * self._phi[:, None, :] * self.weights[:, None, None]
        )
        self._s_col = self.s[:, None]
        self._previous: np.ndarray | None = None
        self._model: np.ndarray | None = None  # inverse curvature model
        self._model_age = 0

    def reset(self) -> None:
        """Forget the warm-start path and the curvature model."""
        self._previous = None
        self._model = None

    # -- path and energy ---------------------------------------------------

    def path(
        self, coefficients: np.ndarray, x_ref: np.ndarray, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Path points and tangents at the nodes.

        Parameters
        ----------
        coefficients : ndarray, shape (D - 1, n)
            Interior coefficients.
        x_ref, x : ndarray, shape (n,)
            Endpoints at ``s = 0`` and ``s = 1``.

        Returns
        -------
        points, tangents : ndarray, shape (N, n)
        """
        dx = x - x_ref
        points = x_ref + self._s_col * dx + self._phi @ coefficients
        tangents = dx + self._dphi @ coefficients
        return points, tangents

    def _evaluate(self, coef: np.ndarray, x_ref: np.ndarray, x: np.ndarray) -> _Eval | None:
        """Energy and ``v = M gamma_s``; None if ``W`` is not PD and finite on the path."""
        points, tangents = self.path(coef, x_ref, x)
        dW = None
        if self._fused is None:
            W = np.asarray(self.metric.W(points), dtype=float)
        else:
            # With the shared monomials dW costs little more than W alone,
            # and an accepted trial path needs it for the next gradient.
            # Copies: a plan's outputs are overwritten by its next call, and
            # this evaluation may outlive the trials of a line search.
            W, dW = self._fused(points)
            W, dW = np.array(W, dtype=float), np.array(dW, dtype=float)
        v, ok = spd_solve(W, tangents)
        if not ok:
            return None
        energy = float(self.weights @ (tangents * v).sum(axis=1))
        if not np.isfinite(energy):
            return None
        return _Eval(coef, points, tangents, W, v, energy, dW)

    def energy(self, coefficients: np.ndarray, x_ref: np.ndarray, x: np.ndarray) -> float:
        """Energy of the path with the given interior coefficients.

        Returns ``inf`` when ``W`` is not positive definite on the path.
        """
        ev = self._evaluate(np.asarray(coefficients, dtype=float), x_ref, x)
        return np.inf if ev is None else ev.energy

    def _gradient(self, ev: _Eval) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gradient, ``Y[i, :, k] = dW/dx_k(gamma_i) v_i`` and ``v_i' dW/dx_k v_i``."""
        dW = ev.dW if ev.dW is not None else self.metric.dW_dx(ev.points)
        dW = np.asarray(dW, dtype=float)  # (N, k, a, b)
        v = ev.v
        Y = (dW @ v[:, None, :, None])[..., 0].transpose(0, 2, 1)  # (N, a, k)
        # v' dW/dx_k v = -gamma_s' dM/dx_k gamma_s
        quad = (v[:, None, :] @ Y)[:, 0, :]
        grad = self._dphi.T @ (self._w2[:, None] * v)
        grad -= self._phi.T @ (self.weights[:, None] * quad)
        if not (all_finite(Y) and all_finite(grad)):
            raise GeodesicError("dW_dx returned non-finite values on the path")
        return grad, Y, quad

    def energy_gradient(
        self, coefficients: np.ndarray, x_ref: np.ndarray, x: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """Energy and its analytic gradient with respect to the coefficients.

        Parameters
        ----------
        coefficients : ndarray, shape (D - 1, n)
        x_ref, x : ndarray, shape (n,)

        Returns
        -------
        energy : float
        gradient : ndarray, shape (D - 1, n)

        Raises
        ------
        GeodesicError
            If ``W`` is not positive definite on the path or ``dW_dx`` is not
            finite.
        """
        ev = self._evaluate(np.asarray(coefficients, dtype=float), x_ref, x)
        if ev is None:
            raise GeodesicError("W is not finite and positive definite on the path")
        return ev.energy, self._gradient(ev)[0]

    def _gauss_newton(self, ev: _Eval, Y: np.ndarray) -> np.ndarray:
        """Gauss-Newton Hessian ``sum_i w_i K_i' 2 M_i K_i`` (see :meth:`_newton_hessian`)."""
        # M itself (not just M v) is needed for the Hessian model, so one
        # batched inverse of the already-checked PD matrices is taken here.
        M = spd_inverse(ev.W)
        N, n, p = self.nnodes, self.nstates, self._nbasis * self.nstates
        # K[q, a, (k, b)]: change of gamma_s - Y gamma at node q per coefficient c_kb.
        K = self._dphi_eye - self._phi[:, None, :, None] * Y[:, :, None, :]
        K = K.reshape(N, n, p)
        MK = (M @ K) * self._w2[:, None, None]
        hess = K.reshape(N * n, p).T @ MK.reshape(N * n, p)
        # Tiny ridge: the model can be singular along directions the
        # quadrature does not see.
        hess[self._diag] += 1e-13 * (np.trace(hess) / p + 1e-300)
        return hess

    def _newton_hessian(
        self, ev: _Eval, hess_gn: np.ndarray, quad: np.ndarray
    ) -> np.ndarray | None:
        """Newton Hessian on the interior coefficients, or None.

        Per node, the energy density ``e = gamma_s' M(gamma) gamma_s`` has
        the Hessian, in ``(delta gamma_s, delta gamma)``,

            2 [I, -Y]' M [I, -Y]  -  [[0, 0], [0, S]],  S_kl = v' d2W/dx_k dx_l v,

        with ``Y[:, k] = dW/dx_k v``. The first part (Gauss-Newton) is
        positive semidefinite and exact for a constant metric, but alone it
        converges only linearly on curved metrics, so ``S`` is added, by
        forward differences of the analytic ``dW_dx`` (the module has no
        second derivatives). Returns None where the full model is not
        positive definite (the caller then uses the Gauss-Newton model).
        """
        N, n, nb = self.nnodes, self.nstates, self._nbasis
        h = 1e-7 * (1.0 + np.abs(ev.points).max())
        shifted = (ev.points[:, None, :] + h * self._eye).reshape(N * n, n)
        dW_shift = np.asarray(self._dW_shifted(shifted), dtype=float).reshape(N, n * n, n, n)
        vv = (ev.v[:, :, None] * ev.v[:, None, :]).reshape(N, 1, n * n)
        quad_shift = (vv @ dW_shift.reshape(N, n * n, n * n).transpose(0, 2, 1)).reshape(N, n, n)
        S = (quad_shift - quad[:, None, :]) / h
        # S[q, i, j]: row i of the shift direction, column j of dW/dx_j.
        S = 0.5 * (S + S.transpose(0, 2, 1))
        curv = (self._phi_w_outer.reshape(N, nb * nb).T @ S.reshape(N, n * n)).reshape(nb, nb, n, n)
        hess = hess_gn - curv.transpose(0, 2, 1, 3).reshape(nb * n, nb * n)
        # Away from the geodesic the full model can be indefinite; its step
        # would then be poor even when it happens to point downhill.
        if not spd_check(hess[None]):
            return None
        return hess

    def _build_model(self, ev: _Eval, Y: np.ndarray, quad: np.ndarray) -> np.ndarray | None:
        """Inverse curvature model at `ev` (Newton, else Gauss-Newton); None if singular."""
        hess = self._gauss_newton(ev, Y)
        if self.hessian == "newton":
            newton = self._newton_hessian(ev, hess, quad)
            if newton is not None:
                hess = newton
        inverse = spd_inverse(hess)
        if not all_finite(inverse):
            return None
        return 0.5 * (inverse + inverse.T)

    def _line_search(
        self, current: _Eval, step: np.ndarray, slope: float, x_ref, x, tries: int
    ) -> _Eval | None:
        """Armijo backtracking from the full step; None after `tries` halvings."""
        alpha = 1.0
        for _ in range(tries):
            trial = self._evaluate(current.coef + alpha * step, x_ref, x)
            if trial is not None and trial.energy <= current.energy + _ARMIJO * alpha * slope:
                return trial
            alpha *= 0.5
        return None

    # -- solve ---------------------------------------------------------------

    def solve(self, x_ref: Any, x: Any, max_iter: int | None = None) -> GeodesicResult:
        """Find the minimum-energy path from `x_ref` to `x`.

        Parameters
        ----------
        x_ref : array_like, shape (n,)
            Start of the path (the reference state), ``s = 0``.
        x : array_like, shape (n,)
            End of the path (the actual state), ``s = 1``.
        max_iter : int, optional
            Overrides the iteration budget for this call.

        Returns
        -------
        GeodesicResult
            The best path found; on a budget exhaustion this is the best path
            so far and ``converged`` is False.

        Raises
        ------
        ValueError
            If an endpoint has the wrong shape or is not finite.
        GeodesicError
            If neither the warm start nor the straight line is a valid path
            (``W`` singular, indefinite or non-finite on it), or ``dW_dx``
            is not finite.
        """
        x_ref = as_vector(x_ref, self.nstates, "x_ref")
        x = as_vector(x, self.nstates, "x")
        return self.solve_checked(x_ref, x, self.max_iter if max_iter is None else int(max_iter))

    def solve_checked(self, x_ref: np.ndarray, x: np.ndarray, budget: int) -> GeodesicResult:
        """:meth:`solve` for endpoints already validated by ``as_vector`` (the controller's path).

        Skips the argument checks, which cost a few microseconds per step.
        """
        start = time.perf_counter()
        n = self.nstates

        current = None
        if self.warm_start and self._previous is not None and self._nbasis > 0:
            # The previous path shifted to the new endpoints: keeping the
            # interior coefficients moves the line part with the endpoints.
            current = self._evaluate(self._previous, x_ref, x)
        line_energy = np.nan
        if current is None:
            current = self._evaluate(np.zeros((self._nbasis, n)), x_ref, x)
            if current is None:
                raise GeodesicError("W is not finite and positive definite on the straight line")
            line_energy = current.energy

        status = "max_iter"
        iterations = builds = 0
        if self._nbasis == 0 or current.energy == 0.0:
            status = "converged"
        model = self._model if self.reuse_hessian else None
        self._model_age += 1
        if self._model_age > _MAX_MODEL_AGE:
            model = None
        fresh = False  # whether `model` was built at `current`
        last_decrease = np.inf  # predicted decrease at the previous iterate
        while status == "max_iter" and iterations < budget:
            grad, Y, quad = self._gradient(current)
            g_vec = grad.reshape(-1)
            step = None
            if not fresh and iterations == budget - 1:
                # The last iteration the budget allows is a fresh Newton
                # step: no stopping test follows to vouch for a chord step,
                # which is less accurate (this is every step of the
                # dynamic realisation, max_iter=1).
                model = None
            if model is not None:
                step = -(model @ g_vec)
                slope = float(step @ g_vec)
                # Rebuild it here when the path is far from the geodesic
                # (chord steps only converge close to it), or when it
                # barely reduced the predicted decrease (it no longer fits).
                decrease = -0.5 * slope
                if not (
                    0.0 < decrease <= _CHORD_RADIUS * current.energy
                    and decrease <= _SLOW_DECREASE * last_decrease
                ):
                    step = None
            if step is None:
                model = self._build_model(current, Y, quad)
                fresh, builds = True, builds + 1
                if model is None:
                    status = "no_descent"
                    break
                step = -(model @ g_vec)
                slope = float(step @ g_vec)
            # Stopping test on the decrease the model predicts, -g' step / 2.
            if -0.5 * slope <= self.tol * current.energy:
                status = "converged"
                break
            if not slope < 0.0:
                status = "no_descent"
                break
            iterations += 1
            step = step.reshape(self._nbasis, n)
            # A kept model gets the full step only; a fresh one backtracks.
            accepted = self._line_search(
                current, step, slope, x_ref, x, 1 if not fresh else _MAX_BACKTRACK
            )
            if accepted is None and not fresh:
                # The kept model's full step failed: rebuild here, then search.
                model = self._build_model(current, Y, quad)
                fresh, builds = True, builds + 1
                if model is not None:
                    step = -(model @ g_vec)
                    slope = float(step @ g_vec)
                    if -0.5 * slope <= self.tol * current.energy:
                        iterations -= 1
                        status = "converged"
                        break
                    if slope < 0.0:
                        step = step.reshape(self._nbasis, n)
                        accepted = self._line_search(current, step, slope, x_ref, x, _MAX_BACKTRACK)
            if accepted is None:
                status = "no_descent"
                break
            current, fresh, last_decrease = accepted, False, -0.5 * slope
            if not self.reuse_hessian:
                model = None
            if self.time_budget is not None and time.perf_counter() - start > self.time_budget:
                status = "time_budget"
                break

        if builds:
            self._model_age = 0
        self._model = model if self.reuse_hessian else None
        self._previous = current.coef.copy()
        return GeodesicResult(
            points=current.points,
            tangents=current.tangents,
            metric_tangents=current.v,
            energy=current.energy,
            line_energy=line_energy,
            iterations=iterations,
            converged=status == "converged",
            status=status,
            solve_time=time.perf_counter() - start,
            coefficients=current.coef,
            model_builds=builds,
        )
