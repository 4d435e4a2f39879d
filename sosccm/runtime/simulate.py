"""Closed-loop simulation of a CCM tracking controller.

The plant is ``x' = f(x) + B(x) u`` (+ ``Bw(x) w(t)``) from the metric
module, or any ``dynamics(t, x, u)``. The control is sampled on the time
grid and held between samples (zero-order hold), as on a real controller;
between samples the plant is integrated by fixed-step RK4 (default) or by
``scipy.integrate.solve_ivp`` (imported only when asked for).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import as_vector, check_metric

__all__ = ["Reference", "TrackingResult", "generate_reference", "simulate_tracking"]

Dynamics = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Reference:
    """Reference trajectory ``(x*(t), u*(t))`` sampled on a time grid.

    Between samples the state is interpolated linearly and the input is
    held (the input of :func:`generate_reference` is piecewise constant).

    Parameters
    ----------
    timepts : ndarray, shape (T,)
        Increasing sample times.
    states : ndarray, shape (T, n)
        ``x*`` at `timepts`.
    inputs : ndarray, shape (T, m)
        ``u*`` at `timepts` (held until the next sample).
    """

    timepts: np.ndarray
    states: np.ndarray
    inputs: np.ndarray

    def __post_init__(self) -> None:
        self.timepts = np.asarray(self.timepts, dtype=float)
        self.states = np.asarray(self.states, dtype=float)
        self.inputs = np.asarray(self.inputs, dtype=float)
        T = self.timepts.shape[0]
        if self.timepts.ndim != 1 or T < 1:
            raise ValueError(f"timepts must have shape (T,), found {self.timepts.shape}")
        if self.states.ndim != 2 or self.states.shape[0] != T:
            raise ValueError(f"states must have shape ({T}, n), found {self.states.shape}")
        if self.inputs.ndim != 2 or self.inputs.shape[0] != T:
            raise ValueError(f"inputs must have shape ({T}, m), found {self.inputs.shape}")

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(x*(t), u*(t))``."""
        tp = self.timepts
        k = int(np.clip(np.searchsorted(tp, t, side="right") - 1, 0, tp.size - 1))
        if k + 1 < tp.size and t > tp[k]:
            theta = (t - tp[k]) / (tp[k + 1] - tp[k])
            x = (1.0 - theta) * self.states[k] + theta * self.states[k + 1]
        else:
            x = self.states[k]
        return x, self.inputs[k]


@dataclass
class TrackingResult:
    """Closed-loop response returned by :func:`simulate_tracking`.

    Arrays are time-major (``[k]`` is time ``timepts[k]``), like the batch
    axis of the metric module.

    Attributes
    ----------
    timepts : ndarray, shape (T,)
    states : ndarray, shape (T, n)
    inputs : ndarray, shape (T, m)
        Input computed at ``timepts[k]`` and held until ``timepts[k + 1]``.
    reference : Reference
        ``x*`` and ``u*`` at `timepts`.
    energies : ndarray, shape (T,)
        Energy of the controller's path at each sample (the geodesic energy
        for a converged geodesic).
    energy_rates : ndarray, shape (T,)
        Predicted ``dE/dt`` at each sample.
    diagnostics : list
        The controller's ``last_diagnostics`` at each sample (None for a
        controller without diagnostics).
    """

    timepts: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    reference: Reference
    energies: np.ndarray
    energy_rates: np.ndarray
    diagnostics: list = field(repr=False)

    @property
    def tracking_error(self) -> np.ndarray:
        """Euclidean error ``|x(t) - x*(t)|``, shape (T,)."""
        return np.linalg.norm(self.states - self.reference.states, axis=1)

    @property
    def fallback_count(self) -> int:
        """Number of samples at which the controller used a fallback."""
        return int(self.fallbacks.sum())

    @property
    def fallbacks(self) -> np.ndarray:
        """Per sample, whether the controller used a fallback, shape (T,) of bool."""
        return np.array([bool(getattr(d, "fallback", False)) for d in self.diagnostics], bool)

    @property
    def in_domain(self) -> np.ndarray:
        """Per sample, whether the controller's path was in the certified domain, shape (T,).

        True at samples without diagnostics (a controller that reports none).
        """
        return np.array([bool(getattr(d, "in_domain", True)) for d in self.diagnostics], bool)

    @property
    def outside_domain_count(self) -> int:
        """Number of samples at which the controller's path left the certified domain."""
        return int((~self.in_domain).sum())

    @property
    def guaranteed(self) -> np.ndarray:
        """Per sample, whether the certificate covers the step, shape (T,) of bool.

        ``in_domain`` and a feedback computed (``ControlDiagnostics.guaranteed``);
        where it is False the certified decay of the energy does not apply.
        """
        return np.array([bool(getattr(d, "guaranteed", True)) for d in self.diagnostics], bool)

    def fallback_reasons(self) -> dict[str, int]:
        """How often each fallback reason occurred, most frequent first."""
        counts: dict[str, int] = {}
        for d in self.diagnostics:
            reason = getattr(d, "fallback_reason", None)
            if reason is not None:
                counts[reason] = counts.get(reason, 0) + 1
        return dict(sorted(counts.items(), key=lambda item: -item[1]))

    def to_time_response(
        self,
        state_labels: Any = None,
        input_labels: Any = None,
        sysname: str | None = None,
    ) -> Any:
        """The closed-loop response as a python-control ``TimeResponseData``.

        The output is the full state (``y = x``, the CCM setting) and the
        input is the applied ``u``; the reference stays in
        :attr:`reference`. python-control (the optional extra
        ``sosccm[control]``) is imported here only, so the runtime still
        imports with numpy alone.

        Parameters
        ----------
        state_labels, input_labels : sequence of str, optional
            Signal names, e.g. ``metric.STATE_NAMES`` and
            ``metric.INPUT_NAMES``; default ``x[i]``, ``u[i]`` (python-control's
            own defaults). The outputs carry the state labels.
        sysname : str, optional
            Name of the system, shown in python-control's plot titles.

        Returns
        -------
        control.TimeResponseData
            ``.time``, ``.outputs`` and ``.states`` (the states, shape (n,
            T)), ``.inputs`` (shape (m, T)); ``plot()`` draws them.

        Raises
        ------
        ImportError
            If python-control is not installed.
        """
        try:
            import control  # optional extra, imported only here
        except ImportError:
            raise ImportError(
                "TrackingResult.to_time_response needs python-control: "
                "pip install 'sosccm[control]'"
            ) from None
        n, m = self.states.shape[1], self.inputs.shape[1]
        if state_labels is None:
            state_labels = [f"x[{i}]" for i in range(n)]
        if input_labels is None:
            input_labels = [f"u[{j}]" for j in range(m)]
        return control.TimeResponseData(
            self.timepts,
            self.states.T,
            states=self.states.T,
            inputs=self.inputs.T,
            issiso=n == 1 and m == 1,
            output_labels=list(state_labels),
            state_labels=list(state_labels),
            input_labels=list(input_labels),
            sysname=sysname,
        )


def _plant(metric: Any, dynamics: Dynamics | None, disturbance: Callable | None) -> Dynamics:
    if dynamics is not None:
        return dynamics
    if disturbance is not None and getattr(metric, "Bw", None) is None:
        raise ValueError("a disturbance was given but the metric has no Bw")

    def rhs(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        xdot = metric.f(x) + metric.B(x) @ u
        if disturbance is not None:
            xdot = xdot + metric.Bw(x) @ np.asarray(disturbance(t), dtype=float)
        return xdot

    return rhs


def _hold(rhs: Dynamics, t0: float, t1: float, x: np.ndarray, u: np.ndarray, options: dict):
    """State at `t1` from `x` at `t0` with `u` held."""
    method = options["method"]
    if method == "rk4":
        steps = options["substeps"]
        h = (t1 - t0) / steps
        t = t0
        for _ in range(steps):
            k1 = rhs(t, x, u)
            k2 = rhs(t + 0.5 * h, x + 0.5 * h * k1, u)
            k3 = rhs(t + 0.5 * h, x + 0.5 * h * k2, u)
            k4 = rhs(t + h, x + h * k3, u)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            t += h
        return x
    from scipy.integrate import solve_ivp  # optional dependency, only for this option

    sol = solve_ivp(
        lambda t, y: rhs(t, y, u),
        (t0, t1),
        x,
        method=options["ivp_method"],
        rtol=options["rtol"],
        atol=options["atol"],
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed on [{t0}, {t1}]: {sol.message}")
    return sol.y[:, -1]


def _options(method: str, substeps: int, rtol: float, atol: float) -> dict:
    if method == "rk4":
        ivp_method = None
    elif method == "solve_ivp" or method.startswith("solve_ivp:"):
        ivp_method = method.partition(":")[2] or "RK45"
        method = "solve_ivp"
    else:
        raise ValueError(f"method must be 'rk4' or 'solve_ivp[:<scipy method>]', found {method!r}")
    if int(substeps) < 1:
        raise ValueError(f"substeps must be at least 1, found {substeps}")
    return {
        "method": method,
        "ivp_method": ivp_method,
        "substeps": int(substeps),
        "rtol": rtol,
        "atol": atol,
    }


def _timepts(timepts: Any) -> np.ndarray:
    tp = np.asarray(timepts, dtype=float)
    if tp.ndim != 1 or tp.size < 2:
        raise ValueError(f"timepts must have shape (T,) with T >= 2, found {tp.shape}")
    if not (np.isfinite(tp).all() and (np.diff(tp) > 0).all()):
        raise ValueError("timepts must be finite and strictly increasing")
    return tp


def _column(values: Any, width: int) -> np.ndarray:
    """`values` as a float array; shape (T,) becomes (T, 1) when `width` is 1."""
    arr = np.asarray(values, dtype=float)
    return arr[:, None] if arr.ndim == 1 and width == 1 else arr


def _as_reference(reference: Any, timepts: np.ndarray, n: int, m: int) -> Callable:
    if isinstance(reference, Reference):
        return reference
    if callable(reference):
        return reference
    if isinstance(reference, tuple | list) and len(reference) == 2:
        xr, ur = reference
        if callable(xr) and callable(ur):
            return lambda t: (xr(t), ur(t))
        xr, ur = _column(xr, n), _column(ur, m)
        if xr.shape != (timepts.size, n) or ur.shape != (timepts.size, m):
            raise ValueError(
                f"reference arrays must have shapes ({timepts.size}, {n}) and "
                f"({timepts.size}, {m}) on timepts, found {xr.shape} and {ur.shape}"
            )
        return Reference(timepts, xr, ur)
    raise TypeError(
        "reference must be a Reference, a callable t -> (x_ref, u_ref), or a pair of "
        "callables or arrays (x_ref, u_ref)"
    )


def generate_reference(
    metric: Any,
    inputs: Any,
    x0: Any,
    timepts: Any,
    *,
    method: str = "rk4",
    substeps: int = 10,
    dynamics: Dynamics | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-12,
) -> Reference:
    """Feasible reference: integrate the system under a given input.

    Parameters
    ----------
    metric : module or object
        Metric module providing ``f`` and ``B``.
    inputs : callable or array_like
        ``u*(t) -> (m,)``, or an array of shape ``(T, m)`` on `timepts`
        (a scalar, or shape ``(T,)``, for a single input). The input is sampled at `timepts` and held in between.
    x0 : array_like, shape (n,)
        Initial reference state.
    timepts : array_like, shape (T,)
    method : {"rk4", "solve_ivp", "solve_ivp:<method>"}, optional
    substeps : int, optional
        RK4 steps per sample interval. Default 10.
    dynamics : callable, optional
        ``dynamics(t, x, u)`` replacing ``f(x) + B(x) u``.
    rtol, atol : float, optional
        Tolerances of ``solve_ivp``.

    Returns
    -------
    Reference
    """
    n, m = check_metric(metric, require_inputs=False)
    tp = _timepts(timepts)
    x = as_vector(x0, n, "x0")
    if callable(inputs):
        U = np.array([as_vector(inputs(t), m, "inputs(t)") for t in tp])
    else:
        U = _column(inputs, m)
        if U.shape != (tp.size, m):
            raise ValueError(f"inputs must have shape ({tp.size}, {m}), found {U.shape}")
    rhs = _plant(metric, dynamics, None)
    options = _options(method, substeps, rtol, atol)
    X = np.empty((tp.size, n))
    X[0] = x
    for k in range(tp.size - 1):
        X[k + 1] = _hold(rhs, tp[k], tp[k + 1], X[k], U[k], options)
    return Reference(tp, X, U)


def simulate_tracking(
    metric: Any,
    controller: Any,
    reference: Any,
    x0: Any,
    timepts: Any,
    *,
    method: str = "rk4",
    substeps: int = 1,
    dynamics: Dynamics | None = None,
    disturbance: Callable[[float], np.ndarray] | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-12,
) -> TrackingResult:
    """Simulate the plant in closed loop with a tracking controller.

    Parameters
    ----------
    metric : module or object
        Metric module; its ``f``, ``B`` (and ``Bw``) define the plant.
    controller : object
        Anything with ``control(x, x_ref, u_ref) -> u``, typically a
        :class:`CCMController`; its ``last_diagnostics`` is recorded if
        present.
    reference : Reference, callable or pair
        ``Reference``, ``t -> (x_ref, u_ref)``, or ``(x_ref, u_ref)`` as two
        callables or two arrays of shapes ``(T, n)`` and ``(T, m)`` on
        `timepts`; for one state or one input a callable may return a scalar
        and an array may have shape ``(T,)``.
    x0 : array_like, shape (n,)
        Initial plant state.
    timepts : array_like, shape (T,)
        Sample times; the control is computed at each and held until the
        next (zero-order hold).
    method : {"rk4", "solve_ivp", "solve_ivp:<method>"}, optional
        Integrator between samples: fixed-step RK4 (default) or
        ``scipy.integrate.solve_ivp`` (e.g. ``"solve_ivp:DOP853"``).
    substeps : int, optional
        RK4 steps per sample interval. Default 1.
    dynamics : callable, optional
        True plant ``dynamics(t, x, u)`` if it differs from the model.
    disturbance : callable, optional
        ``w(t)``, entering through ``metric.Bw``.
    rtol, atol : float, optional
        Tolerances of ``solve_ivp``.

    Returns
    -------
    TrackingResult
    """
    n, m = check_metric(metric, require_inputs=False)
    tp = _timepts(timepts)
    ref = _as_reference(reference, tp, n, m)
    rhs = _plant(metric, dynamics, disturbance)
    options = _options(method, substeps, rtol, atol)

    T = tp.size
    X, U = np.empty((T, n)), np.empty((T, m))
    XR, UR = np.empty((T, n)), np.empty((T, m))
    energies, rates = np.full(T, np.nan), np.full(T, np.nan)
    diagnostics = []
    x = as_vector(x0, n, "x0")
    for k in range(T):
        xr, ur = ref(tp[k])
        XR[k] = as_vector(xr, n, "x_ref(t)")
        UR[k] = as_vector(ur, m, "u_ref(t)")
        X[k] = x
        U[k] = controller.control(x, XR[k], UR[k])
        diag = getattr(controller, "last_diagnostics", None)
        diagnostics.append(diag)
        if diag is not None:
            energies[k], rates[k] = diag.energy, diag.energy_rate
        if k + 1 < T:
            x = _hold(rhs, tp[k], tp[k + 1], x, U[k], options)
            if not np.isfinite(x).all():
                raise FloatingPointError(f"the state became non-finite at t = {tp[k + 1]}")
    return TrackingResult(tp, X, U, Reference(tp, XR, UR), energies, rates, diagnostics)
