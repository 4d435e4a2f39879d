"""CCM tracking controllers: path integral along a geodesic or a line, and min-norm.

Given the reference ``(x_ref, u_ref)`` and the state ``x``, let ``gamma``
be a path from ``x_ref`` (``s = 0``) to ``x`` (``s = 1``), ``v = M(gamma)
gamma_s`` and ``E = int gamma_s' v ds`` its energy.

* ``mode="geodesic"`` (metrics with a ``rho``): ``gamma`` is the geodesic and

      u = u_ref - 1/2 int_0^1 rho(gamma) B(gamma)' M(gamma) gamma_s ds

  (Manchester & Slotine 2014, Section 4), by Clenshaw-Curtis quadrature.
* ``mode="line"``: the same integral along the straight line (the geodesic
  when ``W`` is constant; the cheap mode). It has its own quadrature
  (`line_nodes`): ``M = W^-1`` is rational in ``s`` along the line, so no
  node count is exact in general, but a few suffice for a low-degree
  ``W`` (see the parameter).
* ``mode="min_norm"`` (any metric with inputs): by the first variation of energy, for
  a geodesic

      dE/dt = 2 v(1)' (f(x) + B(x) u) - 2 v(0)' (f(x_ref) + B(x_ref) u_ref).

  This is affine in ``u``: ``dE/dt = r0 + a' k`` with ``k = u - u_ref``,
  ``a = 2 B(x)' v(1)`` and ``r0`` the value at ``k = 0``. The smallest
  correction with ``dE/dt <= -2 lambda E`` is

      k = 0                                  if r0 + 2 lambda E <= 0,
      k = -(r0 + 2 lambda E) a / |a|^2       otherwise,

  the closed form of the one-constraint QP of the robust-CCM literature
  (Singh et al., 2019). For a CCM, ``a = 0`` implies the constraint holds.
* ``mode="explicit"`` (modules whose certificate carries extension
  ``explicit``): the proved explicit law ``u = u_ref + k(x) - k(x_ref)``, no
  path at all (``K = dk/dx`` is curl-free by construction; the closed loop
  contracts at ``EXPLICIT_LAMBDA``, see docs/explicit_feedback.md).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import (
    as_vector,
    check_metric,
    module_verified,
    planned,
    supported_modes,
    unsupported_mode,
)
from ._linalg import all_finite, solve_trusted, spd_solve
from .chebyshev import clenshaw_curtis_weights, lobatto_nodes
from .geodesic import GeodesicError, GeodesicSolver

__all__ = ["CCMController", "ControlDiagnostics", "OutsideDomainWarning", "NO_FEEDBACK_REASON"]

_MODES = ("geodesic", "line", "min_norm", "explicit")

#: The reason of the last-resort fallback: no feedback at all, ``u = u_ref``.
NO_FEEDBACK_REASON = (
    "W is not positive definite on the straight line from x_ref to x "
    "(possible only outside the certified domain of a verified metric); "
    "no feedback: returned u = u_ref"
)
_FLOAT = np.dtype(float)
_ARRAY = np.ndarray


class OutsideDomainWarning(RuntimeWarning):
    """The path left the domain on which the metric is certified."""


@dataclass
class ControlDiagnostics:
    """What one call of :meth:`CCMController.control` did.

    Attributes
    ----------
    mode : str
        Controller mode (``"geodesic"``, ``"line"`` or ``"min_norm"``).
    path : str
        Path actually used: ``"geodesic"``, ``"line"``, ``"explicit"`` (the
        explicit law, no path; energy and rates are NaN) or ``"none"`` (the
        metric failed on the line too and ``u = u_ref`` was returned).
    energy : float
        Riemannian energy of that path (an upper bound on the geodesic
        energy; equal to it for a converged geodesic).
    energy_rate : float
        Predicted ``dE/dt`` under the returned input, by the first-variation
        formula at the path's endpoints. It is the rate of the geodesic
        energy when the path is a geodesic (converged, or the line for a
        constant metric) and an approximation otherwise. NaN when it is not
        known: no path was used (``path == "none"``), or the formula's terms
        overflow floating point (e.g. a reference input near 1e300); never
        ``-inf``, which would read as "contracting infinitely fast".
    required_rate : float
        ``-2 * rate * energy``, the bound a CCM guarantees (NaN, likewise,
        when it overflows or there is no path).
    iterations : int
        Geodesic-solver iterations.
    converged : bool
        Whether the geodesic solver met its tolerance (True for the line).
    solve_time : float
        Seconds spent in :meth:`CCMController.control`.
    in_domain : bool
        Whether every path node lies in ``metric.in_domain`` (for the line
        in a convex domain, box or ellipsoid: its two endpoints).
    fallback : bool
        Whether a fallback was used: the straight line instead of the
        geodesic (``path == "line"`` in mode "geodesic" or "min_norm"), or
        no feedback at all (``path == "none"``, ``u = u_ref``).
    fallback_reason : str or None
        Why, in words (None without a fallback).
    correction : ndarray, shape (m,)
        ``u - u_ref``.

    Notes
    -----
    The per-step flags a simulation counts are :attr:`in_domain`,
    :attr:`fallback` and :attr:`guaranteed` (both of: the path in the
    certified domain, and a feedback computed). Outside the domain the
    certificate says nothing: the energy need not decrease, and ``W`` need not
    even be positive definite there, which is when ``u = u_ref`` is returned.
    """

    mode: str
    path: str
    energy: float
    energy_rate: float
    required_rate: float
    iterations: int
    converged: bool
    solve_time: float
    in_domain: bool
    fallback: bool
    fallback_reason: str | None
    correction: np.ndarray = field(repr=False)

    @property
    def feedback(self) -> bool:
        """Whether a feedback was computed (False: ``u = u_ref`` was returned)."""
        return self.path != "none"

    @property
    def guaranteed(self) -> bool:
        """Whether the certificate covers this step: path in the domain and a feedback computed."""
        return self.in_domain and self.path != "none"


class CCMController:
    """Tracking controller from a control contraction metric.

    Parameters
    ----------
    metric : module or object
        Generated metric module (``docs/metric_module.md``).
    mode : {"geodesic", "line", "min_norm"}, optional
        Control law, see the module docstring. Default "geodesic"; a metric
        supports the modes in its ``CONTROLLER_MODES`` (B-perp metrics only
        "min_norm": no rho, and W may vary along the inputs outside
        ``Bperp' W Bperp``); another mode is a ValueError of one line.
    degree : int, optional
        Chebyshev degree of the geodesic. Default 5.
    nnodes : int, optional
        Quadrature nodes of the geodesic; default ``2 * degree + 1``.
    line_nodes : int, optional
        Clenshaw-Curtis nodes of the line mode (also of the line fallback
        of the other modes); default `nnodes`. Along the line ``W`` is a
        polynomial in ``s`` but ``M = W^-1`` is not, so the quadrature is not
        exact. On the synthesised 3-state example (degree-2 ``W``, condition
        number up to 100, 200 offsets up to 1.5) the worst relative input
        error against 41 nodes was about 2e-3 with 5 nodes, 4e-5 with 7,
        1e-6 with 9 and 3e-8 with 11, and the step time hardly changes with
        the count (it is dominated by per-call overhead: 7 nodes save about
        1 us of 46). An odd count keeps the midpoint among the nodes.
    max_iter : int, optional
        Geodesic iterations per control step. With ``max_iter=1`` (and
        `warm_start`) the path is carried from step to step and corrected
        once per step: the dynamic realisation of Wang & Manchester (2019).
        Default 20.
    tol : float, optional
        Geodesic stopping tolerance (relative predicted energy decrease).
        Default 1e-8.
    time_budget : float or None, optional
        Seconds allowed for the geodesic per step. Default None.
    warm_start : bool, optional
        Start each geodesic from the previous one. Default True.
    hessian : {"newton", "gauss_newton"}, optional
        Curvature model of the geodesic solver. Default "newton".
    rate : float, optional
        Rate ``lambda`` enforced by "min_norm" and used in
        `required_rate`; default ``metric.LAMBDA``.
    constant_B : bool or None, optional
        Whether ``B(x)`` is constant, so that it is evaluated once instead
        of at every node. None (default) decides by evaluating ``B`` at a
        few fixed pseudo-random points of the domain: exact equality there
        means constant for any polynomial (or analytic) ``B``, which covers
        generated modules; pass False for a hand-written ``B`` that is
        constant only piecewise.

    Attributes
    ----------
    metric : module or object
    mode : str
    nstates, ninputs : int
    rate : float
    geodesic : GeodesicSolver
        The solver.
    line_nodes : int
    constant_B : bool
    last_diagnostics : ControlDiagnostics or None
        Diagnostics of the last call of :meth:`control`.

    Examples
    --------
    >>> ctrl = CCMController(metric, mode="geodesic")  # doctest: +SKIP
    >>> u = ctrl.control(x, x_ref, u_ref)  # doctest: +SKIP
    >>> ctrl.last_diagnostics.energy  # doctest: +SKIP
    """

    def __init__(
        self,
        metric: Any,
        mode: str = "geodesic",
        *,
        degree: int = 5,
        nnodes: int | None = None,
        max_iter: int = 20,
        tol: float = 1e-8,
        time_budget: float | None = None,
        warm_start: bool = True,
        hessian: str = "newton",
        rate: float | None = None,
        line_nodes: int | None = None,
        constant_B: bool | None = None,
    ) -> None:
        self.nstates, self.ninputs = check_metric(metric)
        if mode not in _MODES:
            raise ValueError(f"mode must be one of {_MODES}, found {mode!r}")
        gain = getattr(metric, "INPUT_GAIN", None)
        self._gain = None if gain is None else np.asarray(gain, dtype=float)
        if mode not in supported_modes(metric):
            raise ValueError(unsupported_mode(metric, mode))
        self.metric = metric
        self.mode = mode
        default_rate = metric.EXPLICIT_LAMBDA if mode == "explicit" else metric.LAMBDA
        self.rate = float(default_rate if rate is None else rate)
        self._explicit_law = _explicit_law(metric, self.nstates, self.ninputs, mode)
        # The explicit step's domain test, fixed here: None (ask in_domain),
        # () (global) or the box's finite (lower, upper) pairs, which the
        # test of both states then doubles as their finiteness check.
        self._explicit_box = _explicit_box(_domain_test(metric))
        self.geodesic = GeodesicSolver(
            metric,
            degree,
            nnodes,
            max_iter=max_iter,
            tol=tol,
            time_budget=time_budget,
            warm_start=warm_start,
            hessian=hessian,
        )
        self.line_nodes = self.geodesic.nnodes if line_nodes is None else int(line_nodes)
        if self.line_nodes < 2:
            raise ValueError(f"line_nodes must be at least 2, found {self.line_nodes}")
        self._line_w = clenshaw_curtis_weights(self.line_nodes)
        s = lobatto_nodes(self.line_nodes)
        # The nodes and dx = x - x_ref as one product [1 - s, s; -1, 1] @
        # [x_ref; x] (exact at both ends and for dx); _ends is the reused
        # right-hand factor.
        self._line_basis = np.vstack([np.stack([1.0 - s, s], axis=1), [-1.0, 1.0]])
        self._ends = np.empty((2, self.nstates))
        self._weights = self.geodesic.weights
        detected, self._B0 = _is_constant_B(metric)
        self.constant_B = detected if constant_B is None else bool(constant_B)
        if self._B0.shape != (self.nstates, self.ninputs):
            raise ValueError(
                f"metric.B returned shape {self._B0.shape}, expected {(self.nstates, self.ninputs)}"
            )
        self._state_shape, self._input_shape = (self.nstates,), (self.ninputs,)
        self._domain = _domain_test(metric)
        self._pd_certified = _pd_certified(metric)
        self._line_w_half = 0.5 * self._line_w
        # Rows w and w rho / 2 (filled per step): one product with v gives
        # the energy's and the integral's node sums.
        self._line_sums = np.empty((2, self.line_nodes))
        self._line_sums[0] = self._line_w
        # The line's workspace: rows [points; dx; B'] (B' for a constant B),
        # so that the product that makes the points also writes dx next to
        # B', and one product of the node sums with [dx, B] gives both the
        # energy and the path integral.
        nodes = self.line_nodes
        work = np.zeros((nodes + 1 + self.ninputs, self.nstates))
        if self.constant_B:
            work[nodes + 1 :] = self._B0.T
        self._line_out, self._line_points, self._line_dx = (
            work[: nodes + 1],
            work[:nodes],
            work[nodes],
        )
        self._line_dx_B = work[nodes:].T
        self._weights_half = 0.5 * self._weights
        # W, rho and B at the line nodes from one call, when the module has
        # the fused function, planned for the node count when it can be
        # (both optional in docs/metric_module.md).
        fused = getattr(metric, "W_rho_B", None) if mode != "min_norm" else None
        self._fused = planned(metric, "W_rho_B", self.line_nodes) if callable(fused) else None
        self._warned_domain = False
        self._pending: dict[str, Any] | tuple | None = None
        self._diagnostics: ControlDiagnostics | None = None

    def reset(self) -> None:
        """Forget the warm-start path and the diagnostics."""
        self.geodesic.reset()
        self._pending = None
        self._diagnostics = None

    # -- public --------------------------------------------------------------

    def control(self, x: Any, x_ref: Any, u_ref: Any) -> np.ndarray:
        """Input that steers `x` towards the reference.

        Parameters
        ----------
        x : array_like, shape (n,)
            Current state.
        x_ref : array_like, shape (n,)
            Reference state ``x*(t)``.
        u_ref : array_like, shape (m,)
            Reference input ``u*(t)``.

        Returns
        -------
        u : ndarray, shape (m,)
            Always finite.

        Raises
        ------
        ValueError
            If an argument has the wrong shape or is not finite.

        Warns
        -----
        OutsideDomainWarning
            The first time (per controller) the path leaves the certified
            domain; every such step is flagged in `last_diagnostics`.
        """
        start = time.perf_counter()
        if self._explicit_law is not None:
            return self._explicit(x, x_ref, u_ref, start)
        x, x_ref, u_ref = self._arguments(x, x_ref, u_ref)
        straight_inside = None  # whether the segment is in the domain, once known
        if self.mode == "line":
            straight_inside = self._straight_inside(x, x_ref)
            u = self._line_control(x, x_ref, u_ref, straight_inside, start)
            if u is not None:
                return u

        path, reason, result, integral = "line", None, None, None
        if self.mode != "line":
            try:
                result = self.geodesic.solve_checked(x_ref, x, self.geodesic.max_iter)
                path = "geodesic"
            except GeodesicError as exc:
                reason = f"geodesic failed ({exc}); used the straight line"
        if result is not None:
            points, v, energy = result.points, result.metric_tangents, result.energy
            iterations, converged = result.iterations, result.converged
        else:
            if straight_inside is None:
                straight_inside = self._straight_inside(x, x_ref)
            points, v, energy, integral = self._line(x, x_ref, straight_inside)
            iterations, converged = 0, True
            if v is None:
                path, reason = "none", NO_FEEDBACK_REASON

        u = self._feedback(path, x, x_ref, u_ref, points, v, energy, integral)
        if path == "geodesic" and not all_finite(u):
            # Retry on the line before giving up on feedback.
            straight_inside = self._straight_inside(x, x_ref)
            points, v, energy, integral = self._line(x, x_ref, straight_inside)
            path, reason = "line", "non-finite control on the geodesic; used the line"
            iterations, converged = 0, True
            u = self._feedback(
                path if v is not None else "none", x, x_ref, u_ref, points, v, energy, integral
            )
        if v is None or not all_finite(u):
            u, path = u_ref, "none"
            reason = reason or "non-finite control; returned u_ref"
        if u is u_ref:
            u = u_ref.copy()  # every other u is a new array already

        straight = path != "geodesic"
        inside = self._check_domain(points, x, x_ref, straight, straight_inside)
        self._pending = {
            "x": x,
            "x_ref": x_ref,
            "u_ref": u_ref,
            "u": u,
            "path": path,
            "v": v,
            "energy": energy if path != "none" else np.nan,
            "iterations": iterations,
            "converged": converged,
            "in_domain": inside,
            "reason": reason,
            "solve_time": time.perf_counter() - start,
        }
        self._diagnostics = None
        return u

    @property
    def last_diagnostics(self) -> ControlDiagnostics | None:
        """Diagnostics of the last :meth:`control` call (None before the first)."""
        # Built on first access, so a control step that nobody inspects does
        # not pay for the extra f and B evaluations of the rate.
        if self._diagnostics is None and self._pending is not None:
            pending = self._pending
            if isinstance(pending, tuple):  # an explicit step (see _explicit)
                pending = _explicit_pending(pending)
            self._diagnostics = self._build_diagnostics(pending)
        return self._diagnostics

    # -- pieces --------------------------------------------------------------

    def _line_control(self, x, x_ref, u_ref, inside, start) -> np.ndarray | None:
        """The line mode's common case, with the fewest calls.

        For a module with the fused ``W_rho_B`` and a domain whose segment
        test is cheap. Returns None, without side effects, when the step
        needs the general path of :meth:`control` (another case, or a
        failure on the line).
        """
        if inside is None or self._fused is None:
            return None
        points, v, energy, integral = self._line(x, x_ref, inside)
        if v is None:
            return None
        u = self._path_integral("line", points, v, u_ref, integral)
        if not math.isfinite(sum(u.tolist())):
            return None
        if not inside:
            self._warn_outside()
        self._pending = {
            "x": x,
            "x_ref": x_ref,
            "u_ref": u_ref,
            "u": u,
            "path": "line",
            "v": v,
            "energy": energy,
            "iterations": 0,
            "converged": True,
            "in_domain": inside,
            "reason": None,
            "solve_time": time.perf_counter() - start,
        }
        self._diagnostics = None
        return u

    def _arguments(self, x, x_ref, u_ref) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Validated float copies (or views) of the arguments of :meth:`control`."""
        # The common case costs three conversions and one Python sum (a
        # control step has a budget of tens of microseconds); anything else
        # goes through as_vector for the error message.
        try:
            x, x_ref, u_ref = np.asarray(x), np.asarray(x_ref), np.asarray(u_ref)
            # Only float arrays take the fast path: a cast to float would drop
            # imaginary parts without a word (as_vector refuses them).
            if (
                x.dtype == x_ref.dtype == u_ref.dtype == _FLOAT
                and x.shape == x_ref.shape == self._state_shape
                and u_ref.shape == self._input_shape
                and math.isfinite(sum(x.tolist() + x_ref.tolist() + u_ref.tolist()))
            ):
                return x, x_ref, u_ref
        except (TypeError, ValueError):
            pass
        n, m = self.nstates, self.ninputs
        return as_vector(x, n, "x"), as_vector(x_ref, n, "x_ref"), as_vector(u_ref, m, "u_ref")

    def _line(self, x: np.ndarray, x_ref: np.ndarray, inside: bool | None = None):
        """Straight-line path, ``v = M gamma_s``, energy and path integral.

        Returns ``(points, v, energy, integral)``: ``v`` is None on failure;
        `integral` is ``1/2 sum_i w_i rho_i B_i' v_i`` when the fused
        ``W_rho_B`` evaluated ``rho`` and ``B`` with ``W``, else None.
        `points` is a view of the controller's workspace, overwritten by the
        next call. `inside` is the result of :meth:`_straight_inside` when
        known. On a segment inside the domain of a verified certificate,
        ``W`` is proved positive definite (``ALPHA1 I <= W``, condition
        number at most ``ALPHA2 / ALPHA1``), so the Cholesky test is skipped.
        """
        # Small-array numpy calls cost about 1 us each (a broadcast twice
        # that), so the points and dx come from one product into the
        # workspace, and products are written .dot (half the overhead of @).
        ends = self._ends
        ends[0] = x_ref
        ends[1] = x
        self._line_basis.dot(ends, out=self._line_out)
        points, dx = self._line_points, self._line_dx
        fused = self._fused is not None
        if fused:
            W, rho, B = self._fused(points)
        else:
            W = self.metric.W(points)
        if inside and self._pd_certified:
            v = solve_trusted(W, dx)
        else:
            v, ok = spd_solve(np.asarray(W, dtype=float), dx)
            if not ok:
                return points, None, np.nan, None
        integral = None
        if not fused:
            energy = float(self._line_w.dot(v.dot(dx)))
        else:
            sums = self._line_sums
            np.multiply(self._line_w_half, rho, out=sums[1])
            g = sums.dot(v)  # rows: sum w_i v_i and sum w_i rho_i v_i / 2
            if self.constant_B:
                h = g.dot(self._line_dx_B)
                energy, integral = float(h[0, 0]), h[1, 1:]
            else:
                energy = float(g[0].dot(dx))
                weighted = v * sums[1][:, None]
                integral = weighted.reshape(-1).dot(np.reshape(B, (-1, self.ninputs)))
        # With positive weights, a finite energy means a finite v.
        if not math.isfinite(energy):
            return points, None, np.nan, None
        return points, v, energy, integral

    def _path_integral(self, path, points, v, u_ref, integral=None) -> np.ndarray:
        """``u_ref - G 1/2 sum_i w_i rho_i B_i' v_i`` with the weights of the path's nodes.

        ``G`` is the identity, or the module's ``INPUT_GAIN = R^-1`` for a
        guaranteed-cost metric (``delta_u = -R^-1 B' M delta_x``: the path
        integral with ``rho = 2``, premultiplied by ``R^-1``). `integral` is
        the sum from :meth:`_line` when already evaluated.
        """
        if integral is None:
            half = self._weights_half if path == "geodesic" else self._line_w_half
            wrho = half * self.metric.rho(points)
            if self.constant_B:
                integral = wrho.dot(v).dot(self._B0)
            else:
                B = np.reshape(self.metric.B(points), (-1, self.ninputs))
                integral = (v * wrho[:, None]).reshape(-1).dot(B)
        return u_ref - (integral if self._gain is None else self._gain.dot(integral))

    def _explicit(self, x, x_ref, u_ref, start: float) -> np.ndarray:
        """``u_ref + k(x) - k(x_ref)``: the proved explicit law (no path, no solve).

        The lean step: float arrays of the right shapes (else the checks of
        :meth:`_arguments`) are read once into lists, which the law
        (``explicit_input``), the domain test and the finiteness test
        share. The box test of both states, true only for finite entries,
        is their finiteness test on the common path; a finite ``u`` implies a
        finite ``u_ref``. Any other outcome takes :meth:`_explicit_checked`,
        which raises for a non-finite argument and returns ``u = u_ref``
        (``path == "none"``) for a non-finite law. Same ``u`` and flags as
        the checked step, bit for bit (``tests/runtime/test_explicit_step.py``).
        """
        S, F = self._state_shape, _FLOAT
        if not (
            type(x) is _ARRAY
            and type(x_ref) is _ARRAY
            and type(u_ref) is _ARRAY
            and x.dtype is F
            and x_ref.dtype is F
            and u_ref.dtype is F
            and x.shape == S
            and x_ref.shape == S
            and u_ref.shape == self._input_shape
        ):
            return self._explicit_checked(x, x_ref, u_ref, start)
        xl, rl = x.tolist(), x_ref.tolist()
        box = self._explicit_box
        if box:
            inside = True
            for p, q, (a, b) in zip(xl, rl, box):  # noqa: B905 - lengths checked
                if not (a <= p <= b and a <= q <= b):
                    inside = False
                    break
            if not inside:
                return self._explicit_checked(x, x_ref, u_ref, start)
        elif not math.isfinite(sum(xl) + sum(rl)):
            return self._explicit_checked(x, x_ref, u_ref, start)
        elif box is None:
            inside = bool(np.all(self.metric.in_domain(np.stack([x_ref, x]))))
        else:
            inside = True
        values = self._explicit_law(xl, rl, u_ref.tolist())
        if not math.isfinite(sum(values)):
            return self._explicit_checked(x, x_ref, u_ref, start)
        if not inside:
            self._warn_outside()
        u = np.array(values)
        # A tuple: the dict of the diagnostics is made only when they are read.
        self._pending = (x, x_ref, u_ref, u, inside, None, time.perf_counter() - start)
        self._diagnostics = None
        return u

    def _explicit_checked(self, x, x_ref, u_ref, start: float) -> np.ndarray:
        """The explicit step with every check spelled out (the lean step's reference).

        The arguments as in :meth:`_arguments` (raises for a wrong shape or a
        non-finite entry), ``u = u_ref + (k(x) - k(x_ref))`` in floats, and
        the domain test of both states (the claim is about the closed loop's
        states). A non-finite law gives ``u = u_ref`` and ``path == "none"``:
        no feedback, so no guarantee, as in the other modes.
        """
        x, x_ref, u_ref = self._arguments(x, x_ref, u_ref)
        xl, rl = x.tolist(), x_ref.tolist()
        values = self._explicit_law(xl, rl, u_ref.tolist())
        reason = None
        if math.isfinite(sum(values)) or all(map(math.isfinite, values)):
            u = np.array(values)
        else:
            u, reason = u_ref.copy(), "non-finite explicit law; returned u_ref"
        box = self._explicit_box
        if box:
            inside = all(a <= p <= b and a <= q <= b for p, q, (a, b) in zip(xl, rl, box))  # noqa: B905
        elif box is None:
            inside = bool(np.all(self.metric.in_domain(np.stack([x_ref, x]))))
        else:
            inside = True
        if not inside:
            self._warn_outside(stacklevel=5)  # control -> _explicit -> here
        self._pending = (x, x_ref, u_ref, u, inside, reason, time.perf_counter() - start)
        self._diagnostics = None
        return u

    def _feedback(self, path, x, x_ref, u_ref, points, v, energy, integral=None) -> np.ndarray:
        if path == "none":
            return u_ref
        if self.mode == "min_norm":
            return self._min_norm(x, x_ref, u_ref, v, energy)
        return self._path_integral(path, points, v, u_ref, integral)

    def _endpoint_terms(self, x, x_ref, u_ref, v):
        """``r0 = dE/dt`` at ``u = u_ref`` and ``a`` with ``dE/dt = r0 + a' (u - u_ref)``."""
        # Two one-state calls: generated modules have a fast unbatched path.
        f = self.metric.f
        if self.constant_B:
            B_ref = B_x = self._B0
        else:
            B_ref = np.asarray(self.metric.B(x_ref), dtype=float)
            B_x = np.asarray(self.metric.B(x), dtype=float)
        xdot_ref = np.asarray(f(x_ref), dtype=float) + B_ref @ u_ref
        xdot = np.asarray(f(x), dtype=float) + B_x @ u_ref
        r0 = 2.0 * float(v[-1] @ xdot) - 2.0 * float(v[0] @ xdot_ref)
        a = 2.0 * (v[-1] @ B_x)
        return r0, a

    def _min_norm(self, x, x_ref, u_ref, v, energy) -> np.ndarray:
        r0, a = self._endpoint_terms(x, x_ref, u_ref, v)
        violation = r0 + 2.0 * self.rate * energy
        aa = float(a @ a)
        if violation <= 0.0 or aa <= 1e-300:
            return u_ref.copy()
        return u_ref - (violation / aa) * a

    def _straight_inside(self, x, x_ref) -> bool | None:
        """Whether the segment from `x_ref` to `x` is in the domain; None if not cheap."""
        kind, data = self._domain
        if kind == "global":
            return True
        if kind == "box":
            # A box is convex: the segment is inside iff its ends are.
            lo, hi = data
            for p, q, a, b in zip(x.tolist(), x_ref.tolist(), lo, hi):  # noqa: B905 - see _domain_test
                if not (a <= p <= b and a <= q <= b):
                    return False
            return True
        return None

    def _check_domain(self, points: np.ndarray, x, x_ref, straight: bool, straight_inside) -> bool:
        """Whether the path is in the domain (warns the first time it is not).

        `straight_inside` is :meth:`_straight_inside` of the endpoints.
        """
        kind, data = self._domain
        inside = straight_inside if straight else None  # None: not known yet
        if inside is not None:
            pass
        elif kind == "box":
            lo, hi = data
            inside = bool((points >= lo).all() and (points <= hi).all())
        else:
            if straight and kind == "ellipsoid":
                points = np.stack([x_ref, x])  # convex too
            inside = bool(np.all(self.metric.in_domain(points)))
        if not inside:
            self._warn_outside()
        return inside

    def _warn_outside(self, stacklevel: int = 4) -> None:
        """Warn, the first time only, that the path left the certified domain.

        `stacklevel` points the warning at the caller of :meth:`control`
        (4: from a method that :meth:`control` calls).
        """
        if self._warned_domain:
            return
        self._warned_domain = True
        warnings.warn(
            f"the path from x_ref to x leaves the certified domain (kind {self._domain[0]!r}); "
            "the CCM guarantees do not hold there. Further occurrences are only "
            "flagged in last_diagnostics.in_domain.",
            OutsideDomainWarning,
            stacklevel=stacklevel,
        )

    def _build_diagnostics(self, p: dict[str, Any]) -> ControlDiagnostics:
        energy = p["energy"]
        if p["path"] in ("none", "explicit"):
            rate = np.nan
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                r0, a = self._endpoint_terms(p["x"], p["x_ref"], p["u_ref"], p["v"])
                rate = r0 + float(a @ (p["u"] - p["u_ref"]))
        required = -2.0 * self.rate * energy
        return ControlDiagnostics(
            mode=self.mode,
            path=p["path"],
            energy=float(energy),
            energy_rate=_finite_or_nan(rate),
            required_rate=_finite_or_nan(required),
            iterations=int(p["iterations"]),
            converged=bool(p["converged"]),
            solve_time=float(p["solve_time"]),
            in_domain=bool(p["in_domain"]),
            fallback=p["reason"] is not None,
            fallback_reason=p["reason"],
            correction=p["u"] - p["u_ref"],
        )


def _finite_or_nan(value: float) -> float:
    """`value`, or NaN when it is infinite (an overflow, not a meaningful rate)."""
    value = float(value)
    return value if math.isfinite(value) else math.nan


def _pd_certified(metric: Any) -> bool:
    """Whether the module proves ``W`` well-conditioned SPD on its domain.

    True for a verified, intact module (``_checks.module_verified``) with
    ``0 < ALPHA1 I <= W <= ALPHA2 I`` and ``ALPHA2 / ALPHA1`` below 1e8, far
    from where the float evaluation of the certified polynomials could lose
    definiteness.
    """
    if not module_verified(metric):
        return False
    try:
        a1, a2 = float(metric.ALPHA1), float(metric.ALPHA2)
    except (AttributeError, TypeError, ValueError):
        return False
    return 0.0 < a1 and math.isfinite(a2) and a2 < 1e8 * a1


def _domain_test(metric: Any) -> tuple[str, Any]:
    """How :meth:`CCMController._check_domain` tests a path.

    ``("global", None)`` and ``("box", (lower, upper))`` are read off
    ``metric.DOMAIN`` and tested here without calling ``in_domain`` (a
    generated ``in_domain`` is the same comparison); any other kind, or a
    module without a usable ``DOMAIN``, is asked through ``in_domain``.
    """
    domain = getattr(metric, "DOMAIN", None)
    kind = domain.get("kind", "?") if isinstance(domain, dict) else "?"
    if kind == "global":
        return kind, None
    if kind == "box":
        try:
            lo = [float(b) for b in domain["lower"]]
            hi = [float(b) for b in domain["upper"]]
        except (KeyError, TypeError, ValueError):
            return "?", None
        if len(lo) == len(hi) == int(metric.NSTATES):
            return kind, (lo, hi)
        return "?", None
    return kind, None


def _is_constant_B(metric: Any) -> tuple[bool, np.ndarray | None]:
    """Whether ``metric.B`` takes one value at a few pseudo-random states.

    The states are fixed (seeded) and spread over the box domain, or drawn
    from a unit normal otherwise. A non-constant polynomial, or analytic
    function, takes equal values at such points with probability zero.
    """
    n = int(metric.NSTATES)
    rng = np.random.default_rng(7)
    kind, data = _domain_test(metric)
    if kind == "box":
        pts = rng.uniform(data[0], data[1], size=(4, n))
    else:
        pts = rng.normal(size=(4, n))
    values = [np.asarray(metric.B(p), dtype=float) for p in pts]
    first = values[0]
    constant = all(np.array_equal(first, other) for other in values[1:])
    return constant and all_finite(first), first


def _explicit_law(metric: Any, n: int, m: int, mode: str) -> Any:
    """``(xl, rl, ul) -> ul + (k(xl) - k(rl))`` on lists of floats, checked once; None if not explicit.

    The module's ``explicit_input`` (straight-line float code), else a
    wrapper of its ``k``. One evaluation at the origin must give ``m``
    floats, so the step need not check the law's shape or type.
    """
    if mode != "explicit":
        return None
    law = getattr(metric, "explicit_input", None)
    if not callable(law):
        k = metric.k

        def law(xl: list, rl: list, ul: list) -> list:
            diff = np.asarray(k(np.array(xl)), dtype=float) - np.asarray(k(np.array(rl)), float)
            return [a + b for a, b in zip(ul, diff.reshape(-1).tolist(), strict=True)]

    zero = [0.0] * n
    values = law(zero, zero, [0.0] * m)
    if len(values) != m or not all(isinstance(v, float) for v in values):
        raise ValueError(f"the module's explicit law must give {m} floats, found {values!r}")
    return law


def _explicit_box(test: tuple[str, Any]) -> tuple | None:
    """The explicit step's domain: ``()`` global, finite box ``(lower, upper)`` pairs, or None."""
    kind, data = test
    if kind == "global":
        return ()
    if kind == "box":
        pairs = tuple(zip(*data, strict=True))
        if all(math.isfinite(a) and math.isfinite(b) for a, b in pairs):
            return pairs
    return None


def _explicit_pending(step: tuple) -> dict[str, Any]:
    """The diagnostics' record of an explicit step from its tuple (see ``_explicit``)."""
    x, x_ref, u_ref, u, inside, reason, solve_time = step
    return {
        "x": x,
        "x_ref": x_ref,
        "u_ref": u_ref,
        "u": u,
        "path": "none" if reason is not None else "explicit",
        "v": None,
        "energy": np.nan,
        "iterations": 0,
        "converged": True,
        "in_domain": inside,
        "reason": reason,
        "solve_time": solve_time,
    }
