"""Benchmark of synthesis with proofs for TRUE trigonometric models (issue 14).

For each system file with sin/cos dynamics (``examples/systems/
pendulum_true.yaml``, ``examples/systems/pvtol.yaml`` (proved: lambda 0.7,
condition <= 200), ``benchmarks/pvtol_true.yaml`` (RobustMP's 0.83 /
132.8, not proved), ``examples/systems/quadrotor.yaml`` (proved: lambda
1.29, condition <= 150 on |roll|, |pitch| <= pi/12), ``benchmarks/
quadrotor_true.yaml`` (RobustMP's box |roll|, |pitch| <= pi/3, not proved);
optional overrides
``key=value`` of the metric options), in a
forked child process so that its peak resident memory is its own:

* remainder: fitting and enclosing ``d``, ``D`` (``System.model.seconds``);
* build, solve, verify: as :func:`sosccm.ccm.synthesize` reports them
  (verify includes the remainder re-derivation);
* remainder check: :func:`sosccm.verify.remainder.check_remainders` alone on
  the certificate (the verifier's share for the true model);
* Gram blocks, status, proved lambda and condition number ``alpha2 /
  alpha1`` next to RobustMP's 0.83 / 132.8 for PVTOL, and the remainder
  margin ``sum_k d_k g_k + 2 D_norm alpha2`` the form's condition carried.

Medians over repeats. Run ``python benchmarks/bench_trig.py [--repeats N]
[--only pendulum_true,pvtol,pvtol_true,quadrotor,quadrotor_true] [--set pvtol_true:lam=0.4 ...]``; the
remainder's rate shift is ``--set pvtol_true:rate_shift=0.01``.
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import statistics
import time
from fractions import Fraction
from pathlib import Path

__all__ = ["CASES", "main", "run_case"]

ROOT = Path(__file__).resolve().parents[1]
# name -> (system file, metric option overrides)
FILES = {
    "pendulum_true": ROOT / "examples" / "systems" / "pendulum_true.yaml",
    "pvtol": ROOT / "examples" / "systems" / "pvtol.yaml",
    "pvtol_true": ROOT / "benchmarks" / "pvtol_true.yaml",
    "quadrotor": ROOT / "examples" / "systems" / "quadrotor.yaml",
    "quadrotor_true": ROOT / "benchmarks" / "quadrotor_true.yaml",
}
# quadrotor_true is not in the default run: its program at the shipped
# settings is refused a priori in seconds, and the larger ones that are not
# refused take more than 20 minutes (benchmarks/README.md, "Quadrotor").
CASES: dict[str, dict] = {"pendulum_true": {}, "pvtol": {}, "pvtol_true": {}, "quadrotor": {}}
OPTIONAL: dict[str, dict] = {"quadrotor_true": {}}
ROBUSTMP = {
    "pvtol": (0.83, 132.8),
    "pvtol_true": (0.83, 132.8),
    "quadrotor": (1.29, 150),
    "quadrotor_true": (1.29, 150),
}


def run_case(name: str, overrides: dict) -> dict:
    """One synthesis of an example, with its timings and sizes (in this process)."""
    from sosccm.ccm import synthesize
    from sosccm.certificate.extensions.remainder import remainder_margin
    from sosccm.systemfile import load_system_file
    from sosccm.verify.remainder import check_remainders

    spec = load_system_file(FILES[name])
    start = time.perf_counter()
    system = spec.to_system()
    remainder = system.model.seconds
    result = synthesize(system, spec.to_options(**overrides))
    row = {
        "status": str(result.status.value if hasattr(result.status, "value") else result.status),
        "remainder": remainder,
        "build": result.times.get("build"),
        # Every solve, before and after a facial reduction.
        "solve": result.times.get("solve", 0.0) + result.times.get("solve_before_reduction", 0.0),
        "verify": result.times.get("verify"),
        "total": time.perf_counter() - start,
        "gram_blocks": list(result.sizes.get("gram_blocks", []))[:6],
        "lam": float(result.lam),
        "condition": None,
        "margin": None,
        "check": None,
        "fit_degree": system.model.degree,
    }
    cert = result.certificate
    if cert is not None and result.verified:
        fields = cert.extensions["remainder"]
        row["condition"] = float(cert.alpha2 / cert.alpha1)
        row["margin"] = float(remainder_margin(fields, cert.alpha2))
        box = list(zip(cert.domain.lower, cert.domain.upper, strict=True))
        t = time.perf_counter()
        report = check_remainders(fields["true_f"], cert.f, box, fields["d"], fields["D"])
        row["check"] = time.perf_counter() - t
        assert report.ok, report.message
    row["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return row


def _child(name: str, overrides: dict, queue) -> None:
    queue.put(run_case(name, overrides))


def forked(name: str, overrides: dict) -> dict:
    """:func:`run_case` in a forked child (its own peak memory)."""
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(name, overrides, queue))
    proc.start()
    row = queue.get()
    proc.join()
    return row


def _median(rows: list[dict], key: str):
    values = [r[key] for r in rows if r[key] is not None]
    return statistics.median(values) if values else None


def _fmt(value, digits: str = ".3g") -> str:
    return "-" if value is None else format(value, digits)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--only", default=",".join(CASES))
    parser.add_argument("--set", action="append", default=[], help="case:key=value")
    args = parser.parse_args()
    overrides = {name: dict(settings) for name, settings in {**CASES, **OPTIONAL}.items()}
    for item in args.set:
        case, assignment = item.split(":", 1)
        key, value = assignment.split("=", 1)
        if key == "rate_shift":  # the remainder extension's setting
            overrides[case]["extensions"] = {"remainder": {"rate_shift": float(Fraction(value))}}
        elif key in ("objective",):
            overrides[case][key] = value
        elif key in ("multiplier_degree", "degree"):
            overrides[case][key] = int(value)
        else:
            overrides[case][key] = float(Fraction(value))
    print(
        "| system | fit | status | remainder s | build s | solve s | verify s | remainder"
        " check s | largest Gram blocks | peak MiB | lambda | condition | margin | RobustMP |"
    )
    print("| --- " * 15 + "|")
    for name in args.only.split(","):
        rows = [forked(name, overrides[name]) for _ in range(args.repeats)]
        last = rows[-1]
        ref = ROBUSTMP.get(name)
        print(
            f"| {name} | {last['fit_degree']} | {last['status']} | "
            f"{_fmt(_median(rows, 'remainder'))} | {_fmt(_median(rows, 'build'))} | "
            f"{_fmt(_median(rows, 'solve'))} | {_fmt(_median(rows, 'verify'))} | "
            f"{_fmt(_median(rows, 'check'))} | {last['gram_blocks']} | "
            f"{_fmt(_median(rows, 'peak_mib'), '.0f')} | {last['lam']:.3g} | "
            f"{_fmt(last['condition'], '.4g')} | {_fmt(last['margin'])} | "
            f"{'-' if ref is None else f'{ref[0]} / {ref[1]}'} |"
        )


if __name__ == "__main__":
    main()
