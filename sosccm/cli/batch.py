"""``sosccm sweep`` and ``sosccm montecarlo``: batch runs on Dask.

Both run on an embedded ``LocalCluster`` sized to the machine unless
``--scheduler`` (or ``DASK_SCHEDULER_ADDRESS``) names an existing one.
Exit status: 0 when every task finished (a sweep with at least one verified
point and no failed one; a Monte-Carlo study with no run above its certified
bound), 1 for failed points or runs, a bound exceeded, or a scheduler lost
mid-run (what finished is saved; run the command again to resume), 2 for
bad input or an unreachable scheduler (nothing written).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from . import _io

__all__ = ["add_batch_parsers", "montecarlo", "sweep"]


def _engine_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="OUTDIR",
        help="output directory (default: the file's 'output', relative to the file)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="worker processes of the embedded Dask cluster (default: one per core; "
        "0: run in this process, without Dask)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="use an existing Dask scheduler, e.g. tcp://host:8786 "
        "(default: $DASK_SCHEDULER_ADDRESS, else an embedded LocalCluster)",
    )
    parser.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for --scheduler (default 10)",
    )


def add_batch_parsers(sub: Any, common: Callable[[argparse.ArgumentParser], None]) -> None:
    """Add ``sweep`` and ``montecarlo`` to the sub-parsers `sub`.

    Parameters
    ----------
    sub : argparse sub-parsers action
    common : callable
        Adds the options every command has (``--json``, ``--quiet``, ...).
    """
    p = sub.add_parser(
        "sweep",
        help="synthesise and prove a grid of settings on Dask",
        description="Run one synthesis with proof per point of SWEEP.yaml (a system file "
        "and the keys to vary, docs/sweeps.md) and write the table (Parquet, CSV), every "
        "certificate and module, a Pareto plot and the best point per criterion. Points "
        "already proved in OUTDIR are skipped, so rerunning resumes.",
    )
    p.add_argument("sweep", metavar="SWEEP.yaml")
    _engine_options(p)
    common(p)
    p.set_defaults(handler=sweep)

    p = sub.add_parser(
        "montecarlo",
        help="Monte-Carlo closed loops of a generated module on Dask",
        description="Simulate the runtime controller of MODULE.py from random initial "
        "offsets, with disturbances and plant mismatch, as MC.yaml says (docs/sweeps.md); "
        "write the run table, a summary against the certified bound and plots.",
    )
    p.add_argument("module", metavar="MODULE.py")
    p.add_argument("config", metavar="MC.yaml")
    _engine_options(p)
    common(p)
    p.set_defaults(handler=montecarlo)


def _emit(args: argparse.Namespace, summary: dict[str, Any], text: str) -> None:
    from sosccm.sweep.tables import plain

    _io.emit(args, plain(summary), text)


def sweep(args: argparse.Namespace, progress: Any) -> int:
    """``sosccm sweep``: one proved synthesis per point."""
    from sosccm.sweep import execute

    outcome = execute(
        args.sweep,
        output=args.output,
        scheduler=args.scheduler,
        workers=args.workers,
        connect_timeout=args.connect_timeout,
        progress=progress.enabled,
    )
    _emit(args, outcome.summary, outcome.text)
    statuses = outcome.summary["statuses"]
    failed = statuses.get("failed", 0) + statuses.get("invalid", 0)
    return 0 if outcome.complete and not failed and statuses.get("verified", 0) else 1


def montecarlo(args: argparse.Namespace, progress: Any) -> int:
    """``sosccm montecarlo``: closed loops against the certified bound."""
    from sosccm.montecarlo import execute

    outcome = execute(
        args.module,
        args.config,
        output=args.output,
        scheduler=args.scheduler,
        workers=args.workers,
        connect_timeout=args.connect_timeout,
        progress=progress.enabled,
    )
    _emit(args, outcome.summary, outcome.text)
    violations = sum(s["bound_violations"] for s in outcome.summary["modes"].values())
    failed = outcome.summary["failed"]
    return 0 if outcome.complete and not failed and not violations else 1
