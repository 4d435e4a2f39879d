"""Closed loops under bounded disturbances, drawn inside the certified tube.

For a generated module with the ``tube`` extension: :func:`run_tube_checks`
simulates the runtime controller under an adversarial and a random
disturbance with ``|w| <= w_max`` (:func:`sosccm.runtime.tube.simulate_in_tube`),
:func:`plot_tube` draws each state with its certified band
``x_ref,i +- sqrt(W_DIAGONAL_BOUNDS[i]) d_bound(t)`` and ``|u - u_ref|``
with ``1/2 sqrt(CONTROL_GAIN) d_bound(t)`` (when the certificate claims a
control bound; a bperp tube has none), and :func:`tube_lines` writes
the report's section. The certificate assumes continuous-time feedback; the
check allows the zero-order-hold margin :func:`hold_margin` (docs/tubes.md).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._files import atomic_savefig

__all__ = [
    "has_tube",
    "default_tube_mode",
    "hold_margin",
    "default_disturbance_bound",
    "run_tube_checks",
    "plot_tube",
    "tube_lines",
]

#: Relative allowance per unit ``LAMBDA * dt`` for the zero-order hold (measured
#: 1.7 on the shipped examples: the first sample, held at u_ref, is open loop).
HOLD_FACTOR = 2.0


def has_tube(metric: Any) -> bool:
    """Whether the module carries a certified tube."""
    return callable(getattr(metric, "tube_radius", None))


def default_tube_mode(metric: Any) -> str:
    """The first tube-covered controller mode the module supports (geodesic, else min_norm).

    A B-perp module supports only min_norm (``CONTROLLER_MODES``); a module
    without that list is taken to support geodesic.
    """
    from .runtime.tube import TUBE_MODES

    supported = tuple(getattr(metric, "CONTROLLER_MODES", ("geodesic",)))
    return next((m for m in TUBE_MODES if m in supported), TUBE_MODES[0])


def hold_margin(metric: Any, dt: float) -> float:
    """Relative margin the check allows for a zero-order hold of period `dt`."""
    return HOLD_FACTOR * float(metric.LAMBDA) * float(dt)


def default_disturbance_bound(metric: Any) -> float:
    """A ``w_max`` whose per-state tube is a quarter of the domain's smallest half-width."""
    lo, hi = np.asarray(metric.DOMAIN_BOX, float)
    radii = np.asarray(metric.state_tube_radii(1.0), float)
    return float(np.min(0.25 * (hi - lo) / 2 / radii))


def _reference(metric: Any, timepts: np.ndarray):
    """The origin if it is an equilibrium (with its u), else the open-loop trajectory from it."""
    from .runtime import Reference, generate_reference

    n = metric.NSTATES
    x0 = np.zeros(n)
    B0 = np.asarray(metric.B(x0), float)
    f0 = np.asarray(metric.f(x0), float)
    u0 = np.linalg.lstsq(B0, -f0, rcond=None)[0]
    inputs = np.tile(u0, (timepts.size, 1))
    if np.max(np.abs(f0 + B0 @ u0), initial=0.0) < 1e-9:
        return Reference(timepts, np.zeros((timepts.size, n)), inputs)
    states, inputs = generate_reference(metric, inputs, x0, timepts)
    return Reference(timepts, states, inputs)


def run_tube_checks(
    metric: Any,
    w_max: float,
    horizon: float = 5.0,
    dt: float | None = None,
    kinds: Sequence[str] = ("adversarial", "random"),
    mode: str | None = None,
    x0s: Sequence[Sequence[float]] | None = None,
) -> tuple[list[Any], list[str]]:
    """One :class:`~sosccm.runtime.tube.TubeCheck` per (initial state, kind), and the failures.

    The initial states default to the reference's (zero initial error); the
    control period to ``horizon / 2000``. `mode` is one of
    :data:`sosccm.runtime.tube.TUBE_MODES` (geodesic or min_norm: both
    enforce the geodesic energy decrease the tube needs); default
    :func:`default_tube_mode` (min_norm for a B-perp module). A run that
    diverges (a sampled loop whose gain is too high for the period, say) is
    a failure line, not an exception.
    """
    import warnings

    from .runtime import CCMController
    from .runtime.tube import TUBE_MODES, simulate_in_tube

    mode = default_tube_mode(metric) if mode is None else mode
    if mode not in TUBE_MODES:
        raise ValueError(f"mode {mode!r}: the certified tube covers {', '.join(TUBE_MODES)}")

    dt = horizon / 2000 if dt is None else dt
    timepts = np.arange(0.0, horizon + 0.5 * dt, dt)
    reference = _reference(metric, timepts)
    starts = [reference.states[0]] if x0s is None else [np.asarray(x, float) for x in x0s]
    margin = hold_margin(metric, dt)
    checks, failures = [], []
    for x0 in starts:
        for kind in kinds:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore", RuntimeWarning)
                try:
                    checks.append(
                        simulate_in_tube(
                            metric,
                            CCMController(metric, mode=mode),
                            reference,
                            x0,
                            timepts,
                            w_max,
                            kind=kind,
                            hold_margin=margin,
                            substeps=2,
                        )  # fmt: skip
                    )
                except (FloatingPointError, ArithmeticError, ValueError) as exc:
                    gain = getattr(metric, "CONTROL_GAIN", None)
                    size = (
                        ""
                        if gain is None
                        else f" (up to 1/2 sqrt(CONTROL_GAIN) = {0.5 * np.sqrt(gain):.3g})"
                    )
                    failures.append(
                        f"{kind} from x0 = {np.asarray(x0).tolist()} (dt {dt:g}): {exc}; "
                        f"the feedback gain{size} may be too high for this control period"
                    )
    return checks, failures


def plot_tube(metric: Any, checks: Sequence[Any], path: str | os.PathLike[str]) -> Path:
    """Each state with its certified band around the reference, and |u - u_ref| with its bound."""
    import matplotlib

    matplotlib.use("Agg")  # no display on servers and in tests
    import matplotlib.pyplot as plt

    n = metric.NSTATES
    fig, axes = plt.subplots(1, n + 1, figsize=(4 * (n + 1), 3.6))
    diag = np.sqrt(np.asarray(metric.W_DIAGONAL_BOUNDS, float))
    for k, chk in enumerate(checks):
        res, t = chk.result, chk.result.timepts
        for i in range(n):
            ax = axes[i]
            ref = res.reference.states[:, i]
            if k == 0:
                band = diag[i] * chk.distance_bound
                ax.fill_between(t, ref - band, ref + band, color="0.85", label="certified tube")
                ax.plot(t, ref, "k:", lw=0.8, label="reference")
            ax.plot(t, res.states[:, i], lw=1.0, label=chk.kind)
        axes[n].plot(t, chk.control_deviation, lw=1.0, label=chk.kind)
        if k == 0 and chk.control_bound is not None:
            axes[n].plot(t, chk.control_bound, "k--", lw=0.8, label="certified bound")
    for i in range(n):
        axes[i].set(
            xlabel="t", ylabel=metric.STATE_NAMES[i], title=f"{metric.STATE_NAMES[i]} in its tube"
        )
    axes[n].set(xlabel="t", ylabel="|u - u_ref|", title="feedback and its bound")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.suptitle(f"|w| <= {checks[0].w_max:.3g}" if checks else "")
    fig.tight_layout()
    try:
        return atomic_savefig(fig, path)
    finally:
        plt.close(fig)


def tube_lines(
    metric: Any, checks: Sequence[Any], png: Path | None, failures: Sequence[str] = ()
) -> list[str]:
    """The report's section: the certified constants and the runs against them."""
    w = checks[0].w_max if checks else default_disturbance_bound(metric)
    gain = getattr(metric, "CONTROL_GAIN", None)
    kappa = "" if gain is None else f", CONTROL_GAIN (kappa) = {gain:.6g}"
    control = (
        "no control bound (the form has no rho)"
        if gain is None
        else f"control bound {metric.control_bound(1.0):.4g}"
    )
    lines = [
        "## Certified disturbance tube",
        "",
        f"W_BW_GAIN (beta) = {metric.W_BW_GAIN:.6g}{kappa}; per unit w_max: Riemannian radius "
        f"{np.sqrt(metric.W_BW_GAIN) / metric.LAMBDA:.4g}, Euclidean radius "
        f"{metric.tube_radius(1.0):.4g}, per-state radii "
        f"{', '.join(f'{r:.4g}' for r in metric.state_tube_radii(1.0))}, {control} "
        "(continuous-time feedback; docs/tubes.md).",
        "",
        "| run | w_max | inside | max d / bound | max error / radius |",
        "| --- | --- | --- | --- | --- |",
    ]
    lines += [
        f"| {c.kind} | {w:.3g} | {c.inside} | {c.fraction:.3f} | {c.error_fraction:.3f} |"
        for c in checks
    ]
    lines += ["", *(f"- run failed: {line}" for line in failures)]
    return [*lines, "", f"![tube]({png.name})" if png is not None else "", ""]
