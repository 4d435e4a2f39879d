"""Synthesis time and peak memory as the metric degree and the state dimension grow.

Sweeps, rho of degree 2, lambda = 0.5, verification on, on problems that
have a metric (a sweep over infeasible programs would measure nothing a
user wants):

* degree: the seed 3-state system (``bench_ccm.ccm3``) on the box
  [-2, 2]^3 with ``max_condition = 100``, W of degree 2, 4, 6 (globally the
  seed system has no SOS metric at these degrees);
* dimension: the cubic chain family, our own, defined for n >= 2 by

      x_i' = -x_i - x_i^3 + x_{i+1}   (i < n),      x_n' = u,   B = e_n,

  (a strict-feedback chain of contracting cubic stages), global, W of
  degree 2 in x_1..x_{n-1}, for n = 2 .. 12, once per SOS cone kind that
  the synthesis offers (``sos``, and ``sdsos``, ``dsos`` when
  ``CCMOptions`` has a ``cone`` field);
* dense: a family that is not a chain, so that no reduction is tuned to
  banded structure: every state is coupled to every other one through

      x_i' = -x_i + 0.2 sum_j x_j^2 / n + x_{i+1}   (i < n),
      x_n' = -x_n + 0.2 sum_j x_j^2 / n + u,       B = e_n,

  on the box [-1, 1]^n, W of degree 2 in x_1..x_{n-1}, default
  multipliers, n = 4 .. 8, once per cone kind;
* sparsity (``--sparsity``, not in the default sweeps): the cubic chain,
  global, n = 6, 8, 10, 12, and on the box [-1, 1]^n (multipliers of
  degree 2), n = 4, 5, three ways: a full W, W banded
  (``metric.sparsity: {bandwidth: 1}``, tridiagonal) and W banded with the
  chordal decomposition of every condition (``metric.chordal: true``);
* pvtol: RobustMP's PVTOL with its polynomial stand-ins for sin and cos
  (``benchmarks/pvtol_poly.yaml``: 6 states, W(phi, vx) of degree 4, B-perp
  form, lambda 0.83, condition <= 132.8), at multiplier degrees 0 and 2,
  once per cone kind.

Every case runs in a forked child process, so that its peak resident
memory (``resource.getrusage``, which includes the parent's ~100 MB at the
fork) is its own. Prints a markdown table (medians over repeats) and saves
a log-scale plot of total time against n to ``benchmarks/scaling.png``
(matplotlib Agg). Statuses are reported as they come: a sweep point that is
infeasible, not proved or refused as too large still measures the cost of
the program.

Run ``python benchmarks/scaling.py [--quick] [--repeats N] [--plot PATH] [--only SWEEP,...]
[--cones sos,sdsos,dsos] [--sparsity]``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import sympy as sp

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_ccm import ccm3, gram_summary, measure  # noqa: E402

from sosccm import Box  # noqa: E402
from sosccm.ccm import CCMOptions, System  # noqa: E402

__all__ = [
    "box_chain",
    "CONES",
    "chain",
    "cones_available",
    "degree_sweep",
    "dense",
    "dense_sweep",
    "dimension_sweep",
    "in_child",
    "main",
    "measure_isolated",
    "plot",
    "pvtol",
    "pvtol_sweep",
    "sparsity_sweep",
]

HERE = Path(__file__).resolve().parent
DEFAULT_PLOT = HERE / "scaling.png"
PVTOL_FILE = HERE / "pvtol_poly.yaml"
CONES = ("sos", "sdsos", "dsos")
SWEEPS = ("degree", "dimension", "dense", "pvtol")
#: The chain's metric patterns of the sparsity sweep: label -> synthesis options.
SPARSITY_VARIANTS = {
    "full W": {},
    "banded W": {"sparsity": {"bandwidth": 1}},
    "banded W + chordal": {"sparsity": {"bandwidth": 1}, "chordal": True},
}


def chain(n: int) -> System:
    """The n-state cubic chain of the module docstring."""
    if n < 2:
        raise ValueError(f"the chain needs n >= 2 states, got {n}")
    x = sp.symbols(f"x1:{n + 1}")
    f = [-x[i] - x[i] ** 3 + x[i + 1] for i in range(n - 1)] + [0]
    B = [[0]] * (n - 1) + [[1]]
    return System(x, [sp.Symbol("u")], f, B, name=f"chain{n}")


def dense(n: int) -> System:
    """The n-state densely coupled family of the module docstring, on [-1, 1]^n."""
    if n < 2:
        raise ValueError(f"the dense family needs n >= 2 states, got {n}")
    x = sp.symbols(f"x1:{n + 1}")
    coupling = sp.Rational(1, 5 * n) * sum(xi**2 for xi in x)
    f = [-x[i] + coupling + x[i + 1] for i in range(n - 1)] + [-x[n - 1] + coupling]
    B = [[0]] * (n - 1) + [[1]]
    return System(x, [sp.Symbol("u")], f, B, domain=Box(x, [-1] * n, [1] * n), name=f"dense{n}")


def pvtol() -> tuple[System, dict]:
    """The PVTOL stand-in and its synthesis options, read from ``pvtol_poly.yaml``.

    The options are the file's; the keywords repeat the ones that
    :func:`bench_ccm.measure` would otherwise override with its defaults.
    """
    from sosccm.systemfile import load_system_file

    spec = load_system_file(PVTOL_FILE)
    opts = spec.options
    return spec.to_system(), {
        "options": opts,
        "degree": opts.degree,
        "lam": opts.lam,
        "rho_degree": opts.rho_degree,
    }


def cones_available() -> tuple[str, ...]:
    """The cone kinds this sosccm's synthesis accepts (``sos`` always)."""
    return CONES if "cone" in CCMOptions.__dataclass_fields__ else ("sos",)


def _child(queue, fn) -> None:
    value = fn()
    queue.put((value, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0))


def in_child(fn: Callable[[], Any]) -> tuple[Any, float] | None:
    """``fn()`` in a forked child process: ``(value, peak MiB)``, or None if the child died.

    The parent must not have run Clarabel before: its linear algebra keeps
    a thread pool that a forked child inherits without the threads, and the
    child's first solve then waits forever. (:mod:`run` therefore runs every
    solve in a child.)
    """
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(queue, fn))
    proc.start()
    proc.join()
    return None if queue.empty() else queue.get()


def measure_isolated(make, repeats: int, **options) -> dict:
    """:func:`bench_ccm.measure` in a forked child, plus its peak memory (``peak_mib``).

    ``make()`` returns ``(system, options)``; the keyword options given here
    take precedence. A child killed by the kernel gives status ``killed``.
    """

    def run() -> dict:
        system, extra = make()
        return measure(system, repeats, **{**extra, **options})

    out = in_child(run)
    if out is None:
        return {"states": None, "status": "killed", "repeats": repeats}
    row, peak = out
    return {**row, "peak_mib": peak}


def degree_sweep(degrees=(2, 4, 6), repeats: int = 3) -> list[dict]:
    """ccm3 on the box, W of each degree in `degrees`."""
    return [
        {
            "sweep": "degree",
            "cone": "sos",
            **measure_isolated(lambda: (ccm3(True), {}), repeats, degree=d, max_condition=100.0),
        }
        for d in degrees
    ]


def dimension_sweep(sizes=(2, 3, 4, 5), repeats: int = 3, cones=("sos",)) -> list[dict]:
    """The cubic chain family, global, W of degree 2, for each n and cone kind."""
    rows = []
    for cone in cones:
        extra = {} if cone == "sos" else {"cone": cone}
        for n in sizes:
            row = measure_isolated(lambda n=n: (chain(n), {}), repeats, degree=2, **extra)
            rows.append({"sweep": "dimension", "cone": cone, **row})
    return rows


def dense_sweep(sizes=(4, 5, 6, 7, 8), repeats: int = 1, cones=("sos",)) -> list[dict]:
    """The densely coupled family on its box, W of degree 2, default multipliers."""
    rows = []
    for cone in cones:
        extra = {} if cone == "sos" else {"cone": cone}
        for n in sizes:
            row = measure_isolated(lambda n=n: (dense(n), {}), repeats, degree=2, **extra)
            rows.append({"sweep": "dense", "cone": cone, **row})
    return rows


def pvtol_sweep(multiplier_degrees=(0, 2), repeats: int = 1, cones=("sos",)) -> list[dict]:
    """The PVTOL stand-in at each multiplier degree (its file fixes the rest)."""
    rows = []
    for cone in cones:
        extra = {} if cone == "sos" else {"cone": cone}
        for d in multiplier_degrees:
            row = measure_isolated(pvtol, repeats, multiplier_degree=d, **extra)
            rows.append({"sweep": "pvtol", "cone": cone, "multiplier_degree": d, **row})
    return rows


def box_chain(n: int) -> System:
    """The cubic chain on the box [-1, 1]^n (S-procedure multipliers)."""
    if n < 2:
        raise ValueError(f"the chain needs n >= 2 states, got {n}")
    x = sp.symbols(f"x1:{n + 1}")
    f = [-x[i] - x[i] ** 3 + x[i + 1] for i in range(n - 1)] + [0]
    B = [[0]] * (n - 1) + [[1]]
    box = Box(x, [-1] * n, [1] * n)
    return System(x, [sp.Symbol("u")], f, B, domain=box, name=f"boxchain{n}")


def sparsity_sweep(
    sizes=(6, 8, 10, 12), repeats: int = 1, box_sizes=(4, 5), variants=tuple(SPARSITY_VARIANTS)
) -> list[dict]:
    """The cubic chain (global, and on a box) with each of `variants` (keys of
    :data:`SPARSITY_VARIANTS`: a full W, a banded W, a banded W with chordal
    conditions)."""
    rows = []
    for family, make, ns in (("chain", chain, sizes), ("boxchain", box_chain, box_sizes)):
        for n in ns:
            for label in variants:
                extra = SPARSITY_VARIANTS[label]
                row = measure_isolated(
                    lambda n=n, make=make: (make(n), {}), repeats, degree=2, **extra
                )
                rows.append(
                    {"sweep": "sparsity", "cone": "sos", "family": family, "variant": label, **row}
                )
    return rows


def _label(r: dict) -> str:
    if r["sweep"] == "sparsity":
        return f"{r['family']}{r['states']}, {r['variant']}"
    if r["sweep"] == "degree":
        return "ccm3 box"
    if r["sweep"] == "pvtol":
        return f"pvtol_poly, mult deg {r['multiplier_degree']}"
    return f"{'chain' if r['sweep'] == 'dimension' else 'dense'}{r['states']}"


def print_table(rows: list[dict]) -> None:
    """Markdown table of sweep rows."""
    print(
        "| sweep | system | cone | states | deg W | variables | Gram blocks | equality rows "
        "| build (s) | solve (s) | verify (s) | total (s) | peak (MiB) | status | runs |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if r.get("states") is None:
            print(f"| {r['sweep']} | - | {r['cone']} | | | | | | | | | | | {r['status']} | |")
            continue
        cells = [
            "-" if r[k] is None else f"{r[k]:.3f}" for k in ("build", "solve", "verify", "total")
        ]
        print(
            f"| {r['sweep']} | {_label(r)} | {r['cone']} | {r['states']} | {r['degree']} "
            f"| {r['variables']} | {gram_summary(r['gram_blocks'])} | {r['equality_rows']} | "
            + " | ".join(cells)
            + f" | {r['peak_mib']:.0f} | {r['status']} | {r['repeats']} |",
            flush=True,
        )


def plot(rows: list[dict], path: Path) -> Path:
    """Save the degree, chain and dense sweeps side by side as a small PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("degree", "degree", "degree of W (ccm3, box [-2,2]^3)"),
        ("dimension", "states", "states n (chain, global, deg W 2)"),
        ("dense", "states", "states n (dense coupling, box, deg W 2)"),
    ]
    panels = [p for p in panels if any(r["sweep"] == p[0] for r in rows)]
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2), dpi=80, squeeze=False)
    for ax, (sweep, key, xlabel) in zip(axes[0], panels, strict=True):
        part = [r for r in rows if r["sweep"] == sweep and r.get("states") is not None]
        for cone in dict.fromkeys(r["cone"] for r in part):
            mine = [r for r in part if r["cone"] == cone]
            xs = [r[key] for r in mine]
            ys = [r["total"] if r["total"] is not None else float("nan") for r in mine]
            ax.plot(xs, ys, marker="o", label=f"total ({cone})", lw=2)
            failed = [
                (x, y) for x, y, r in zip(xs, ys, mine, strict=True) if r["status"] != "verified"
            ]
            if failed:
                ax.plot(*zip(*failed, strict=True), "rx", ms=9, label="not verified")
            if sweep != "dimension" or cone == "sos":
                for stage, marker in (("build", "s"), ("solve", "^")):
                    ys = [r[stage] if r[stage] is not None else float("nan") for r in mine]
                    ax.plot(xs, ys, marker=marker, label=f"{stage} ({cone})", lw=1, alpha=0.7)
        ax.set_yscale("log")
        ax.set_xticks(sorted({r[key] for r in part}))
        ax.set_xlabel(xlabel)
        ax.set_ylabel("seconds (median)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("sosccm synthesis time (with proof)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    """Command line: run the sweeps, print the table, save the plot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sweeps, one run each")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--plot", default=str(DEFAULT_PLOT), help="PNG path ('' for none)")
    parser.add_argument("--only", default=",".join(SWEEPS), help="comma-separated sweeps")
    parser.add_argument(
        "--cones", default=None, help="comma-separated cone kinds (default: all available)"
    )
    parser.add_argument(
        "--sparsity",
        action="store_true",
        help="also the chain with full, banded and banded + chordal W (n = 6, 8, 10, 12)",
    )
    args = parser.parse_args(argv)
    only = [s for s in args.only.split(",") if s]
    unknown = sorted(set(only) - set(SWEEPS))
    if unknown:
        parser.error(f"unknown sweep(s) {', '.join(unknown)}; choose from {', '.join(SWEEPS)}")
    repeats = args.repeats or (1 if args.quick else 3)
    heavy = args.repeats or 1
    cones = cones_available()
    if args.cones:
        wanted = tuple(c for c in args.cones.split(",") if c)
        bad = sorted(set(wanted) - set(cones))
        if bad:
            parser.error(f"unknown or unavailable cone(s) {', '.join(bad)}")
        cones = wanted
    if cones == ("sos",):
        print("note: this sosccm has no cone option; the chain sweep runs for sos only\n")
    rows = []
    if "degree" in only:
        rows += degree_sweep((2, 4) if args.quick else (2, 4, 6), repeats)
    if "dimension" in only:
        sizes = (2, 3, 4) if args.quick else tuple(range(2, 13))
        rows += dimension_sweep(sizes, repeats, cones)
    if "dense" in only:
        rows += dense_sweep((3, 4) if args.quick else (4, 5, 6, 7, 8), heavy, cones)
    if "pvtol" in only:
        rows += pvtol_sweep((0,) if args.quick else (0, 2), heavy, cones)
    if args.sparsity:
        quick = args.quick
        rows += sparsity_sweep(
            (4, 6) if quick else (6, 8, 10, 12), heavy, (3,) if quick else (4, 5)
        )
    print_table(rows)
    if args.plot:
        print(f"\nplot: {plot(rows, Path(args.plot))}")


if __name__ == "__main__":
    main()
