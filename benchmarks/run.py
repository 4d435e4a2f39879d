"""Run every sosccm benchmark and print one table.

Groups (``--only`` takes a comma-separated list of them):

``sos-small`` / ``sos``
    Matrix-SOS programs of ``bench_sos.py`` (build + Clarabel solve), W of
    degree 2 (``sos-small``) and 4, 6 (``sos``).
``ccm``
    End-to-end synthesis of ``bench_ccm.py`` (build, solve, verify).
``scaling``
    The degree and dimension sweeps of ``scaling.py`` (the full run: the
    chain n = 2 .. 12 once per Gram cone).
``scale``
    The targets of the scale issue (15): the cubic chain at n = 8, 10, 12
    with a full W and with a banded W and chordal conditions, the densely
    coupled family at n = 4 .. 8 on its box, and RobustMP's PVTOL stand-in
    (``pvtol_poly.yaml``) at its file's condition bound, at 135 and with the
    objective ``condition`` (the formulation's least condition number). The full
    run saves ``benchmarks/scaling.png`` from this group's and ``scaling``'s
    sweeps.
``verify``
    ``sosccm.verify.check`` on the synthetic certificates of
    ``bench_verify.py``.
``codegen``
    Generated metric modules of the codegen fixtures: one call of
    ``W_and_dW_dx`` and of ``M`` for one state, and ``W_and_dW_dx`` for a
    batch of 10,000 states.
``remainder``
    Rigorous remainder enclosures of ``bench_remainder.py`` (PVTOL and the
    pendulum at their fit degrees): fit + enclosure time in the build column,
    the verifier's re-derivation in the verify column.
``batch``
    The Dask sweep and Monte-Carlo benchmarks of ``bench_batch.py`` (20-point
    sweep without Dask and on 1 and 2 workers; closed loops per second).
``runtime``
    Control-step times of ``CCMController`` along a closed-loop run on the
    generated modules of ``bench_runtime.timing_cases`` (the 3- and 6-state
    chains, unverified, and the synthesised, verified ccm3; median and p99).
``tube``
    ``bench_tube.measure``: synthesis with extension tube against the same
    search without it (total "solve s"; the extra time and the re-solves in
    the label), certified beta and kappa against dense-grid suprema.

The other scripts are imported, not edited: their public functions
(``bench_sos.measure``, ``bench_verify.build_gradient_certificate``,
``bench_runtime.timing_cases`` / ``Timed``) are called with
smaller sizes here. Every time is the median over repeated runs (synthesis:
``--repeats``, one run each in ``--quick``; generated code and controller
steps: thousands of calls). numpy's BLAS is limited to one thread (small
matrices; see ``bench_runtime.py``).

Run ``python benchmarks/run.py [--quick] [--only GROUP,...] [--repeats N]``.
``--quick`` finishes in well under two minutes on a 2-core machine; it
leaves out ``batch`` unless ``--only`` names it.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import timeit  # noqa: E402
from datetime import date  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

GROUPS = (
    "sos-small",
    "sos",
    "ccm",
    "scaling",
    "scale",
    "verify",
    "codegen",
    "remainder",
    "batch",
    "runtime",
    "tube",
)
COLUMNS = (
    ("problem", 46, "<"),
    ("n", 2, ">"),
    ("deg", 3, ">"),
    ("Gram blocks", 18, "<"),
    ("eq rows", 7, ">"),
    ("build s", 7, ">"),
    ("solve s", 7, ">"),
    ("verify s", 8, ">"),
    ("peak MiB", 8, ">"),
    ("code 1x us", 10, ">"),
    ("code 10k ms", 11, ">"),
    ("step med us", 11, ">"),
    ("step p99 us", 11, ">"),
    ("status", 12, "<"),
)

__all__ = ["COLUMNS", "GROUPS", "machine_description", "main", "run_groups"]


def _version(module: str) -> str:
    try:
        return importlib.import_module(module).__version__
    except Exception:  # noqa: BLE001 - a missing optional package is just reported
        return "not installed"


def machine_description() -> str:
    """Platform, CPU count, load and the versions that matter."""
    try:
        load = "load average " + " ".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:
        load = "load average n/a"
    cpu = platform.processor() or platform.machine()
    model = _cpu_model()
    return (
        f"{date.today().isoformat()}, {platform.platform()}, {model or cpu}, "
        f"{os.cpu_count()} CPUs, {load}\n"
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"scipy {_version('scipy')}, clarabel {_version('clarabel')}, sympy {_version('sympy')}"
    )


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def _row(problem: str, **cells) -> dict:
    return {"problem": problem, **cells}


def _s(value) -> str:
    return "" if value is None else f"{value:.3f}"


# -- groups --------------------------------------------------------------------


def group_sos(degrees, repeats: int) -> list[dict]:
    """bench_sos: build (construct + compile) and Clarabel solve, each in a forked child."""
    import bench_sos
    from scaling import in_child

    rows = []
    for d in degrees:
        problem = f"sos: ccm3 contraction, W deg {d} (no verify)"
        out = in_child(lambda d=d: bench_sos.measure(d, repeats))
        if out is None:
            rows.append(_row(problem, n=3, deg=d, status="killed"))
            continue
        r, peak = out
        rows.append(
            _row(
                problem,
                n=3,
                deg=d,
                gram=", ".join(map(str, r["gram"])),
                rows=r["rows"],
                build=r["build"],
                solve=r["solve"],
                peak=peak,
                status=r["status"],
            )
        )
    return rows


def group_ccm(quick: bool, repeats: int | None) -> list[dict]:
    """bench_ccm: synthesize with verification, each case in its own forked child."""
    import bench_ccm
    from scaling import measure_isolated

    cases = [c for c in bench_ccm.CASES if c.quick] if quick else bench_ccm.CASES
    out = []
    for case in cases:
        r = measure_isolated(lambda c=case: (c.system(), c.options), repeats or case.repeats)
        out.append(_sweep_row(f"ccm: {case.label}", r, with_gap=True))
    return out


def _with_gap(status: str, optimum: dict) -> str:
    """`status`, plus the price of the proof for an optimising objective."""
    gap = optimum.get("gap") if optimum else None
    if gap is None:
        return status
    return (
        f"{status}, {optimum['quantity']} {optimum['certified_value']:.6g} (gap {100 * gap:.3g}%)"
    )


def group_remainder(quick: bool, repeats: int) -> list[dict]:
    """bench_remainder: fit + rigorous enclosure (build) and its re-derivation (verify)."""
    import bench_remainder

    systems = ("pendulum",) if quick else ("PVTOL", "pendulum")
    rows = []
    for name, degree, entries, synth, verify in bench_remainder.cost_rows(repeats, systems):
        rows.append(
            _row(
                f"remainder: {name}, fit degree {degree}, {entries} entries",
                deg=degree,
                build=synth,
                verify=verify,
                status="proved",
            )
        )
    return rows


def group_batch(quick: bool, repeats: int) -> list[dict]:
    """bench_batch: sweeps and Monte-Carlo on Dask (seconds in the solve column)."""
    import bench_batch

    rows = bench_batch.measure_sweeps(repeats, 6 if quick else 20)
    rows += bench_batch.measure_montecarlo(repeats, 8 if quick else 48)
    return [_row(f"batch: {label}", solve=seconds, status=note) for label, seconds, note in rows]


def group_scaling(quick: bool, repeats: int, sweeps: list[dict]) -> list[dict]:
    """scaling.py's degree and dimension sweeps (their raw rows go to `sweeps`)."""
    import scaling

    degrees = (2, 4) if quick else (2, 4, 6)
    # The full run covers the targets: the chain up to n = 12, once
    # per Gram cone (sos, sdsos, dsos), as plotted in scaling.png.
    sizes = (2, 3) if quick else tuple(range(2, 13))
    cones = ("sos",) if quick else scaling.cones_available()
    rows = scaling.degree_sweep(degrees, repeats) + scaling.dimension_sweep(sizes, repeats, cones)
    sweeps += rows
    out = []
    for r in rows:
        system = "ccm3 box" if r["sweep"] == "degree" else f"chain{r['states']} global"
        cone = "" if r["cone"] == "sos" else f", cone {r['cone']}"
        out.append(_sweep_row(f"scaling ({r['sweep']}): {system}, W deg {r['degree']}{cone}", r))
    return out


def group_scale(quick: bool, repeats: int, sweeps: list[dict]) -> list[dict]:
    """The scale issue's targets (the dense rows also go to `sweeps`, for the plot).

    One run each for the dense family and PVTOL (minutes per run in the
    full mode); the chain rows take `repeats` runs.
    """
    import scaling

    variants = ("full W", "banded W + chordal")
    chains = scaling.sparsity_sweep(
        (6,) if quick else (8, 10, 12), repeats, box_sizes=(), variants=variants
    )
    dense = scaling.dense_sweep((3,) if quick else (4, 5, 6, 7, 8), 1)
    sweeps += dense
    out = [_sweep_row(f"scale: chain{r['states']} global, {r['variant']}", r) for r in chains] + [
        _sweep_row(f"scale: dense{r['states']} box [-1,1]^n, W deg 2", r, with_gap=True)
        for r in dense
    ]
    if quick:
        return out  # the PVTOL stand-in takes about a minute per run
    # The file's bound, a bound above the formulation's least condition
    # number, and that least condition number itself (objective condition).
    for label, extra in (
        ("file's max_condition 132.8", {}),
        ("max_condition 135", {"max_condition": 135.0}),
        ("objective condition", {"objective": "condition", "max_condition": None}),
    ):
        r = scaling.measure_isolated(scaling.pvtol, 1, multiplier_degree=2, **extra)
        out.append(_sweep_row(f"scale: PVTOL stand-in, lambda 0.83, {label}", r, with_gap=True))
    return out


def _sweep_row(problem: str, r: dict, with_gap: bool = False) -> dict:
    """A table row from a row of :func:`scaling.measure_isolated` (`with_gap`: the
    status also gives the price of the proof, :func:`_with_gap`)."""
    from bench_ccm import gram_summary

    return _row(
        problem,
        n=r["states"],
        deg=r.get("degree"),
        gram=gram_summary(r.get("gram_blocks") or []),
        rows=r.get("equality_rows"),
        build=r.get("build"),
        solve=r.get("solve"),
        verify=r.get("verify"),
        peak=r.get("peak_mib"),
        status=_with_gap(r["status"], r.get("optimum", {})) if with_gap else r["status"],
    )


def group_verify(quick: bool, repeats: int) -> list[dict]:
    """bench_verify: check() of synthetic certificates, from the file."""
    from bench_verify import build_gradient_certificate

    from sosccm.certificate import save_certificate
    from sosccm.verify import check

    cases = [(2, 3), (3, 2)] if quick else [(2, 3), (3, 2), (4, 2), (3, 3), (3, 4)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, D in cases:
            cert = build_gradient_certificate(n, D)
            path = Path(tmp) / f"{cert.name}.cert.json"
            save_certificate(cert, path)
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                report = check(path)
                times.append(time.perf_counter() - start)
            c = report.constraint("contraction")
            rows.append(
                _row(
                    f"verify: synthetic gradient certificate, n={n}, deg {2 * D}",
                    n=n,
                    deg=2 * D,
                    gram=f"{c.gram_size} (contraction)",
                    verify=statistics.median(times),
                    status="proved" if report.proved else "not proved",
                )
            )
    return rows


def _load_module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _per_call(call, number: int, repeat: int) -> float:
    return statistics.median(timeit.repeat(call, number=number, repeat=repeat)) / number


def group_codegen(quick: bool) -> list[dict]:
    """Generated modules of the codegen fixtures: per-call times."""
    from sosccm.certificate import load_certificate
    from sosccm.codegen import write_metric_module

    fx = _load_module(ROOT / "tests" / "codegen" / "codegen_fixtures.py", "codegen_fixtures")
    number, repeat = (300, 7) if quick else (2000, 15)
    rng = np.random.default_rng(0)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for label, build in (("3-state", fx.three_state_rho), ("6-state", fx.six_state_rho)):
            path = write_metric_module(load_certificate(build()), folder)
            mod = _load_module(path, path.stem)
            lower, upper = np.array(mod.DOMAIN["lower"]), np.array(mod.DOMAIN["upper"])
            one = (lower + upper) / 2 + 0.1 * (upper - lower) * rng.random(mod.NSTATES)
            many = lower + (upper - lower) * rng.random((10_000, mod.NSTATES))
            for fname in ("W_and_dW_dx", "M"):
                fn = getattr(mod, fname)
                t1 = _per_call(lambda fn=fn, x=one: fn(x), number, repeat)
                tn = _per_call(lambda fn=fn, x=many: fn(x), 1 if quick else 3, 3 if quick else 9)
                rows.append(
                    _row(
                        f"codegen: {label} fixture W, {fname}",
                        n=mod.NSTATES,
                        deg=4,  # both fixtures have W of degree 4
                        code1=t1 * 1e6,
                        coden=tn * 1e3,
                        status="ok",
                    )
                )
    return rows


def group_runtime(quick: bool) -> list[dict]:
    """Controller step times along a closed-loop run (bench_runtime.timing_cases)."""
    import bench_runtime as br

    horizon = 2.0 if quick else br.T_END
    timepts = np.arange(0, horizon + 1e-9, br.DT)
    rows = []
    for name, metric, ref, x0 in br.timing_cases(timepts):
        kind = "verified" if metric.VERIFIED else "unverified"
        modes = ("geodesic", "line", "min_norm")
        times = br.step_times(
            metric, [(mode, {}) for mode in modes], ref, x0, timepts, 1 if quick else br.REPEATS
        )
        for mode, (med, p99, _, _, count) in zip(modes, times, strict=True):
            rows.append(
                _row(
                    f"runtime: {name} ({kind} module), {mode}, dt {br.DT}",
                    n=metric.NSTATES,
                    med=float(med),
                    p99=float(p99),
                    status=f"{count} steps",
                )
            )
    return rows


def group_tube(quick: bool) -> list[dict]:
    """bench_tube: synthesis with extension tube; certified vs sampled constants."""
    import bench_tube

    cases = [c for c in bench_tube.CASES if c.quick] if quick else bench_tube.CASES
    out = []
    for r in bench_tube.measure(cases):
        ratios = ""
        if "beta" in r:
            ratios = f", beta/sampled {r['beta'] / r['beta_sampled']:.4f}"
            if "kappa" in r:  # absent for a form without rho (bperp)
                ratios += f", kappa/sampled {r['kappa'] / r['kappa_sampled']:.4f}"
        out.append(
            _row(
                f"tube: {r['label']} (+{r['total_with'] - r['total_without']:.2f} s, "
                f"re-solves {r['extension']:.2f} s{ratios})",
                solve=r["total_with"],
                status=r["status"],
            )
        )
    return out


def run_groups(groups, quick: bool, repeats: int | None) -> list[dict]:
    """Rows of every group in `groups`, in the order of :data:`GROUPS`."""
    synth_repeats = repeats or (1 if quick else 3)
    rows: list[dict] = []
    sweeps: list[dict] = []  # raw rows of scaling.py's sweeps, for the plot
    for group in GROUPS:
        if group not in groups:
            continue
        start = time.perf_counter()
        if group == "sos-small":
            rows += group_sos((2,), synth_repeats)
        elif group == "sos":
            rows += group_sos((4,) if quick else (4, 6), synth_repeats)
        elif group == "ccm":
            rows += group_ccm(quick, repeats or (1 if quick else None))
        elif group == "scaling":
            rows += group_scaling(quick, synth_repeats, sweeps)
        elif group == "scale":
            rows += group_scale(quick, synth_repeats, sweeps)
        elif group == "verify":
            rows += group_verify(quick, repeats or (1 if quick else 5))
        elif group == "codegen":
            rows += group_codegen(quick)
        elif group == "remainder":
            rows += group_remainder(quick, repeats or (1 if quick else 3))
        elif group == "batch":
            rows += group_batch(quick, repeats or (1 if quick else 3))
        elif group == "runtime":
            rows += group_runtime(quick)
        elif group == "tube":
            rows += group_tube(quick)
        print(f"# {group}: {time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
    if sweeps and not quick:
        import scaling

        scaling.plot(sweeps, scaling.DEFAULT_PLOT)
    return rows


def format_table(rows: list[dict]) -> str:
    """Fixed-width table of `rows` (blank cells: not measured)."""
    keys = (
        "problem",
        "n",
        "deg",
        "gram",
        "rows",
        "build",
        "solve",
        "verify",
        "peak",
        "code1",
        "coden",
        "med",
        "p99",
        "status",
    )
    formats = {
        "build": _s,
        "solve": _s,
        "verify": _s,
        "peak": lambda v: "" if v is None else f"{v:.0f}",
        "code1": lambda v: "" if v is None else f"{v:.1f}",
        "coden": lambda v: "" if v is None else f"{v:.2f}",
        "med": lambda v: "" if v is None else f"{v:.0f}",
        "p99": lambda v: "" if v is None else f"{v:.0f}",
    }
    widths = (
        [
            max(w, *(len(str(formats.get(k, str)(r.get(k)) or "")) for r in rows))
            for k, (_, w, _) in zip(keys, COLUMNS, strict=True)
        ]
        if rows
        else [w for _, w, _ in COLUMNS]
    )
    head = "  ".join(
        f"{title:{align}{width}}" for (title, _, align), width in zip(COLUMNS, widths, strict=True)
    )
    head = head.rstrip()
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = []
        for key, (_, _, align), width in zip(keys, COLUMNS, widths, strict=True):
            value = r.get(key)
            text = "" if value is None else formats.get(key, str)(value)
            cells.append(f"{text:{align}{width}}")
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines)


def main(argv=None) -> None:
    """Command line: run the groups, print the machine and the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes (under 2 minutes)")
    parser.add_argument("--only", default=None, help="comma-separated groups: " + ", ".join(GROUPS))
    parser.add_argument("--repeats", type=int, default=None, help="synthesis runs per problem")
    args = parser.parse_args(argv)
    if args.only is not None:
        groups = tuple(g.strip() for g in args.only.split(","))
    elif args.quick:
        # Starting Dask clusters alone takes longer than the rest of --quick.
        groups = tuple(g for g in GROUPS if g != "batch")
        print(
            "# batch: not in --quick (it starts Dask clusters); use --only batch", file=sys.stderr
        )
    else:
        groups = GROUPS
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown:
        parser.error(f"unknown group(s) {', '.join(unknown)}; choose from {', '.join(GROUPS)}")
    start = time.perf_counter()
    rows = run_groups(groups, args.quick, args.repeats)
    print(machine_description())
    mode = "quick" if args.quick else "full"
    print(
        f"mode {mode}, groups {','.join(g for g in GROUPS if g in groups)}, "
        f"wall time {time.perf_counter() - start:.1f} s\n"
    )
    print(format_table(rows))
    print(
        "\nn states; deg = degree of W; Gram blocks as size x count; times are medians "
        "(synthesis over runs, code and steps over many calls); code = generated module "
        "call for 1 state [us] and for 10,000 states [ms]; step = controller step [us]."
    )


if __name__ == "__main__":
    main()
