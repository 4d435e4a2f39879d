"""The sub-commands: synth, verify, simulate, export.

Each returns the exit status: 0 success (a verified metric, a proved
certificate), 1 an honest negative answer (infeasible, not proved), 2
unusable input. Errors a user can cause are raised as :class:`UsageError`
and printed by :func:`sosccm.cli.main` as one line.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sosccm.codegen import load_metric_module
from sosccm.errors import CertificateError, SOSCCMError
from sosccm.limits import MAX_LIST_LENGTH, MAX_MAGNITUDE, MAX_SIMULATION_STEPS

from . import _io

__all__ = ["UsageError", "synth", "verify", "simulate", "export"]


class UsageError(Exception):
    """Bad input the user can fix: printed as one line, exit status 2."""


def _prepare_outdir(path: str) -> Path:
    outdir = Path(path)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(
            f"{path}: cannot create the output directory: {exc.strerror or exc}"
        ) from None
    if not outdir.is_dir() or not os.access(outdir, os.W_OK | os.X_OK):
        raise UsageError(f"{path}: output directory is not writable")
    return outdir


# --------------------------------------------------------------------------
# synth


def _solve(spec, args, progress):
    from sosccm.ccm import synthesize

    options = spec.to_options()
    # On a terminal, Clarabel's own log (parsed, never shown) drives the live line.
    iterations = progress.live and not args.solver_log and options.solver == "clarabel"
    if args.solver_log or iterations:
        options = spec.to_options(solver_options={**options.solver_options, "verbose": True})
    search = options.lam_search
    if search is not None:
        progress(
            f"{spec.name}: bisecting on lambda in ({search.lower:g}, {search.upper:g}], "
            f"tol {search.tol:g}, with {options.solver}"
        )
        progress.note(SEARCH_TABLE_HEADER)
    else:
        progress(
            f"{spec.name}: building and solving the SOS program with {options.solver} "
            f"(lambda = {options.lam:g}), then verifying"
        )
    start, steps = time.perf_counter(), []

    def on_step(step: dict[str, Any]) -> None:
        steps.append(step)
        progress.note(search_table_row(len(steps), step, time.perf_counter() - start))

    log = _io.solver_iterations(progress) if iterations else _io.stdout_to_stderr(args.solver_log)
    with log:
        return synthesize(spec.to_system(), options, progress=on_step)


#: The header of the step table of a rate search (progress lines).
SEARCH_TABLE_HEADER = f"  {'step':>4}  {'lambda':>10}  {'status':<12}  {'solve':>8}  {'elapsed':>8}"


def search_table_row(index: int, step: dict[str, Any], elapsed: float) -> str:
    """One row of the step table: step number, rate, verdict, solve and elapsed seconds."""
    solve = step.get("solve")
    solve_text = "-" if solve is None else f"{solve:.2f} s"
    return (
        f"  {index:>4}  {step['lambda']:>10.6g}  {step['status']:<12}  {solve_text:>8}  "
        f"{elapsed:>6.1f} s"
    )


def _summary(spec, result) -> dict[str, Any]:
    summary = {
        "command": "synth",
        "name": spec.name,
        "verdict": str(result.status),
        "verified": result.verified,
        "message": result.message,
        "form": result.options.form,
        "lambda": result.lam,
        "eps": result.eps,
        "alpha1": result.alpha1,
        "alpha2": result.alpha2,
        "condition_number": result.condition_number,
        "optimum": result.optimum or None,
        "warnings": result.warnings,
        "sizes": result.sizes,
        "times": result.times,
        "solver": result.solver,
        "files": {},
    }
    if result.search:
        summary["search"] = result.search
    return summary


def _files(outputs) -> dict[str, Any]:
    return {
        "directory": str(outputs.directory),
        "certificate": str(outputs.certificate),
        "module": str(outputs.module),
        "report": str(outputs.report),
        "plots": [str(p) for p in outputs.plots],
    }


def _human(summary: dict[str, Any]) -> str:
    lines = [f"{summary['name']}: {summary['verdict'].upper()} - {summary['message']}"]
    if summary["verdict"] in ("verified", "unverified"):
        a2 = summary.get("alpha2")
        lines.append(
            f"  lambda = {summary['lambda']:.6g}, alpha1 = {summary['alpha1']:.6g}, "
            f"alpha2 = {'unbounded' if a2 is None else f'{a2:.6g}'}, eps = {summary['eps']:.3g}"
        )
    if summary.get("price"):
        lines.append(f"  {summary['price']}")
    sizes = summary.get("sizes") or {}
    if sizes:
        lines.append(
            f"  sizes: {sizes.get('variables')} variables, Gram blocks {sizes.get('gram_blocks')}, "
            f"{sizes.get('equality_rows')} equality rows"
        )
    times = dict(summary.get("times") or {})
    steps = (summary.get("search") or {}).get("steps") or []
    if steps:
        # The build/solve/verify times are those of the step that was shipped;
        # the search as a whole is what the user waited for.
        solves = sum(step.get("solve") or 0.0 for step in steps)
        lines.append(
            f"  search: {len(steps)} step{'s' * (len(steps) != 1)} in {times.pop('total', float('nan')):.3f} s "
            f"(solves {solves:.3f} s in all); best lambda = {summary['lambda']:.6g}"
        )
        command = times.pop("command", None)
        lines.append(
            "  times of the shipped step: " + ", ".join(f"{k} {v:.3f} s" for k, v in times.items())
        )
        if command is not None:
            lines.append(f"  total time of the command: {command:.3f} s")
    elif times:
        lines.append("  times: " + ", ".join(f"{k} {v:.3f} s" for k, v in times.items()))
    lines += [f"  warning: {w}" for w in summary.get("warnings") or ()]
    files = summary.get("files") or {}
    for what in ("certificate", "module", "report"):
        if what in files:
            lines.append(f"  wrote {what}: {files[what]}")
    for plot in files.get("plots", ()):
        lines.append(f"  wrote plot: {plot}")
    return "\n".join(lines)


def _head(path: str, size: int = 4096) -> str:
    """The first `size` bytes of a regular file as text ("" otherwise).

    Only for the hint of a refusal: a FIFO, a device or a directory is never
    opened (opening a FIFO blocks until a writer appears), and the file is
    opened without following a FIFO swapped in after the check.
    """
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return ""
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError:
        return ""
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return ""
        return os.read(fd, size).decode("utf-8", errors="replace")
    except OSError:
        return ""
    finally:
        os.close(fd)


def looks_like_certificate(path: str) -> bool:
    """Whether `path` is named or starts like a certificate file (a JSON object with its keys)."""
    head = _head(path)
    keys = ('"constraints"', '"sha256"', '"format"', '"metric"')
    return os.path.basename(path).lower().endswith(".cert.json") or (
        head.lstrip().startswith("{") and any(key in head for key in keys)
    )


def looks_like_system_file(path: str) -> bool:
    """Whether `path` is named or starts like a YAML system file."""
    name = os.path.basename(path).lower()
    head = _head(path)
    return name.endswith((".yaml", ".yml")) or (
        not head.lstrip().startswith("{")
        and re.search(r"^(states|dynamics)\s*:", head, re.MULTILINE) is not None
    )


def synth(args, progress: _io.Progress) -> int:
    """``sosccm synth``: find, prove and ship a metric."""
    from sosccm.pipeline import OutputDirectoryError, write_outputs
    from sosccm.systemfile import apply_overrides, load_system_file

    try:
        spec = load_system_file(args.system)
    except SOSCCMError as exc:
        if looks_like_certificate(args.system):
            raise UsageError(
                f"{exc} (this looks like a certificate, not a system file: use "
                f"'sosccm verify {args.system}' to check it, or 'sosccm export' to use it)"
            ) from None
        raise
    spec = apply_overrides(spec, args.set or ())
    output = f"out/{spec.name}" if args.output is None else args.output
    if not output:
        raise UsageError("-o: the output directory is empty text; name a directory")
    start = time.perf_counter()
    result = _solve(spec, args, progress)
    summary = _summary(spec, result)
    summary["price"] = result.price_of_proof()
    has_metric = result.W is not None and result.certificate is not None
    if result.verified or (args.unverified and has_metric):
        try:
            outputs = write_outputs(
                result,
                output,
                simulation=spec.simulation,
                unverified=args.unverified,
                progress=progress,
                units=spec.units,
            )
        except OutputDirectoryError as exc:
            raise UsageError(str(exc)) from None
        if result.verified and outputs.certificate is None:
            summary["verdict"], summary["verified"] = "unverified", False
            summary["message"] = (
                "the certificate as written could not be re-proved; nothing written"
            )
        elif outputs.certificate is not None:
            summary["files"] = _files(outputs)
    elif has_metric:
        summary["message"] += (
            " (no files written; pass --unverified to write them labelled unverified)"
        )
    summary["times"] = dict(summary["times"], command=time.perf_counter() - start)
    _io.emit(args, summary, _human(summary), progress)
    return 0 if summary["verified"] else 1


# --------------------------------------------------------------------------
# verify


def _read_certificate(path: str):
    """The JSON document of a certificate file, read once (checked, bounded).

    verify and export use this one document for every later step, so the
    file is opened once: no second read can see a different file.
    """
    from sosccm.certificate import read_document

    try:
        return read_document(path)
    except CertificateError as exc:
        if looks_like_system_file(path):
            raise UsageError(
                f"{exc} (this is a system file, not a certificate: use 'sosccm synth {path}' "
                "to find and prove a metric for it)"
            ) from None
        raise UsageError(str(exc)) from None


def verify(args, progress: _io.Progress) -> int:
    """``sosccm verify``: the independent check of a certificate file (and of a module)."""
    from sosccm.verify import check

    module = getattr(args, "module", None)
    if module is not None and not os.path.isfile(module):
        raise UsageError(f"{module}: no such metric module (or not a regular file)")
    doc = _read_certificate(args.certificate)
    progress(f"verifying {args.certificate}")
    try:
        report = check(doc)
    except CertificateError as exc:
        raise UsageError(f"{args.certificate}: {exc}") from None
    summary = {"command": "verify", "certificate": args.certificate, **verify_fields(report)}
    if module is not None:
        progress.close()
        return _verify_module(args, doc, report, summary)
    _io.emit(args, summary, report.summary(), progress)
    return 0 if report.proved else 1


def verify_fields(report) -> dict[str, Any]:
    """The verification report under the names every command's JSON uses.

    ``verified`` (the proof succeeded) and ``times`` (seconds per phase), as
    in the summaries of synth, simulate and export; the library's
    ``VerificationReport.to_dict`` says ``proved`` and ``time``.
    """
    fields = report.to_dict()
    proved, seconds = fields.pop("proved"), fields.pop("time")
    return {"verified": proved, **fields, "times": {"verify": seconds}}


def _verify_module(args, doc, report, summary: dict[str, Any]) -> int:
    """``--module``: is the file, byte for byte, the module generated from the certificate?

    The module is read, never imported. Exit 0 when the certificate is
    proved and the file matches, 1 when it is not proved or the file differs.
    """
    from sosccm.certificate import load_certificate
    from sosccm.codegen import compare_metric_module

    try:
        cert = load_certificate(doc)
        match = compare_metric_module(cert, report, args.module)
    except CertificateError as exc:
        raise UsageError(f"{args.certificate}: {exc}") from None
    summary["module"] = {
        "path": args.module,
        "matches": match.matches,
        "labelled_verified": match.labelled_verified,
        "difference": match.difference,
    }
    if not match.matches:
        verdict = f"{args.module}: DOES NOT MATCH the certificate: {match.difference}"
    elif not report.proved:
        verdict = f"{args.module}: matches the certificate, which is NOT proved"
    elif match.labelled_verified:
        verdict = f"{args.module}: MATCHES the proved certificate (VERIFIED = True)"
    else:
        verdict = (
            f"{args.module}: MATCHES the proved certificate, but was generated without the "
            "proof (VERIFIED = False); regenerate it to label it verified"
        )
    _io.emit(args, summary, report.summary() + "\n" + verdict)
    return 0 if report.proved and match.matches else 1


# --------------------------------------------------------------------------
# simulate


def _load_module(path: str):
    if not os.path.isfile(path):
        raise UsageError(f"{path}: no such metric module")
    try:
        return load_metric_module(path)
    except (ImportError, SyntaxError) as exc:
        raise UsageError(f"{path}: cannot import the metric module: {exc}") from None


def _parse_x0(items: list[str] | None, n: int):
    if not items:
        return None
    if len(items) > MAX_LIST_LENGTH:
        raise UsageError(f"--x0: {len(items)} initial states; the limit is {MAX_LIST_LENGTH}")
    states = []
    for item in items:
        try:
            values = [float(v) for v in item.replace(",", " ").split()]
        except ValueError:
            raise UsageError(f"--x0 {item!r}: expected {n} numbers separated by commas") from None
        if len(values) != n:
            raise UsageError(f"--x0 {item!r}: expected {n} numbers, found {len(values)}")
        if not all(abs(v) <= MAX_MAGNITUDE for v in values):  # False for NaN too
            raise UsageError(f"--x0 {item!r}: entries must be finite, at most {MAX_MAGNITUDE:g}")
        states.append(values)
    return states


def _check_simulation_time(horizon: float, dt: float | None, runs: int) -> None:
    """The limits of simulation.horizon and simulation.dt in system files (sosccm.limits)."""
    if not 0 < horizon <= MAX_MAGNITUDE:
        raise UsageError(f"--horizon must be in (0, {MAX_MAGNITUDE:g}], found {horizon}")
    if dt is None:
        return
    if not 0 < dt < horizon:
        raise UsageError(f"--dt must be positive and below the horizon {horizon:g}, found {dt}")
    if runs * horizon / dt > MAX_SIMULATION_STEPS:
        raise UsageError(
            f"--dt {dt:g}: {runs} run(s) of {horizon / dt:.3g} control steps; the limit is "
            f"{MAX_SIMULATION_STEPS} in all"
        )


def simulate(args, progress: _io.Progress) -> int:
    """``sosccm simulate``: closed loop with the runtime controller."""
    from sosccm.report import plot_simulations, run_simulations

    metric = _load_module(args.module)
    x0s = _parse_x0(args.x0, metric.NSTATES)
    # Without --x0 the report's default_initial_states gives three runs.
    _check_simulation_time(args.horizon, args.dt, len(x0s) if x0s else 3)
    modes = tuple(getattr(metric, "CONTROLLER_MODES", ()))
    if args.mode is not None and args.mode not in modes:
        from sosccm.runtime import unsupported_mode

        raise UsageError(f"--mode {args.mode}: {unsupported_mode(metric, args.mode)}")
    out = Path(args.output or simulation_plot_path(args.module))
    if not out.parent.is_dir() or not os.access(out.parent, os.W_OK):
        raise UsageError(f"{out}: the directory does not exist or is not writable")
    if getattr(args, "disturbance_bound", None) is not None:
        return _simulate_tube(args, metric, x0s, out, progress)
    progress(f"simulating {len(x0s) if x0s else 'default'} initial state(s) for {args.horizon:g} s")
    results, failures, target = run_simulations(metric, x0s, args.horizon, args.dt, args.mode)
    plot_simulations(metric, results, out, target)
    runs = [_run_summary(metric, res) for res in results]
    summary = {
        "command": "simulate",
        "module": args.module,
        "verified": bool(metric.VERIFIED),
        "target": target,
        "plot": str(out),
        "runs": runs,
        "failures": failures,
    }
    lines = [f"{args.module}: tracking {target} (VERIFIED = {metric.VERIFIED})"]
    for r in runs:
        lines.append(
            f"  from {r['x0']}: error {r['initial_error']:.3g} -> {r['final_error']:.3g}; "
            f"{_steps_line(r)}"
        )
        lines += [f"    fallback ({k}x): {reason}" for reason, k in r["fallback_reasons"].items()]
    lines += [f"  FAILED {line}" for line in failures]
    lines.append(f"  wrote plot: {out}")
    _io.emit(args, summary, "\n".join(lines), progress)
    if not args.quiet:
        for k, r in enumerate(runs, 1):
            if r["outside_domain_steps"] or r["fallbacks"]:
                print(
                    f"sosccm: warning: run {k} from {r['x0']}: {_steps_line(r)}; "
                    "the CCM guarantee does not apply at those steps (shaded in the plot)",
                    file=sys.stderr,
                )
    return 1 if failures else 0


def _simulate_tube(args, metric, x0s, out: Path, progress: _io.Progress) -> int:
    """``simulate --disturbance-bound W_MAX``: closed loops against the certified tube."""
    from sosccm.runtime.tube import KINDS, TUBE_MODES
    from sosccm.tube_report import default_tube_mode, has_tube, plot_tube, run_tube_checks

    w_max = args.disturbance_bound
    if not has_tube(metric):
        raise UsageError(f"{args.module}: the module carries no certified tube (extension tube)")
    if not 0 <= w_max <= MAX_MAGNITUDE:
        raise UsageError(f"--disturbance-bound must be in [0, {MAX_MAGNITUDE:g}], found {w_max}")
    mode = args.mode or default_tube_mode(metric)
    if mode not in TUBE_MODES:
        raise UsageError(
            f"--disturbance-bound: the tube is certified for the modes {', '.join(TUBE_MODES)} "
            f"(the feedbacks that enforce the geodesic energy decrease), not {mode}"
        )
    kinds = {"both": ("adversarial", "random"), "all": KINDS}.get(
        args.disturbance, (args.disturbance,)
    )
    progress(f"simulating |w| <= {w_max:g} ({', '.join(kinds)}, {mode}) for {args.horizon:g} s")
    checks, failures = run_tube_checks(
        metric, w_max, args.horizon, args.dt, kinds, mode=mode, x0s=x0s
    )
    if checks:
        plot_tube(metric, checks, out)
    runs = [
        {
            "kind": c.kind,
            "x0": c.result.states[0].tolist(),
            "inside": c.inside,
            "distance_fraction": c.fraction,
            "error_fraction": c.error_fraction,
            "max_error": float(c.error.max()),
            "max_control_deviation": float(c.control_deviation.max()),
        }
        for c in checks
    ]
    summary = {
        "command": "simulate",
        "module": args.module,
        "verified": bool(metric.VERIFIED),
        "disturbance_bound": w_max,
        "mode": mode,
        "tube_radius": metric.tube_radius(w_max),
        "state_tube_radii": [float(r) for r in metric.state_tube_radii(w_max)],
        # None: the certificate claims no control bound (a form without rho).
        "control_bound": metric.control_bound(w_max) if hasattr(metric, "control_bound") else None,
        "plot": str(out) if checks else None,
        "runs": runs,
        "failures": failures,
    }
    lines = [
        f"{args.module}: |w| <= {w_max:g}, certified tube radius {summary['tube_radius']:.4g} "
        f"(per state {', '.join(f'{r:.4g}' for r in summary['state_tube_radii'])}), "
        + (
            "no control bound (the form has no rho)"
            if summary["control_bound"] is None
            else f"control bound {summary['control_bound']:.4g}"
        )
        + f" (VERIFIED = {metric.VERIFIED})"
    ]
    lines += [
        f"  {r['kind']} from {r['x0']}: {'inside' if r['inside'] else 'OUTSIDE'} the tube, "
        f"max d / bound {r['distance_fraction']:.3f}, max error / radius {r['error_fraction']:.3f}"
        for r in runs
    ]
    lines += [f"  FAILED {line}" for line in failures]
    if checks:
        lines.append(f"  wrote plot: {out}")
    _io.emit(args, summary, "\n".join(lines), progress)
    return 0 if all(r["inside"] for r in runs) and not failures else 1


def simulation_plot_path(module: str | os.PathLike[str]) -> Path:
    """``<name>_simulation.png`` beside ``<name>_metric.py``: the file name synth uses."""
    path = Path(module)
    stem = path.stem.removesuffix("_metric") or path.stem
    return path.with_name(f"{stem}_simulation.png")


def _run_summary(metric, res) -> dict[str, Any]:
    """The JSON record of one closed-loop run: errors and the per-step flags, counted.

    Without a controller (no inputs) the flags are the states' (and the
    reference's) membership of the domain (``sosccm.report.guarantee_flags``).
    """
    from sosccm.report import guarantee_flags

    guaranteed = guarantee_flags(metric, res)
    controlled = any(d is not None for d in res.diagnostics)
    return {
        "x0": res.states[0].tolist(),
        "initial_error": float(res.tracking_error[0]),
        "final_error": float(res.tracking_error[-1]),
        "steps": int(res.timepts.size),
        "outside_domain_steps": res.outside_domain_count
        if controlled
        else int((~guaranteed).sum()),
        "fallbacks": res.fallback_count,
        "unguaranteed_steps": int((~guaranteed).sum()),
        "fallback_reasons": res.fallback_reasons(),
    }


def _steps_line(run: dict[str, Any]) -> str:
    return (
        f"{run['outside_domain_steps']} of {run['steps']} steps outside the certified domain, "
        f"{run['fallbacks']} fallback(s)"
    )


# --------------------------------------------------------------------------
# export


def _runtime_dir() -> Path:
    import sosccm.runtime

    return Path(sosccm.runtime.__file__).parent


def _export_directory(args) -> str:
    """The bundle's directory: the positional DIR or ``--standalone DIR`` (not two different)."""
    given = [d for d in (args.directory, args.standalone) if d is not None]
    if not given:
        raise UsageError("export: name the output directory: sosccm export CERT.json DIR")
    if len(given) == 2 and given[0] != given[1]:
        raise UsageError(
            f"export: two output directories, {given[0]!r} and --standalone {given[1]!r}; give one"
        )
    return given[0]


def export(args, progress: _io.Progress) -> int:
    """``sosccm export --standalone``: module plus a copy of the runtime."""
    from sosccm._files import atomic_write_text
    from sosccm.certificate import load_certificate
    from sosccm.codegen import generate_metric_module, module_name
    from sosccm.pipeline import replace_directory
    from sosccm.verify import check

    directory = _export_directory(args)
    doc = _read_certificate(args.certificate)
    try:
        cert = load_certificate(doc)
        progress(f"verifying {args.certificate}")
        report = check(doc)
    except CertificateError as exc:
        raise UsageError(f"{args.certificate}: {exc}") from None
    if not report.proved and not args.unverified:
        summary = {"command": "export", "verified": False, "message": report.message, "files": {}}
        text = (
            report.summary() + "\nnot proved: nothing exported (pass --unverified to export anyway)"
        )
        _io.emit(args, summary, text, progress)
        return 1
    try:
        source = generate_metric_module(cert, report)  # refuses hostile values before any write
    except CertificateError as exc:
        raise UsageError(f"{args.certificate}: {exc}") from None
    outdir = _prepare_outdir(directory)
    module = outdir / f"{module_name(cert)}.py"
    atomic_write_text(module, source)
    # The runtime imports only relative modules and numpy, so a plain copy
    # under a new top-level name works; built in a temporary sibling and
    # moved into place so an interrupted export leaves no half package.
    build = Path(tempfile.mkdtemp(prefix=".sosccm_runtime.", dir=outdir))
    try:
        for source in sorted(_runtime_dir().glob("*.py")):
            shutil.copyfile(source, build / source.name)
        os.chmod(build, 0o755)
        replace_directory(build, outdir / "sosccm_runtime")
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    summary = {
        "command": "export",
        "verified": bool(report.proved),
        "files": {"module": str(module), "runtime": str(outdir / "sosccm_runtime")},
    }
    text = "\n".join(
        [f"{args.certificate}: {'PROVED' if report.proved else 'NOT PROVED'}"]
        + [f"  wrote {k}: {v}" for k, v in summary["files"].items()]
        + [f"  use: from sosccm_runtime import CCMController; import {module.stem}"]
    )
    _io.emit(args, summary, text, progress)
    return 0 if report.proved else 1
