"""Benchmark of end-to-end CCM synthesis (build, solve, verify).

Problems:

* ``ccm3``: the 3-state system of Manchester and Slotine, "Control
  contraction metrics: convex and intrinsic criteria for nonlinear feedback
  design", IEEE TAC 62(6), 2017 (``examples/systems/ccm3.yaml``)::

      x1' = -x1 + x3,  x2' = x1^2 - x2 - 2 x1 x3 + x3,  x3' = -x2 + u,  B = e3,

  with W of degree 4 and 6, globally (no domain) and on the box [-2, 2]^3
  (``max_condition=100``; one case with ``objective="condition"``).
* ``ccm3+int``: our 4-state extension of it, the same system with an
  integrator in front of the input (``x3' = -x2 + x4``, ``x4' = -x3 + u``,
  B = e4). It keeps the seed problem's structure (strict-feedback chain with
  a quadratic coupling) one state larger, which is the usual way the CCM
  literature grows this benchmark; the numbers are our choice. Degree 2, on
  the box [-1, 1]^4 with ``max_condition=100``, and globally.

``rho`` has degree 2 and lambda = 0.5 (0.2 for the 4-state system)
throughout. Printed per problem: decision variables, Gram block sizes,
equality rows, median build, solve and verify times (``CCMResult.times``)
and the statuses seen. The box problems take seconds to tens of seconds a
run, so they get fewer repeats.

Run ``python benchmarks/bench_ccm.py [--quick] [--repeats N] [--only NAME,...]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from sosccm import Box
from sosccm.ccm import System, synthesize

__all__ = [
    "CASES",
    "Case",
    "actuated_metric",
    "ccm3",
    "ccm3_integrator",
    "main",
    "measure",
    "run_cases",
]


def ccm3(box: bool) -> System:
    """The seed 3-state system, globally or on the box [-2, 2]^3."""
    x1, x2, x3, u = sp.symbols("x1 x2 x3 u")
    states = [x1, x2, x3]
    f = [-x1 + x3, x1**2 - x2 - 2 * x1 * x3 + x3, -x2]
    domain = Box(states, [-2] * 3, [2] * 3) if box else None
    return System(states, [u], f, [[0], [0], [1]], domain=domain, name="ccm3")


LQ_COST = (np.diag([1.0, 2.0]), np.array([[0.5]]))


def lq_system() -> System:
    """A random stable-or-not 2-state LTI system (seed 3), as in the proofs-at-optimum tests."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 2)), rng.normal(size=(2, 1))
    xs = sp.symbols("p q")
    return System(xs, ["u"], list(sp.Matrix(a) * sp.Matrix(xs)), b, name="lq")


def ccm3_integrator(box: bool) -> System:
    """The 3-state system with an integrator before the input (4 states)."""
    x1, x2, x3, x4, u = sp.symbols("x1 x2 x3 x4 u")
    states = [x1, x2, x3, x4]
    f = [-x1 + x3, x1**2 - x2 - 2 * x1 * x3 + x3, -x2 + x4, -x3]
    domain = Box(states, [-1] * 4, [1] * 4) if box else None
    return System(states, [u], f, [[0], [0], [0], [1]], domain=domain, name="ccm3_int")


def actuated_metric() -> System:
    """``examples/systems/actuated_metric.yaml``: W must depend on the actuated x2 (form bperp)."""
    x1, x2, u = sp.symbols("x1 x2 u")
    f = [x1 * (x2**2 - 1) + x2**2 / 2, sp.Integer(0)]
    domain = Box([x1, x2], [-0.4, -2], [0.4, 2])
    return System([x1, x2], [u], f, [[0], [1]], domain=domain, name="actuated_metric")


#: Form bperp at lambda 0.8; ``depends_on`` picks the strong or the weak condition.
ACTUATED = {"form": "bperp", "degree": 2, "lam": 0.8, "objective": "condition", "rho_degree": None}


@dataclass(frozen=True)
class Case:
    """One synthesis problem of the benchmark.

    Attributes
    ----------
    name : str
        Short identifier (used by ``--only``).
    label : str
        Description printed in the table.
    system : callable
        Returns the :class:`~sosccm.ccm.System`.
    options : dict
        Keyword arguments of :func:`~sosccm.ccm.synthesize`.
    repeats : int
        Runs for the medians (full mode).
    quick : bool
        Part of ``--quick``.
    """

    name: str
    label: str
    system: Callable[[], System]
    options: dict = field(default_factory=dict)
    repeats: int = 3
    quick: bool = False


CASES = (
    Case(
        "ccm3-global-4",
        "ccm3 global, W deg 4",
        lambda: ccm3(False),
        {"degree": 4},
        repeats=5,
        quick=True,
    ),
    Case("ccm3-global-6", "ccm3 global, W deg 6", lambda: ccm3(False), {"degree": 6}, repeats=3),
    Case(
        "ccm3-box-4",
        "ccm3 box [-2,2]^3, W deg 4, max_condition 100",
        lambda: ccm3(True),
        {"degree": 4, "max_condition": 100},
        repeats=3,
    ),
    Case(
        "ccm3-box-4-cond",
        "ccm3 box [-2,2]^3, W deg 4, objective condition",
        lambda: ccm3(True),
        {"degree": 4, "objective": "condition"},
        repeats=1,
    ),
    Case(
        "ccm3-box-4-cond-m2",
        "ccm3 box [-2,2]^3, W deg 4, objective condition, multipliers deg 2",
        lambda: ccm3(True),
        {"degree": 4, "objective": "condition", "multiplier_degree": 2},
        repeats=1,
    ),
    Case(
        "lq-cost",
        "LTI 2 states, guaranteed cost (Riccati)",
        lq_system,
        {"degree": 0, "objective": "guaranteed_cost", "cost": LQ_COST, "eps": 1e-7},
        repeats=3,
        quick=True,
    ),
    Case(
        "ccm3-box-6",
        "ccm3 box [-2,2]^3, W deg 6, max_condition 100",
        lambda: ccm3(True),
        {"degree": 6, "max_condition": 100},
        repeats=1,
    ),
    Case(
        "ccm4-global-2",
        "ccm3+int (4 states) global, W deg 2",
        lambda: ccm3_integrator(False),
        {"degree": 2, "lam": 0.2},
        repeats=3,
        quick=True,
    ),
    Case(
        "actuated-strong",
        "actuated_metric bperp lambda 0.8, W(x1): dW/dx B = 0",
        actuated_metric,
        {**ACTUATED, "depends_on": ("x1",)},
        repeats=5,
    ),
    Case(
        "actuated-weak",
        "actuated_metric bperp lambda 0.8, W(x1, x2): Bperp' d_bW Bperp = 0",
        actuated_metric,
        {**ACTUATED, "depends_on": ("x1", "x2")},
        repeats=5,
    ),
    Case(
        "ccm4-box-2",
        "ccm3+int (4 states) box [-1,1]^4, W deg 2, max_condition 100",
        lambda: ccm3_integrator(True),
        {"degree": 2, "lam": 0.2, "max_condition": 100},
        repeats=1,
    ),
)


def measure(system: System, repeats: int, **options) -> dict:
    """Medians over `repeats` calls of :func:`~sosccm.ccm.synthesize`.

    Parameters
    ----------
    system : System
    repeats : int
    **options
        Passed to ``synthesize`` (default ``rho_degree=2``, ``lam=0.5``,
        ``verify=True``).

    Returns
    -------
    dict
        ``states``, ``degree``, ``variables``, ``gram_blocks``,
        ``equality_rows``, ``build``, ``solve``, ``verify`` (seconds or
        None), ``total``, ``status``, ``repeats`` and, for an optimising
        objective, ``optimum`` (the float optimum, the certified value and
        their relative gap: the price of the proof).
    """
    options = {"rho_degree": 2, "lam": 0.5, "verify": True, **options}
    times: dict[str, list[float]] = {"build": [], "solve": [], "verify": [], "total": []}
    statuses: list[str] = []
    result = None
    for _ in range(repeats):
        start = time.perf_counter()
        result = synthesize(system, **options)
        times["total"].append(time.perf_counter() - start)
        for key in ("build", "solve", "verify"):
            if key in result.times:
                times[key].append(result.times[key])
        statuses.append(result.status)
    return {
        "states": system.nstates,
        "degree": options.get("degree", 2),
        "variables": result.sizes.get("variables"),
        "gram_blocks": list(result.sizes.get("gram_blocks", [])),
        "equality_rows": result.sizes.get("equality_rows"),
        **{k: statistics.median(v) if v else None for k, v in times.items()},
        "status": "/".join(sorted(set(statuses))),
        "repeats": repeats,
        "optimum": dict(result.optimum),
    }


def gram_summary(blocks: list[int]) -> str:
    """Gram block sizes compactly, e.g. ``30 x 3, 12 x 9``."""
    out, i = [], 0
    while i < len(blocks):
        j = i
        while j < len(blocks) and blocks[j] == blocks[i]:
            j += 1
        out.append(f"{blocks[i]} x {j - i}" if j - i > 1 else str(blocks[i]))
        i = j
    return ", ".join(out)


def _seconds(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def optimum_summary(optimum: dict) -> tuple[str, str, str]:
    """Float optimum, certified value and relative gap (percent) as text, or dashes."""
    if not optimum or optimum.get("certified_value") is None:
        return "-", "-", "-"
    gap = optimum.get("gap")
    return (
        f"{optimum['solver_value']:.6g}",
        f"{optimum['certified_value']:.6g}",
        "-" if gap is None else f"{100 * gap:.4f}",
    )


def run_cases(cases, repeats: int | None = None) -> list[dict]:
    """Measure `cases`; `repeats` overrides each case's own count."""
    rows = []
    for case in cases:
        row = measure(case.system(), repeats or case.repeats, **case.options)
        rows.append({"name": case.name, "label": case.label, **row})
    return rows


def print_table(rows: list[dict]) -> None:
    """Print `rows` of :func:`run_cases` as a markdown table."""
    print(
        "| problem | states | deg W | variables | Gram blocks | equality rows "
        "| build (s) | solve (s) | verify (s) | float optimum | certified | gap % | status | runs |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        solver_value, certified, gap = optimum_summary(r.get("optimum", {}))
        print(
            f"| {r['label']} | {r['states']} | {r['degree']} | {r['variables']} "
            f"| {gram_summary(r['gram_blocks'])} | {r['equality_rows']} | {_seconds(r['build'])} "
            f"| {_seconds(r['solve'])} | {_seconds(r['verify'])} | {solver_value} | {certified} "
            f"| {gap} | {r['status']} | {r['repeats']} |",
            flush=True,
        )


def main(argv=None) -> None:
    """Command line: print the synthesis table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the fast problems, one run")
    parser.add_argument("--repeats", type=int, default=None, help="override the runs per case")
    parser.add_argument(
        "--only",
        default=None,
        help="comma-separated case names: " + ", ".join(c.name for c in CASES),
    )
    args = parser.parse_args(argv)
    cases = [c for c in CASES if c.quick] if args.quick else list(CASES)
    if args.only:
        wanted = set(args.only.split(","))
        unknown = wanted - {c.name for c in CASES}
        if unknown:
            parser.error(f"unknown case(s): {', '.join(sorted(unknown))}")
        cases = [c for c in CASES if c.name in wanted]
    repeats = 1 if args.quick and args.repeats is None else args.repeats
    print_table(run_cases(cases, repeats))


if __name__ == "__main__":
    main()
