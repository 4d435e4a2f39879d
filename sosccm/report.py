"""The synthesis report: a markdown file with PNG plots.

Everything here reads the *generated metric module* (numpy only), not the
synthesis objects, so the plots show exactly what a user ships: the
eigenvalue range of W on the domain, the sampled contraction margin on a
2-D slice, and closed-loop runs of the runtime controller.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sosccm._files import atomic_savefig, atomic_write_text
from sosccm.tube_report import (
    default_disturbance_bound,
    has_tube,
    plot_tube,
    run_tube_checks,
    tube_lines,
)

__all__ = [
    "sample_domain",
    "contraction_margin",
    "default_initial_states",
    "run_simulations",
    "plot_simulations",
    "guarantee_flags",
    "certified_envelope",
    "riemannian_energy",
    "write_report",
]

# Plotting region for a global metric: nothing bounds it, so show the
# neighbourhood of the origin where the examples live.
_GLOBAL_HALFWIDTH = 2.0


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # no display on servers and in tests
    import matplotlib.pyplot as plt

    return plt


def _bounding_box(metric: Any) -> tuple[np.ndarray, np.ndarray]:
    n = metric.NSTATES
    d = metric.DOMAIN
    kind = d.get("kind")
    if kind == "box":
        return np.asarray(d["lower"], float), np.asarray(d["upper"], float)
    if kind in ("ellipsoid", "ball"):
        c = np.asarray(d["center"], float)
        # The extent of {(x-c)'P(x-c) <= 1} along e_i is sqrt((P^-1)_ii).
        if "shape" in d:
            half = np.sqrt(np.diag(np.linalg.inv(np.asarray(d["shape"], float))))
        else:
            half = np.full(n, float(d["radius"]))
        return c - half, c + half
    return np.full(n, -_GLOBAL_HALFWIDTH), np.full(n, _GLOBAL_HALFWIDTH)


def sample_domain(metric: Any, count: int = 2000, seed: int = 0) -> np.ndarray:
    """Uniform samples of the certified domain (rejection from its box).

    Returns
    -------
    ndarray, shape (N, n)
        At most `count` points inside ``metric.in_domain``.
    """
    lo, hi = _bounding_box(metric)
    rng = np.random.default_rng(seed)
    pts = lo + (hi - lo) * rng.random((count, lo.size))
    inside = np.asarray(metric.in_domain(pts), dtype=bool).reshape(-1)
    return pts[inside]


def contraction_margin(metric: Any, x: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of the certified condition matrix ``C(x)`` at `x`.

    The module's ``condition_matrix`` (written by the metric's form, see
    ``docs/metric_module.md``): the certificate proves ``C(x) <= -EPS I`` on
    the domain, so every value should be at most ``-EPS``. For form rho,
    ``C = -d_f W + A W + W A' - rho B B' + 2 LAMBDA W``; for guaranteed
    cost, minus the matrix of its LMI.

    Parameters
    ----------
    x : ndarray, shape (N, n)

    Returns
    -------
    ndarray, shape (N,)
    """
    return np.linalg.eigvalsh(metric.condition_matrix(np.atleast_2d(np.asarray(x, float))))[:, -1]


def default_initial_states(metric: Any, count: int = 3) -> np.ndarray:
    """A few initial states inside the domain, well away from the origin."""
    lo, hi = _bounding_box(metric)
    center = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    signs = np.array([[[1.0, -1.0][(i >> k) & 1] for k in range(lo.size)] for i in range(count)])
    candidates = center + 0.6 * half * signs
    inside = np.asarray(metric.in_domain(candidates), dtype=bool).reshape(-1)
    if not inside.all():
        candidates = center + 0.3 * half * signs / np.sqrt(lo.size)
    return candidates


def _reference(metric: Any, timepts: np.ndarray):
    """Track the origin if it is an equilibrium, else a trajectory from it."""
    from sosccm.runtime import generate_reference

    n, m = metric.NSTATES, metric.NINPUTS
    x0 = np.zeros(n)
    f0 = np.asarray(metric.f(x0), float)
    u0 = np.zeros(m)
    if m:
        u0 = np.linalg.lstsq(np.asarray(metric.B(x0), float), -f0, rcond=None)[0]
        f0 = f0 + np.asarray(metric.B(x0), float) @ u0
    if np.max(np.abs(f0), initial=0.0) < 1e-9:
        return (np.zeros((timepts.size, n)), np.tile(u0, (timepts.size, 1))), "the origin"
    ref = generate_reference(metric, np.tile(u0, (timepts.size, 1)), x0, timepts)
    return ref, "the open-loop trajectory from the origin"


class _NoInput:
    """The controller of a system with no inputs: an empty input vector."""

    last_diagnostics = None

    def control(self, x, x_ref, u_ref):
        return np.zeros(0)


def run_simulations(
    metric: Any,
    x0s: Sequence[Sequence[float]] | np.ndarray | None = None,
    horizon: float = 10.0,
    dt: float | None = None,
    mode: str | None = None,
) -> tuple[list[Any], list[str], str]:
    """Closed-loop runs of the runtime controller from several states.

    Parameters
    ----------
    metric : module
        Generated metric module.
    x0s : array_like, shape (K, n), optional
        Initial states; default :func:`default_initial_states`.
    horizon, dt : float
        Simulated time and control period (default ``horizon / 400``).
    mode : str, optional
        Controller mode; default "min_norm". The path-integral modes apply
        ``rho(x)`` as a gain, and nothing in the synthesis bounds rho's
        scale; a huge rho with a sampled (zero-order hold) control diverges
        although the metric is correct. min_norm needs only the rate.

    Returns
    -------
    results : list of TrackingResult
        The runs that completed.
    failures : list of str
        One line per run that did not (e.g. the state became non-finite).
    target : str
        What was tracked, for captions.
    """
    import warnings

    from sosccm.runtime import CCMController, simulate_tracking

    mode = mode or "min_norm"
    x0s = default_initial_states(metric) if x0s is None else np.atleast_2d(np.asarray(x0s, float))
    dt = horizon / 400 if dt is None else dt
    timepts = np.arange(0.0, horizon + 0.5 * dt, dt)
    reference, target = _reference(metric, timepts)
    results, failures = [], []
    for x0 in x0s:
        # Without inputs (contraction analysis) there is nothing to control:
        # the runs show the open-loop trajectories converging to the reference.
        ctrl = CCMController(metric, mode=mode) if metric.NINPUTS else _NoInput()
        # A diverging run floods stderr with overflow warnings before it
        # raises; the failure is reported once instead.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                results.append(simulate_tracking(metric, ctrl, reference, x0, timepts, substeps=4))
            except (FloatingPointError, ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
                failures.append(f"from x0 = {x0.tolist()} ({mode}): {exc}")
    return results, failures, target


def guarantee_flags(metric: Any, result: Any) -> np.ndarray:
    """Per sample of a run, whether the certificate covers it, shape (T,) of bool.

    The controller's ``guaranteed`` flags (its path in the certified domain
    and a feedback computed); for a run without a controller (no inputs)
    whether the state and the reference are both in the domain.
    """
    if all(d is None for d in result.diagnostics):
        both = np.concatenate([result.states, result.reference.states])
        inside = np.asarray(metric.in_domain(both), dtype=bool).reshape(-1)
        return inside[: result.timepts.size] & inside[result.timepts.size :]
    return np.asarray(result.guaranteed, dtype=bool)


def riemannian_energy(metric: Any, result: Any) -> np.ndarray:
    """The Riemannian energy ``E(t) = d(x(t), x*(t))^2`` of each sample of a run.

    The controller's path energies when it recorded them (the geodesic
    energy, or an upper bound on it along a fallback line); else, for a run
    without a controller, the geodesic energy computed here. NaN where no
    path could be evaluated.
    """
    energies = np.asarray(result.energies, dtype=float)
    if np.isfinite(energies).any():
        return energies
    from sosccm.runtime import GeodesicError, GeodesicSolver

    solver = GeodesicSolver(metric)
    out = np.full(result.timepts.size, np.nan)
    for k, (x, xr) in enumerate(zip(result.states, result.reference.states, strict=True)):
        try:
            out[k] = solver.solve(xr, x).energy
        except (GeodesicError, ValueError, np.linalg.LinAlgError):
            solver.reset()
    return out


def _stretches(flags: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]``: the index ranges where `flags` is True."""
    padded = np.concatenate([[False], flags, [False]]).astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def certified_envelope(
    values: np.ndarray, t: np.ndarray, rate: float, ok: np.ndarray
) -> np.ndarray:
    """``values[k] exp(-rate (t - t[k]))`` from the first sample ``k`` of each stretch of `ok`.

    NaN outside those stretches: after an exit from the domain nothing is
    certified, and the bound restarts at the next entry.
    """
    out = np.full(t.size, np.nan)
    for a, b in _stretches(ok & np.isfinite(values)):
        out[a:b] = values[a] * np.exp(-rate * (t[a:b] - t[a]))
    return out


def _shade(ax: Any, t: np.ndarray, ok: np.ndarray, color: Any) -> None:
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    for a, b in _stretches(~ok):
        ax.axvspan(t[a], t[b - 1] + dt, color=color, alpha=0.15, lw=0)


def _draw_domain(ax: Any, metric: Any, i: int, j: int) -> str | None:
    """The domain's boundary in the (x_i, x_j) plane; return its legend text."""
    d = metric.DOMAIN
    kind = d.get("kind")
    if kind == "global":
        return None
    if kind == "box":
        lo, hi = np.asarray(d["lower"], float), np.asarray(d["upper"], float)
        xs = [lo[i], hi[i], hi[i], lo[i], lo[i]]
        ys = [lo[j], lo[j], hi[j], hi[j], lo[j]]
        ax.plot(xs, ys, color="0.3", lw=1.2, label="domain boundary")
        return "domain boundary"
    if kind in ("ellipsoid", "ball"):
        c = np.asarray(d["center"], float)
        n = c.size
        cov = (
            np.linalg.inv(np.asarray(d["shape"], float))
            if "shape" in d
            else np.eye(n) * float(d["radius"]) ** 2
        )
        # The projection of {(x-c)' P (x-c) <= 1} on (x_i, x_j) is the
        # ellipse of the 2x2 block of P^-1.
        block = cov[np.ix_([i, j], [i, j])]
        theta = np.linspace(0.0, 2.0 * np.pi, 200)
        circle = np.stack([np.cos(theta), np.sin(theta)])
        pts = np.linalg.cholesky(block) @ circle + c[[i, j], None]
        label = "domain boundary" if n == 2 else "domain (projection)"
        ax.plot(pts[0], pts[1], color="0.3", lw=1.2, label=label)
        return label
    # Any other kind: the level set of in_domain on the slice through the
    # centre of its bounding box.
    lo, hi = _bounding_box(metric)
    g1, g2 = np.linspace(lo[i], hi[i], 121), np.linspace(lo[j], hi[j], 121)
    X1, X2 = np.meshgrid(g1, g2)
    pts = np.tile(0.5 * (lo + hi), (X1.size, 1))
    pts[:, i], pts[:, j] = X1.ravel(), X2.ravel()
    inside = np.asarray(metric.in_domain(pts), dtype=float).reshape(X1.shape)
    if 0.0 < inside.mean() < 1.0:
        ax.contour(X1, X2, inside, levels=[0.5], colors="0.3", linewidths=1.2)
        ax.plot([], [], color="0.3", lw=1.2, label="domain (slice)")
        return "domain (slice)"
    return None


def _label(name: str, units: Mapping[str, str] | None) -> str:
    """``name [unit]`` when the system file gives the unit, else `name`."""
    unit = (units or {}).get(name)
    return f"{name} [{unit}]" if unit else name


def _time_label(metric: Any, units: Mapping[str, str] | None) -> str:
    names = (*metric.STATE_NAMES, *getattr(metric, "INPUT_NAMES", ()))
    unit = None if "t" in names else (units or {}).get("t")
    return f"t [{unit or 's'}]"


def plot_simulations(
    metric: Any,
    results: list[Any],
    path: str | os.PathLike[str],
    target: str,
    units: Mapping[str, str] | None = None,
) -> Path:
    """Plot each run against what the certificate promises for it.

    Four panels: the Riemannian energy ``E(t)`` against its certified
    envelope ``E(t0) exp(-2 LAMBDA (t - t0))`` (log scale; the quantity the
    theorem is about); the Euclidean error ``|x - x*|`` against its bound
    ``sqrt(ALPHA2 / ALPHA1) |e(t0)| exp(-LAMBDA (t - t0))``; the inputs ``u``
    and ``u_ref``; and the states in the plane of the first two (or ``x(t)``
    for one state) with the domain's boundary. Each run has its own colour
    and its own bounds. Stretches where the guarantee does not apply (the
    path outside the domain, or no feedback) are shaded, and the bounds are
    not drawn there: each restarts, at ``t0``, where such a stretch ends.
    Axes carry the `units` of the system file (by state or input name, and
    ``"t"``; time in seconds by default).
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    ax_e, ax_err, ax_u, ax_ph = axes.ravel()
    names, inputs = metric.STATE_NAMES, tuple(getattr(metric, "INPUT_NAMES", ()))
    tlabel = _time_label(metric, units)
    lam = float(metric.LAMBDA)
    cond = None if metric.ALPHA2 is None else float(np.sqrt(metric.ALPHA2 / metric.ALPHA1))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    any_outside = False
    for k, res in enumerate(results):
        c = colors[k % len(colors)]
        t = res.timepts
        ok = guarantee_flags(metric, res)
        any_outside |= not ok.all()
        energy = riemannian_energy(metric, res)
        err = np.asarray(res.tracking_error, float)
        pos = 1e-16
        ax_e.semilogy(t, np.maximum(energy, pos), color=c)
        ax_e.semilogy(t, certified_envelope(energy, t, 2.0 * lam, ok), "--", color=c, lw=1)
        ax_err.semilogy(t, np.maximum(err, pos), color=c)
        if cond is not None:
            ax_err.semilogy(t, cond * certified_envelope(err, t, lam, ok), "--", color=c, lw=1)
        for axis in (ax_e, ax_err, ax_u) if metric.NINPUTS else (ax_e, ax_err):
            _shade(axis, t, ok, c)
        styles = ("-", "-.", ":")
        for q in range(res.inputs.shape[1]):
            ls = styles[q % len(styles)]
            ax_u.plot(t, res.inputs[:, q], ls, color=c, drawstyle="steps-post")
            ax_u.plot(t, res.reference.inputs[:, q], ls, color="k", lw=0.8, drawstyle="steps-post")
        if metric.NSTATES >= 2:
            ax_ph.plot(res.states[:, 0], res.states[:, 1], color=c)
            ax_ph.plot(res.states[0, 0], res.states[0, 1], "o", color=c)
            for a, b in _stretches(~ok):  # shaded like the time plots
                seg = res.states[a : b + 1]
                ax_ph.plot(seg[:, 0], seg[:, 1], color=c, lw=6, alpha=0.2, solid_capstyle="butt")
        else:
            ax_ph.plot(t, res.states[:, 0], color=c)
    run_handles = [
        Line2D(
            [],
            [],
            color=colors[k % len(colors)],
            label=f"run {k + 1}: x0 = " + "(" + ", ".join(f"{v:.3g}" for v in res.states[0]) + ")",
        )
        for k, res in enumerate(results)
    ]
    style = [
        Line2D([], [], color="0.4", label="simulated"),
        Line2D([], [], color="0.4", ls="--", lw=1, label="certified bound (same colour)"),
    ]
    if any_outside:
        style.append(Patch(color="0.4", alpha=0.25, label="guarantee does not apply"))
    ax_e.legend(handles=run_handles + style, fontsize=7, loc="lower left")
    ax_e.set(
        xlabel=tlabel,
        ylabel=r"$E = d(x, x^*)^2$",
        title="Riemannian energy; dashed: certified\n"
        + rf"$E(t_0)\,e^{{-2\lambda (t - t_0)}}$, $\lambda$ = {lam:.3g}",
    )
    bound = (
        "Euclidean error; dashed: certified\n"
        + r"$\sqrt{\alpha_2/\alpha_1}\,|e(t_0)|\,e^{-\lambda (t - t_0)}$, "
        + rf"$\sqrt{{\alpha_2/\alpha_1}}$ = {cond:.3g}"
        if cond is not None
        else "Euclidean error\n(ALPHA2 unbounded: no certified bound)"
    )
    ax_err.set(xlabel=tlabel, ylabel=r"$|x - x^*|$", title=bound)
    if metric.NINPUTS:
        labels = ", ".join(
            f"{_label(name, units)} ({('solid', 'dash-dot', 'dotted')[q % 3]})"
            for q, name in enumerate(inputs)
        )
        ax_u.plot([], [], color="k", lw=0.8, label="u_ref (black)")
        ax_u.legend(fontsize=7)
        ax_u.set(xlabel=tlabel, ylabel=labels or "u", title="input u (run colour) and u_ref")
    else:
        ax_u.text(
            0.5,
            0.5,
            "no inputs: contraction analysis",
            ha="center",
            va="center",
            transform=ax_u.transAxes,
        )
        ax_u.set(xlabel=tlabel, title="input")
    if metric.NSTATES >= 2:
        ref = results[0].reference.states if results else None
        if ref is not None and np.ptp(ref[:, :2], axis=0).max() > 0:
            ax_ph.plot(ref[:, 0], ref[:, 1], "k:", label=f"reference ({target})")
        elif ref is not None:
            ax_ph.plot(ref[0, 0], ref[0, 1], "k*", ms=9, label=f"reference ({target})")
        _draw_domain(ax_ph, metric, 0, 1)
        rest = f" (projection of {metric.NSTATES} states)" if metric.NSTATES > 2 else ""
        ax_ph.legend(fontsize=7)
        ax_ph.set(
            xlabel=_label(names[0], units),
            ylabel=_label(names[1], units),
            title=f"closed-loop states{rest}",
        )
    else:
        d = metric.DOMAIN
        if d.get("kind") == "box":
            for b in (d["lower"][0], d["upper"][0]):
                ax_ph.axhline(b, color="0.3", lw=1.2)
        ax_ph.set(xlabel=tlabel, ylabel=_label(names[0], units), title="closed-loop state")
    fig.suptitle(f"tracking {target}", fontsize=10)
    fig.tight_layout()
    try:
        return atomic_savefig(fig, path)
    finally:
        plt.close(fig)


def _plot_eigenvalues(metric: Any, path: Path) -> Path:
    plt = _pyplot()
    pts = sample_domain(metric)
    eig = np.linalg.eigvalsh(metric.W(pts))
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(eig[:, 0], bins=40, alpha=0.6, label="min eigenvalue of W")
    ax.hist(eig[:, -1], bins=40, alpha=0.6, label="max eigenvalue of W")
    ax.axvline(metric.ALPHA1, color="k", ls="--", label="ALPHA1")
    if metric.ALPHA2 is not None:
        ax.axvline(metric.ALPHA2, color="r", ls="--", label="ALPHA2")
    ax.set(
        xlabel="eigenvalue of the dual metric W(x)",
        ylabel="number of samples",
        title=f"W(x) on {len(pts)} domain samples\ncertified: ALPHA1 I <= W(x) <= ALPHA2 I",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        return atomic_savefig(fig, path)
    finally:
        plt.close(fig)


def _constant_metric(metric: Any) -> bool:
    """Whether ``W`` takes one value at a few states of the domain (a constant metric)."""
    pts = sample_domain(metric, count=64, seed=1)
    if len(pts) < 2:
        return False
    W = np.asarray(metric.W(pts), float)
    return bool(np.allclose(W, W[0], rtol=1e-12, atol=1e-14))


def _plot_margin(
    metric: Any, path: Path, units: Mapping[str, str] | None = None
) -> tuple[Path, float]:
    plt = _pyplot()
    n = metric.NSTATES
    lo, hi = _bounding_box(metric)
    center = 0.5 * (lo + hi)
    i, j = (0, 1) if n >= 2 else (0, 0)
    g1 = np.linspace(lo[i], hi[i], 61)
    g2 = np.linspace(lo[j], hi[j], 61) if n >= 2 else np.array([center[0]])
    X1, X2 = np.meshgrid(g1, g2)
    pts = np.tile(center, (X1.size, 1))
    pts[:, i] = X1.ravel()
    if n >= 2:
        pts[:, j] = X2.ravel()
    inside = np.asarray(metric.in_domain(pts), dtype=bool).reshape(-1)
    margin = np.full(X1.size, np.nan)
    if inside.any():
        margin[inside] = contraction_margin(metric, pts[inside])
    worst = float(np.nanmax(margin)) if inside.any() else float("nan")
    best = float(np.nanmin(margin)) if inside.any() else float("nan")
    eps = float(metric.EPS)
    label = "max eigenvalue of the contraction matrix C(x)"
    flat = inside.any() and worst - best <= 1e-6 * max(eps, abs(worst))
    note = None
    if flat:
        note = (
            "flat because the metric is constant:\nW (degree 0), rho and the Jacobian A"
            "\ndo not depend on x, so neither does C(x)"
            if _constant_metric(metric)
            else f"nearly flat: C(x) varies by {worst - best:.2g} on this slice"
        )
    names = metric.STATE_NAMES
    fig, ax = plt.subplots(figsize=(6.5, 4.8))
    rest = ", ".join(f"{names[k]} = {center[k]:.3g}" for k in range(n) if k not in (i, j))
    where = "global domain, shown on a box" if metric.DOMAIN.get("kind") == "global" else ""
    title = _margin_name(metric) + (f" ({rest})" if rest else "")
    if n >= 2:
        grid = margin.reshape(X1.shape)
        spread = max(abs(worst), eps) * 0.05 if flat else 0.0
        top = worst + spread
        if inside.any() and 0.0 <= -eps - top <= 0.1 * (top - best + spread):
            top = -eps  # the bound is just above the largest value: show it on the scale
        mesh = ax.pcolormesh(
            X1,
            X2,
            grid,
            shading="auto",
            cmap="viridis",
            vmin=best - spread if inside.any() else None,
            vmax=top if inside.any() else None,
        )
        bar = fig.colorbar(mesh, ax=ax, label=label)
        drawn = bool(inside.any()) and best - spread <= -eps <= top
        if drawn:
            bar.ax.axhline(-eps, color="r", lw=3)
        if not flat and np.nanmin(grid) <= -eps <= np.nanmax(grid):
            ax.contour(X1, X2, grid, levels=[-eps], colors="r", linewidths=1.5)
        ax.set(xlabel=_label(names[i], units), ylabel=_label(names[j], units))
    else:
        drawn = True
        ax.plot(g1, margin, label=label)
        ax.axhline(-eps, color="r", ls="--", label=f"-EPS = {-eps:.3g} (certified upper bound)")
        ax.set(xlabel=_label(names[0], units), ylabel=label)
        ax.legend(fontsize=8)
    shown = "red line" if drawn else f"largest value {worst:.4g}"
    subtitle = "; ".join(filter(None, [f"certified <= -EPS = {-eps:.3g} ({shown})", where]))
    ax.set_title(f"{title}\n{subtitle}", fontsize=10)
    if note:
        ax.text(
            0.5,
            0.5,
            note,
            ha="center",
            va="center",
            fontsize=9,
            wrap=True,
            transform=ax.transAxes,
            bbox={"facecolor": "white", "alpha": 0.85},
        )
    fig.tight_layout()
    try:
        return atomic_savefig(fig, path), worst
    finally:
        plt.close(fig)


def _run_lines(metric: Any, results: list[Any]) -> list[str]:
    """One markdown line per run: its errors and the steps outside the guarantee."""
    lines = []
    for k, res in enumerate(results, 1):
        ok = guarantee_flags(metric, res)
        energy = riemannian_energy(metric, res)
        envelope = certified_envelope(energy, res.timepts, 2.0 * float(metric.LAMBDA), ok)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = energy / envelope
        worst = float(np.nanmax(ratio)) if np.isfinite(ratio).any() else float("nan")
        lines.append(
            f"- run {k} from {[round(v, 6) for v in res.states[0].tolist()]}: error "
            f"{res.tracking_error[0]:.3g} -> {res.tracking_error[-1]:.3g}; "
            f"{int((~ok).sum())} of {ok.size} steps outside the guarantee, "
            f"{res.fallback_count} fallback(s); energy at most {worst:.4g} times its envelope"
        )
    return lines


def _margin_name(metric: Any) -> str:
    return getattr(metric, "MARGIN_LABEL", "contraction margin")


def _fmt(value: Any) -> str:
    if value is None:
        return "unbounded"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_report(
    outdir: str | os.PathLike[str],
    result: Any,
    metric: Any,
    verification: Any | None = None,
    simulation: Any | None = None,
    files: Sequence[str] = (),
    units: Mapping[str, str] | None = None,
) -> list[Path]:
    """Write ``<name>_report.md`` and its PNG plots into `outdir`.

    Parameters
    ----------
    outdir : path-like
        Existing directory.
    result : CCMResult
        The search (verdict, numbers, sizes, times, search steps).
    metric : module
        The generated metric module, already imported.
    verification : VerificationReport, optional
        The proof of the shipped certificate (its summary is included).
    simulation : SimulationSpec, optional
        Initial states and horizon from the system file.
    files : sequence of str
        The other files of the output set, listed in the report.
    units : mapping of str to str, optional
        Units of states, inputs and ``"t"`` for the axis labels
        (``SystemSpec.units``).

    Returns
    -------
    list of Path
        The PNG files, then the markdown file (written last, so a report
        never links to a plot that does not exist).
    """
    outdir = Path(outdir)
    name = result.system.name
    eig_png = _plot_eigenvalues(metric, outdir / f"{name}_eigenvalues.png")
    margin_png, worst = _plot_margin(metric, outdir / f"{name}_margin.png", units)
    x0s = horizon = dt = None
    if simulation is not None:
        x0s, horizon, dt = simulation.x0, simulation.horizon, simulation.dt
    results, failures, target = run_simulations(metric, x0s, horizon or 10.0, dt)
    sim_png = plot_simulations(metric, results, outdir / f"{name}_simulation.png", target, units)
    summary = {
        "verdict": str(result.status),
        "message": result.message,
        "lambda": result.lam,
        "eps": result.eps,
        "alpha1": result.alpha1,
        "alpha2": result.alpha2,
        "condition_number": result.condition_number,
        "form": result.options.form,
        "sizes": result.sizes,
        "times": result.times,
        "search": result.search,
    }
    verification_text = None if verification is None else verification.summary()
    verified = summary["verdict"] == "verified"
    matrix = f"certified condition matrix C(x) ({_margin_name(metric)})"
    lines = [
        f"# CCM report: {name}",
        "",
        f"**Verdict: {summary['verdict']}**"
        + ("" if verified else " (NOT PROVED: do not use this metric as a certificate)"),
        "",
        summary.get("message", ""),
        "",
        "| quantity | value |",
        "| --- | --- |",
    ]
    for key in ("lambda", "eps", "alpha1", "alpha2", "condition_number", "form"):
        lines.append(f"| {key} | {_fmt(summary.get(key))} |")
    sizes = summary.get("sizes", {})
    lines.append(f"| decision variables | {sizes.get('variables')} |")
    lines.append(f"| Gram blocks | {sizes.get('gram_blocks')} |")
    lines.append(f"| equality rows | {sizes.get('equality_rows')} |")
    for key, seconds in summary.get("times", {}).items():
        lines.append(f"| time: {key} | {seconds:.3f} s |")
    lines.append("")
    search = summary.get("search")
    if search and search.get("steps"):
        lines += [
            "## Rate search (bisection)",
            "",
            "| lambda | status | solve [s] |",
            "| --- | --- | --- |",
        ]
        for step in search.get("steps", []):
            lines.append(f"| {step['lambda']:.6g} | {step['status']} | {_fmt(step.get('solve'))} |")
        steps = search.get("steps", [])
        solves = sum(step.get("solve") or 0.0 for step in steps)
        total = summary.get("times", {}).get("total")
        lines += [
            "",
            f"Best verified rate: {_fmt(search.get('best'))}. The search took {len(steps)} "
            f"step(s), {_fmt(total)} s in all ({solves:.3g} s of solves); the times above "
            "are those of the shipped step, with the total of the whole search.",
            "",
        ]
    lines += [
        "## Files",
        "",
        *(f"- `{Path(p).name}`" for p in files),
        "",
        "## Verification",
        "",
        "```",
        verification_text or "not verified",
        "```",
        "",
        "## Metric eigenvalues",
        "",
        "Sampled eigenvalues of W(x) over the domain; the certificate proves "
        "ALPHA1 I <= W(x) (<= ALPHA2 I when bounded).",
        "",
        f"![eigenvalues]({eig_png.name})",
        "",
        f"## {_margin_name(metric).capitalize()}",
        "",
        f"Largest eigenvalue of the {matrix} on a 2-D slice (certified: <= -EPS = "
        f"{-metric.EPS:.3g}); largest sampled value {worst:.4g}.",
        "",
        f"![margin]({margin_png.name})",
        "",
        "## Closed-loop simulation",
        "",
        f"Runtime `CCMController` tracking {target} from {len(results)} initial states. "
        "Per run (one colour each): the Riemannian energy E(t) against its certified "
        "envelope E(t0) exp(-2 LAMBDA (t - t0)) (log scale), the Euclidean error against "
        "sqrt(ALPHA2/ALPHA1) |e(t0)| exp(-LAMBDA (t - t0)), the input u with u_ref, and the "
        "states with the domain's boundary. Shaded: steps where the guarantee does not "
        "apply (the controller's path outside the certified domain, or no feedback); the "
        "bounds are not drawn there and restart where such a stretch ends. The certificate "
        "is about the continuous-time law; the simulated control is sampled and held "
        "(zero-order hold), so a run can cross its envelope slightly (a ratio above 1 "
        "below).",
        "",
        *_run_lines(metric, results),
        "",
        f"![simulation]({sim_png.name})",
        "",
        *(f"- run failed {line}" for line in failures),
        "",
    ]
    pngs = [eig_png, margin_png, sim_png]
    if has_tube(metric):  # extension tube: the runs under a bounded disturbance
        w_max, span = default_disturbance_bound(metric), min(horizon or 5.0, 5.0)
        checks, tube_failures = run_tube_checks(metric, w_max, span)
        png = plot_tube(metric, checks, outdir / f"{name}_tube.png") if checks else None
        pngs += [png] if png is not None else []
        lines += tube_lines(metric, checks, png, tube_failures)
    md = outdir / f"{name}_report.md"
    atomic_write_text(md, "\n".join(lines))
    return [*pngs, md]
