"""The ``sosccm`` command line.

``sosccm synth`` finds, proves and ships a metric; ``verify`` re-checks a
certificate; ``simulate`` runs a generated module in closed loop; ``export
--standalone`` writes a numpy-only bundle. Exit status: 0 success (verified
or proved), 1 an honest negative answer (infeasible, not proved), 2 unusable
input, 3 an internal error (a bug: rerun with ``--debug`` for the traceback).
"""

from __future__ import annotations

import argparse
import sys
import traceback
import warnings

from sosccm import __version__
from sosccm.errors import SOSCCMError

from ._io import Progress, solver_iterations
from .batch import add_batch_parsers
from .commands import UsageError, export, simulate, synth, verify
from .explicit import add_explicit_parser

__all__ = ["main", "build_parser", "Progress", "solver_iterations"]

EXIT_OK, EXIT_NEGATIVE, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3


def _schema(args, progress) -> int:
    """``sosccm schema``, imported on use: the schema module loads every registry
    (sympy and the solvers), which the other commands should not pay for at start-up."""
    from .schema import schema

    return schema(args, progress)


def _common(parser: argparse.ArgumentParser, default) -> None:
    # Sub-parsers use SUPPRESS so "sosccm --json synth" is not undone by the
    # sub-parser's own default.
    def d(value):
        return argparse.SUPPRESS if default is argparse.SUPPRESS else value

    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=d(False),
        help="no progress and no human-readable summary",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        default=d(False),
        help="print a machine-readable JSON summary on stdout",
    )
    parser.add_argument(
        "--solver-log",
        action="store_true",
        default=d(False),
        help="show the solver's own log (on stderr)",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        default=d(False),
        help="show the traceback of internal errors",
    )


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``sosccm``."""
    parser = argparse.ArgumentParser(
        prog="sosccm",
        description="Control contraction metrics by SOS programming: synthesis, "
        "independent verification, code generation and simulation.",
        epilog="Exit status: 0 verified/proved, 1 infeasible or not proved, "
        "2 bad input, 3 internal error.",
    )
    parser.add_argument("--version", action="version", version=f"sosccm {__version__}")
    _common(parser, None)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "synth",
        help="find, verify and write a metric",
        description="Load SYSTEM.yaml, solve the SOS program, verify the result "
        "independently and write OUTDIR/<name>_metric.py, <name>.cert.json and "
        "<name>_report.md (+ PNG plots). Files are written only for a verified "
        "metric, unless --unverified.",
    )
    p.add_argument("system", metavar="SYSTEM.yaml", help="system file (docs/system-file.md)")
    p.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="OUTDIR",
        help="output directory for the set of files, created if needed; an existing one must be "
        "empty or an earlier output set, which is replaced (default: out/<name>)",
    )
    p.add_argument(
        "--unverified",
        action="store_true",
        help="also write files for a metric the verifier did not prove, labelled "
        "unverified (certificate verification null, module VERIFIED = False)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a system-file key, e.g. --set metric.degree=2 "
        "(YAML value; validated like the file; repeatable)",
    )
    _common(p, argparse.SUPPRESS)
    p.set_defaults(handler=synth)

    p = sub.add_parser(
        "verify",
        help="independently check a certificate",
        description="Re-prove CERT.json from the file alone. Exit 0 proved, "
        "1 not proved, 2 unusable file. With --module, also prove that MODULE.py is "
        "byte for byte the module generated from CERT.json (it is read, not imported): "
        "exit 0 proved and matching, 1 not proved or different (naming the first "
        "differing line), 2 unusable.",
    )
    p.add_argument("certificate", metavar="CERT.json")
    p.add_argument(
        "--module",
        default=None,
        metavar="MODULE.py",
        help="a generated <name>_metric.py to compare with the certificate",
    )
    _common(p, argparse.SUPPRESS)
    p.set_defaults(handler=verify)

    p = sub.add_parser(
        "simulate",
        help="closed-loop simulation of a generated module",
        description="Import a generated <name>_metric.py and simulate the runtime "
        "CCM controller tracking the origin (or a trajectory from it).",
    )
    p.add_argument("module", metavar="MODULE.py")
    p.add_argument(
        "--x0",
        action="append",
        metavar="X1,X2,...",
        help="initial state (repeatable; default: a few states in the domain)",
    )
    p.add_argument("--horizon", type=float, default=10.0, metavar="T", help="seconds (default 10)")
    p.add_argument("--dt", type=float, default=None, help="control period (default T/400)")
    p.add_argument(
        "--mode",
        choices=("geodesic", "line", "min_norm", "explicit"),
        default=None,
        help="control law (default: min_norm, which does not depend on the scale of rho)",
    )
    p.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="PLOT.png",
        help="plot file (default: <name>_simulation.png next to <name>_metric.py, the name "
        "synth gives the report's simulation plot, which is replaced)",
    )
    p.add_argument(
        "--disturbance-bound",
        type=float,
        default=None,
        metavar="W_MAX",
        help="apply |w| <= W_MAX through Bw and check the certified tube (modules with "
        "extension tube; --mode geodesic (default) or min_norm; default x0: on the reference)",
    )
    p.add_argument(
        "--disturbance",
        choices=("adversarial", "random", "switching", "both", "all"),
        default="both",
        help="with --disturbance-bound: which disturbance (default both: adversarial and "
        "random; all adds switching, the sign-flipping push along the worst direction)",
    )
    _common(p, argparse.SUPPRESS)
    p.set_defaults(handler=simulate)

    p = sub.add_parser(
        "export",
        help="write a numpy-only standalone bundle",
        description="Verify CERT.json and write DIR/<name>_metric.py plus "
        "DIR/sosccm_runtime/ (a copy of sosccm.runtime): with DIR on sys.path, "
        "'from sosccm_runtime import CCMController' works with numpy alone. "
        "DIR is the second argument or --standalone DIR.",
    )
    p.add_argument("certificate", metavar="CERT.json")
    p.add_argument(
        "directory", nargs="?", default=None, metavar="DIR", help="output directory of the bundle"
    )
    p.add_argument(
        "--standalone",
        default=None,
        metavar="DIR",
        help="the output directory, as an option (the same as DIR; kept for older scripts)",
    )
    p.add_argument(
        "--unverified",
        action="store_true",
        help="export even when the certificate is not proved (VERIFIED = False)",
    )
    _common(p, argparse.SUPPRESS)
    p.set_defaults(handler=export)

    p = sub.add_parser(
        "schema",
        help="print the JSON Schema of a system file",
        description="Print the JSON Schema (draft 2020-12) of a system file, generated from "
        "the validator, for editor completion (docs/system-file.md).",
    )
    p.set_defaults(handler=_schema)
    add_batch_parsers(sub, lambda p: _common(p, argparse.SUPPRESS))
    add_explicit_parser(sub, lambda p: _common(p, argparse.SUPPRESS))
    return parser


def _error(message: str) -> None:
    print(f"sosccm: error: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status.

    Warnings raised while a command runs are held back until it ends: on bad
    input (exit status 2) the one error line is all that is printed, since a
    warning about what the bad value did on its way is noise; otherwise they
    are printed after the command's own output.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    # The live timer would overwrite the solver's own lines on stderr.
    progress = Progress(
        sys.stderr.isatty() and not args.quiet, live=not getattr(args, "solver_log", False)
    )
    with warnings.catch_warnings(record=True) as caught:
        status = _run(args, progress)
    if status != EXIT_USAGE:
        for warning in caught:  # issued again, to whatever handles warnings outside
            warnings.warn_explicit(
                warning.message,
                warning.category,
                warning.filename,
                warning.lineno,
                source=warning.source,
            )
    return status


def _run(args: argparse.Namespace, progress: Progress) -> int:
    """Run the command of `args`; every exception becomes an exit status."""
    try:
        try:
            return args.handler(args, progress)
        finally:
            progress.close()  # the last phase's line is completed before any error line
    except (UsageError, SOSCCMError) as exc:
        # SystemFileError and CertificateError already name file, key and
        # problem; anything else from sosccm is an input the user can change.
        _error(str(exc).replace("\n", " "))
        return EXIT_USAGE
    except OSError as exc:
        _error(f"{exc.filename or ''}: {exc.strerror or exc}".lstrip(": "))
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("sosccm: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the last line of defence
        print(f"sosccm: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        else:
            print("sosccm: rerun with --debug for the traceback", file=sys.stderr)
        return EXIT_INTERNAL
