"""The synthesis report: a markdown file with PNG plots.

Everything here reads the *generated metric module* (numpy only), not the
synthesis objects, so the plots show exactly what a user ships: the
eigenvalue range of W on the domain, the sampled contraction margin on a
2-D slice, and closed-loop runs of the runtime controller.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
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


def plot_simulations(
    metric: Any, results: list[Any], path: str | os.PathLike[str], target: str
) -> Path:
    """Plot tracking errors and the first two states of each run."""
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    names = metric.STATE_NAMES
    for k, res in enumerate(results):
        err = np.maximum(res.tracking_error, 1e-16)
        ax1.semilogy(res.timepts, err, label=f"run {k + 1}")
        if metric.NSTATES >= 2:
            ax2.plot(res.states[:, 0], res.states[:, 1], label=f"run {k + 1}")
            ax2.plot(res.states[0, 0], res.states[0, 1], "o", color=ax2.lines[-1].get_color())
        else:
            ax2.plot(res.timepts, res.states[:, 0])
    if results:
        r0 = results[0]
        e0 = max(float(r0.tracking_error[0]), 1e-12)
        cond = 1.0 if metric.ALPHA2 is None else np.sqrt(metric.ALPHA2 / metric.ALPHA1)
        ax1.semilogy(
            r0.timepts,
            cond * e0 * np.exp(-metric.LAMBDA * r0.timepts),
            "k--",
            lw=0.8,
            label="rate LAMBDA (run 1)",
        )
        if metric.NSTATES >= 2:
            ax2.plot(r0.reference.states[:, 0], r0.reference.states[:, 1], "k:", label="reference")
    ax1.set(xlabel="t", ylabel="|x - x*|", title=f"tracking error toward {target}")
    if results:
        ax1.legend(fontsize=8)
    if metric.NSTATES >= 2:
        ax2.set(xlabel=names[0], ylabel=names[1], title="closed-loop states")
    else:
        ax2.set(xlabel="t", ylabel=names[0], title="closed-loop state")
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
    ax.set(xlabel="eigenvalue", ylabel="samples", title=f"W(x) on {len(pts)} domain samples")
    ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        return atomic_savefig(fig, path)
    finally:
        plt.close(fig)


def _plot_margin(metric: Any, path: Path) -> tuple[Path, float]:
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
    fig, ax = plt.subplots(figsize=(6, 4.5))
    if n >= 2:
        mesh = ax.pcolormesh(X1, X2, margin.reshape(X1.shape), shading="auto", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label="max eigenvalue of C(x)")
        names = metric.STATE_NAMES
        rest = ", ".join(f"{names[k]} = {center[k]:.3g}" for k in range(n) if k not in (i, j))
        ax.set(
            xlabel=names[i],
            ylabel=names[j],
            title=_margin_name(metric) + (f" ({rest})" if rest else ""),
        )
    else:
        ax.plot(g1, margin)
        ax.axhline(-metric.EPS, color="k", ls="--", label="-EPS")
        ax.set(xlabel=metric.STATE_NAMES[0], ylabel="max eigenvalue of C(x)")
    fig.tight_layout()
    try:
        return atomic_savefig(fig, path), worst
    finally:
        plt.close(fig)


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

    Returns
    -------
    list of Path
        The PNG files, then the markdown file (written last, so a report
        never links to a plot that does not exist).
    """
    outdir = Path(outdir)
    name = result.system.name
    eig_png = _plot_eigenvalues(metric, outdir / f"{name}_eigenvalues.png")
    margin_png, worst = _plot_margin(metric, outdir / f"{name}_margin.png")
    x0s = horizon = dt = None
    if simulation is not None:
        x0s, horizon, dt = simulation.x0, simulation.horizon, simulation.dt
    results, failures, target = run_simulations(metric, x0s, horizon or 10.0, dt)
    sim_png = plot_simulations(metric, results, outdir / f"{name}_simulation.png", target)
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
        lines += ["", f"Best verified rate: {_fmt(search.get('best'))}.", ""]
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
        f"Runtime `CCMController` tracking {target} from {len(results)} initial states; "
        "the dashed line is the certified rate.",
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
