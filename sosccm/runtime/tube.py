"""Closed loops under a bounded disturbance, checked against a certified tube.

For a metric module with the ``tube`` extension (``tube_radius``,
``riemannian_bound``, ``control_bound``), :func:`simulate_in_tube` runs the
plant ``x' = f(x) + B(x) u + Bw(x) w`` with ``|w(t)| <= w_max``:

* ``"random"``: ``w`` uniform in the ball of radius ``w_max``, constant on
  intervals of ``hold`` seconds;
* ``"adversarial"``: ``w = w_max g / |g|`` with ``g = Bw(x)' M(x) (x - x_ref)``,
  the direction that increases the energy of the straight path to the
  reference fastest (the geodesic's when W is constant), i.e. it pushes
  along the metric's worst direction at every instant (greedy);
* ``"switching"``: ``w = +-w_max b``, ``b`` the unit disturbance of largest
  gain ``Bw' M Bw`` at the reference's start, its sign flipping every
  ``half_period`` seconds (default ``pi / (2 LAMBDA)``). The greedy push
  settles where the drift balances it, with the error at an angle to
  ``Bw`` (on TubeMPC at ``-A^-1 B``, cosine 0.47 in the metric); flipping
  the push swings the error through the tube and reaches further (measured
  on TubeMPC: 0.58 of the radius against the greedy 0.45).

The tube holds for any feedback that enforces ``dE/dt <= -2 LAMBDA E`` along
the geodesic for the nominal plant (``TUBE_MODES``): the geodesic
path-integral law and the min-norm law (``docs/tubes.md``).

The Riemannian distance is measured by the controller's path energy
(``d <= sqrt(E)``, so the check is conservative) and compared with the
certificate's ``riemannian_bound(t, d0, w_max)``; the Euclidean error with
``sqrt(ALPHA2) riemannian_bound``; the feedback ``|u - u_ref|`` with
``1/2 sqrt(CONTROL_GAIN) riemannian_bound`` when the certificate claims a
control bound (form rho; a bperp tube has none, and the feedback is then
reported but not checked). The certificate assumes
continuous-time feedback: with a zero-order hold of period ``dt`` the check
allows the margin ``hold_margin`` (relative), see ``docs/tubes.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .simulate import TrackingResult, simulate_tracking

__all__ = [
    "KINDS",
    "TUBE_MODES",
    "TubeCheck",
    "check_tube_controller",
    "disturbance_law",
    "simulate_in_tube",
]

KINDS = ("adversarial", "random", "switching")
#: Controller modes the certified tube covers (both enforce the geodesic energy decrease).
TUBE_MODES = ("geodesic", "min_norm")


@dataclass
class TubeCheck:
    """One closed loop against its certified tube.

    Attributes
    ----------
    result : TrackingResult
    kind : str
    w_max : float
    distance : ndarray, shape (T,)
        ``sqrt(E)`` of the controller's path (an upper bound on ``d``).
    distance_bound : ndarray, shape (T,)
        The certified ``riemannian_bound(t, d0, w_max)``.
    error, error_bound : ndarray, shape (T,)
        ``|x - x_ref|`` and ``sqrt(ALPHA2) distance_bound``.
    control_deviation : ndarray, shape (T,)
        ``|u - u_ref|``.
    control_bound : ndarray, shape (T,), or None
        ``1/2 sqrt(CONTROL_GAIN) distance_bound``; None when the certificate
        claims no control bound (a form without rho).
    inside : bool
        Whether distance, error and (if bounded) control deviation stay within their
        bounds (times ``1 + hold_margin``) at every sample.
    fraction : float
        ``max_t distance / distance_bound`` after the first sample: how much of the
        tube the run used.
    error_fraction : float
        ``max_t |x - x_ref| / tube_radius(w_max, d0)``.
    """

    result: TrackingResult
    kind: str
    w_max: float
    distance: np.ndarray
    distance_bound: np.ndarray
    error: np.ndarray
    error_bound: np.ndarray
    control_deviation: np.ndarray
    control_bound: np.ndarray | None
    inside: bool
    fraction: float
    error_fraction: float


def disturbance_law(
    metric: Any,
    w_max: float,
    kind: str,
    reference: Callable,
    *,
    hold: float = 0.1,
    seed: int = 0,
    half_period: float | None = None,
) -> Callable[[float, np.ndarray], np.ndarray]:
    """``w(t, x)`` with ``|w| <= w_max`` of the given kind (module docstring)."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, found {kind!r}")
    if not np.isfinite(w_max) or w_max < 0:
        raise ValueError(f"w_max must be finite and >= 0, found {w_max}")
    if getattr(metric, "Bw", None) is None:
        raise ValueError("the metric has no disturbance matrix Bw")
    rng = np.random.default_rng(seed)
    p = np.asarray(metric.Bw(np.zeros(metric.NSTATES))).shape[1]
    pieces: dict[int, np.ndarray] = {}

    def random(t: float, x: np.ndarray) -> np.ndarray:
        k = int(t / hold)
        if k not in pieces:
            v = rng.normal(size=p)
            v *= rng.uniform() ** (1.0 / p) / max(np.linalg.norm(v), 1e-300)
            pieces[k] = w_max * v
        return pieces[k]

    def adversarial(t: float, x: np.ndarray) -> np.ndarray:
        Bw = np.asarray(metric.Bw(x), dtype=float)
        g = Bw.T @ (np.asarray(metric.M(x), dtype=float) @ (x - reference(t)[0]))
        size = float(np.linalg.norm(g))
        if size == 0.0:
            # At the reference every direction is worst: push along Bw's first column.
            g, size = np.eye(p)[0], 1.0
        return w_max * g / size

    def worst_direction() -> np.ndarray:
        x_ref = np.asarray(reference(0.0)[0], dtype=float)
        Bw = np.asarray(metric.Bw(x_ref), dtype=float)
        gain = Bw.T @ np.asarray(metric.M(x_ref), dtype=float) @ Bw
        return np.linalg.eigh((gain + gain.T) / 2)[1][:, -1]

    period = np.pi / (2.0 * float(metric.LAMBDA)) if half_period is None else float(half_period)
    if kind == "switching" and not (np.isfinite(period) and period > 0):
        raise ValueError(f"half_period must be finite and > 0, found {period}")
    direction = worst_direction() if kind == "switching" else None

    def switching(t: float, x: np.ndarray) -> np.ndarray:
        return (w_max if int(t // period) % 2 == 0 else -w_max) * direction

    return {"random": random, "adversarial": adversarial, "switching": switching}[kind]


def simulate_in_tube(
    metric: Any,
    controller: Any,
    reference: Any,
    x0: Any,
    timepts: Any,
    w_max: float,
    *,
    kind: str = "adversarial",
    hold: float = 0.1,
    seed: int = 0,
    hold_margin: float = 0.0,
    substeps: int = 4,
    half_period: float | None = None,
) -> TubeCheck:
    """Simulate under a bounded disturbance and check the certified tube.

    Parameters
    ----------
    metric : module
        A generated module with the tube extension (``riemannian_bound``).
    controller : CCMController
        Mode "geodesic" or "min_norm" (``TUBE_MODES``), the latter at a rate
        ``>= LAMBDA``: both enforce ``dE/dt <= -2 LAMBDA E`` along the geodesic,
        which is all the tube needs, and the min-norm correction is never
        larger than the path integral's, so the control bound covers both.
    reference : Reference
        ``(x_ref, u_ref)`` on `timepts` (e.g. from :func:`generate_reference`).
    x0 : array_like, shape (n,)
    timepts : array_like, shape (T,)
    w_max : float
        ``|w(t)| <= w_max`` (Euclidean norm).
    kind : {"adversarial", "random", "switching"}
    hold : float
        Random disturbances are constant on intervals this long.
    seed : int
    hold_margin : float
        Relative allowance for the zero-order hold of the control.
    substeps : int
        RK4 steps per control period.
    half_period : float or None
        Sign period of the switching disturbance; default ``pi / (2 LAMBDA)``.

    Returns
    -------
    TubeCheck
    """
    for name in ("riemannian_bound", "tube_radius"):
        if not callable(getattr(metric, name, None)):
            raise ValueError(f"the metric module has no {name}: it carries no certified tube")
    check_tube_controller(metric, controller)
    tp = np.asarray(timepts, dtype=float)
    law = disturbance_law(
        metric, w_max, kind, reference, hold=hold, seed=seed, half_period=half_period
    )

    def plant(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        xdot = np.asarray(metric.f(x), dtype=float) + np.asarray(metric.B(x), dtype=float) @ u
        return xdot + np.asarray(metric.Bw(x), dtype=float) @ law(t, x)

    result = simulate_tracking(
        metric, controller, reference, x0, tp, dynamics=plant, substeps=substeps
    )
    distance = np.sqrt(np.maximum(np.nan_to_num(result.energies, nan=np.inf), 0.0))
    d0 = float(distance[0])
    bound = np.asarray(metric.riemannian_bound(tp, d0, w_max), dtype=float)
    error = np.linalg.norm(result.states - result.reference.states, axis=1)
    error_bound = np.sqrt(metric.ALPHA2) * bound
    deviation = np.linalg.norm(result.inputs - result.reference.inputs, axis=1)
    gain = getattr(metric, "CONTROL_GAIN", None)
    control = None if gain is None else 0.5 * np.sqrt(gain) * bound
    widen = 1.0 + hold_margin
    inside = bool(
        np.all(distance <= widen * bound + 1e-12)
        and np.all(error <= widen * error_bound + 1e-12)
        and (control is None or np.all(deviation <= widen * control + 1e-12))
    )
    later = slice(1, None)
    fraction = float(np.max(distance[later] / np.maximum(bound[later], 1e-300), initial=0.0))
    radius = metric.tube_radius(w_max, d0)
    error_fraction = float(np.max(error) / radius) if radius > 0 else 0.0
    return TubeCheck(
        result,
        kind,
        float(w_max),
        distance,
        bound,
        error,
        error_bound,
        deviation,
        control,
        inside,
        fraction,
        error_fraction,
    )


def check_tube_controller(metric: Any, controller: Any) -> None:
    """Refuse a CCM controller whose law the certified tube does not cover.

    The tube needs ``dE/dt <= -2 LAMBDA E`` along the geodesic: the
    geodesic path integral gives it by the CCM condition, the min-norm law
    enforces it at a rate ``>= LAMBDA``. The line mode (not a geodesic) and
    the explicit law (its own rate) are not covered. An object without a
    ``mode`` is the caller's responsibility.
    """
    mode = getattr(controller, "mode", None)
    if mode is None:
        return
    if mode not in TUBE_MODES:
        raise ValueError(
            f"controller mode {mode!r}: the certified tube covers the modes {', '.join(TUBE_MODES)}"
        )
    rate = float(getattr(controller, "rate", metric.LAMBDA))
    if mode == "min_norm" and rate < float(metric.LAMBDA):
        raise ValueError(
            f"min_norm at rate {rate:g} < LAMBDA = {float(metric.LAMBDA):g}: the tube is "
            "certified for the decrease at LAMBDA"
        )
