"""Benchmark of extension tube (issue 17): the cost of the extra conditions, certified vs sampled.

For each case the system is synthesised with and without ``extensions.tube``
(same options), so the extra time is the tube's (its re-solves with the
metric fixed, ``times["extension_tube"]``, plus the second proof); then the
certified beta, kappa and W-diagonal bounds are compared with dense-grid
suprema of the same metric from the generated module. Peak memory is the
process's resident maximum after the case (``resource.getrusage``).

Run ``python benchmarks/bench_tube.py [--repeats N] [--quick]``;
``benchmarks/run.py --only tube`` calls :func:`measure`.
"""

from __future__ import annotations

import argparse
import copy
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from sosccm.ccm import synthesize  # noqa: E402
from sosccm.codegen import load_metric_module, write_metric_module  # noqa: E402
from sosccm.systemfile import parse_system_dict  # noqa: E402
from sosccm.verify import check  # noqa: E402

__all__ = ["CASES", "Case", "measure", "main"]

EXAMPLES = HERE.parent / "examples" / "systems"


@dataclass(frozen=True)
class Case:
    """One benchmark: a system file, overrides of its ``metric`` keys, a grid size.

    ``axes`` names the states the grid spans (the others are 0): those W and
    Bw depend on, for a system whose full grid would be too large.
    """

    label: str
    file: str
    metric: dict
    grid: int
    quick: bool = True
    extra: dict | None = None
    axes: tuple[str, ...] | None = None


CASES = (
    Case(
        "pendulum, Bw = (0, 1)",
        "pendulum.yaml",
        {},
        201,
        extra={"disturbance_matrix": [[0], [1]]},
    ),
    Case(
        "pendulum_true, Bw = (0, cos theta) fitted at degree 4 (sampled: the true Bw)",
        "pendulum_true.yaml",
        {},
        401,
        quick=False,
        extra={"disturbance_matrix": [[0], ["cos(theta)"]], "disturbance_fit_degree": 4},
    ),
    Case("tube_mpc (RobustMP TubeMPC), objective condition", "tube_mpc.yaml", {}, 301, quick=False),
    Case("tube_mpc, objective tube", "tube_mpc.yaml", {"objective": "tube"}, 301, quick=False),
    Case(
        "pvtol_tube (true model, Bw = (0, 0, 0, cos phi, -sin phi, 0), form bperp: no kappa)",
        "pvtol_tube.yaml",
        {},
        201,
        quick=False,
        axes=("phi", "vx"),
    ),
)


def _spec(case: Case, with_tube: bool):
    data = yaml.safe_load((EXAMPLES / case.file).read_text())
    data = copy.deepcopy({**data, **(case.extra or {})})
    metric = {**data["metric"], **case.metric}
    # The other extensions (remainder, say) stay: the same options but the tube.
    others = {k: v for k, v in (metric.pop("extensions", None) or {}).items() if k != "tube"}
    metric["extensions"] = {**others, "tube": {}} if with_tube else others
    if not with_tube and metric.get("objective") == "tube":
        metric["objective"] = "condition"
    data["metric"] = metric
    return parse_system_dict(data, source=case.file)


def sampled(module, points: int, axes: tuple[str, ...] | None = None) -> dict:
    """Dense-grid suprema of the module's Bw' M Bw, rho^2 B' M B (if it has rho) and W_ii.

    The grid spans the states `axes` (default all), the others at 0.
    """
    lo, hi = np.asarray(module.DOMAIN_BOX, float)
    names = list(module.STATE_NAMES)
    spans = range(lo.size) if axes is None else [names.index(a) for a in axes]
    grid = np.stack(np.meshgrid(*[np.linspace(lo[i], hi[i], points) for i in spans]), -1)
    x = np.zeros((grid[..., 0].size, lo.size))
    x[:, list(spans)] = grid.reshape(-1, len(spans))
    W = module.W(x)
    M = np.linalg.inv(W)
    Bw, B = module.Bw(x), module.B(x)
    out = {
        "beta": float(np.linalg.eigvalsh(np.swapaxes(Bw, 1, 2) @ M @ Bw).max()),
        "diag": W[:, np.arange(lo.size), np.arange(lo.size)].max(axis=0).tolist(),
    }
    if hasattr(module, "CONTROL_GAIN"):  # form rho: the control bound
        rho = np.asarray(module.rho(x)).reshape(-1)
        gains = np.linalg.eigvalsh(np.swapaxes(B, 1, 2) @ M @ B).max(axis=1)
        out["kappa"] = float((rho**2 * gains).max())
    return out


def _run(case: Case, with_tube: bool) -> tuple[float, object]:
    spec = _spec(case, with_tube)
    start = time.perf_counter()
    result = synthesize(spec.to_system(), spec.to_options())
    return time.perf_counter() - start, result


def measure(cases=CASES, repeats: int = 1) -> list[dict]:
    """One row per case: times with and without the tube, certified and sampled constants."""
    rows = []
    for case in cases:
        base = [_run(case, False) for _ in range(repeats)]
        tube = [_run(case, True) for _ in range(repeats)]
        result = tube[-1][1]
        row = {
            "label": case.label,
            "status": str(result.status),
            "total_without": statistics.median(t for t, _ in base),
            "total_with": statistics.median(t for t, _ in tube),
            "extension": statistics.median(
                r.times.get("extension_tube", float("nan")) for _, r in tube
            ),
            "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        }
        if result.verified:
            with tempfile.TemporaryDirectory() as tmp:
                path = write_metric_module(result.certificate, tmp, check(result.certificate))
                module = load_metric_module(path)
                s = sampled(module, case.grid, case.axes)
                row.update(
                    beta=module.W_BW_GAIN,
                    beta_sampled=s["beta"],
                    diag_ratio=max(
                        b / v for b, v in zip(module.W_DIAGONAL_BOUNDS, s["diag"], strict=True)
                    ),
                    radius=module.tube_radius(1.0),
                )
                if "kappa" in s:
                    row.update(
                        kappa=module.CONTROL_GAIN,
                        kappa_sampled=s["kappa"],
                        control=module.control_bound(1.0),
                    )
        rows.append(row)
    return rows


def format_rows(rows: list[dict]) -> str:
    """A markdown table of :func:`measure`'s rows."""
    lines = [
        "| case | status | total s (no tube) | total s (tube) | tube re-solves s | beta cert / sampled "
        "| kappa cert / sampled | max s_i ratio | radius per unit w | control bound per unit w "
        "| peak MiB |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if "beta" in r:
            kappa, control = "none (no rho)", "none"
            if "kappa" in r:
                kappa = (
                    f"{r['kappa']:.5g} / {r['kappa_sampled']:.5g} "
                    f"({r['kappa'] / r['kappa_sampled']:.4f})"
                )
                control = f"{r['control']:.4g}"
            consts = (
                f"{r['beta']:.5g} / {r['beta_sampled']:.5g} ({r['beta'] / r['beta_sampled']:.4f}) | "
                f"{kappa} | {r['diag_ratio']:.4f} | {r['radius']:.4g} | {control}"
            )
        else:
            consts = " | | | | "
        lines.append(
            f"| {r['label']} | {r['status']} | {r['total_without']:.2f} | {r['total_with']:.2f} | "
            f"{r['extension']:.2f} | {consts} | {r['peak_mib']:.0f} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="only the quick cases")
    args = parser.parse_args()
    cases = [c for c in CASES if c.quick] if args.quick else list(CASES)
    print(format_rows(measure(cases, args.repeats)))


if __name__ == "__main__":
    main()
