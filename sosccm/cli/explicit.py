"""``sosccm explicit CERT.json``: stage 2, a proved explicit feedback law for a proved metric.

Reads a stage-1 certificate (verified first), searches ``k(x)`` with the
metric fixed (:func:`sosccm.ccm.extensions.explicit.explicit_feedback`),
and, when the verifier proves the law, writes ``OUTDIR/<name>.cert.json``
(stage-1 metric plus ``extensions.explicit``) and ``OUTDIR/<name>_metric.py``
(which exports ``k``, ``K`` and the controller mode ``"explicit"``). Exit 0
proved; 1 when stage 2 is infeasible or not proved (nothing is written; the
stage-1 certificate stays valid); 2 bad input.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sosccm.errors import CertificateError

from . import _io

__all__ = ["add_explicit_parser", "explicit"]


def add_explicit_parser(sub: Any, common: Callable[[argparse.ArgumentParser], None]) -> None:
    """Register the ``explicit`` sub-command on the sub-parsers `sub`."""
    p = sub.add_parser(
        "explicit",
        help="stage 2: a proved explicit feedback law u = u_ref + k(x) - k(x_ref)",
        description="With the proved metric of CERT.json fixed, search polynomial k(x) "
        "(K = dk/dx, curl-free by construction) so that the closed loop contracts at "
        "lambda_k; write the certificate and module only when the verifier proves both "
        "the metric and the law (docs/explicit_feedback.md). Exit 0 proved, 1 infeasible "
        "or not proved (the stage-1 metric is kept), 2 bad input.",
    )
    p.add_argument("certificate", metavar="CERT.json")
    p.add_argument("--degree", type=int, default=2, help="degree of each k_i (default 2)")
    p.add_argument(
        "--lambda",
        dest="lam",
        type=float,
        default=None,
        help="rate lambda_k (default: the metric's); with --maximize the upper end",
    )
    p.add_argument("--eps", type=float, default=None, help="margin eps_k (default: the metric's)")
    p.add_argument("--maximize", action="store_true", help="bisect on lambda_k in (0, lambda]")
    p.add_argument(
        "--equilibrium",
        default=None,
        metavar="X1,X2,...",
        help="impose f(x_eq) + B k(x_eq) = 0 at this point (proved exactly)",
    )
    p.add_argument(
        "-o",
        "--output",
        default=None,
        metavar="OUTDIR",
        help="directory for <name>.cert.json and <name>_metric.py (default: next to CERT.json, "
        "in <name>_explicit/)",
    )
    common(p)
    p.set_defaults(handler=explicit)


def _point(text: str | None) -> list[float] | None:
    from .commands import UsageError

    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(
            f"--equilibrium: expected numbers separated by commas, got {text!r}"
        ) from None


def explicit(args: argparse.Namespace, progress: _io.Progress) -> int:
    """Run ``sosccm explicit``."""
    from sosccm.ccm.extensions.explicit import explicit_feedback
    from sosccm.certificate import load_certificate, save_certificate
    from sosccm.codegen import write_metric_module

    from .commands import UsageError

    try:
        cert = load_certificate(args.certificate)
    except CertificateError as exc:
        raise UsageError(f"{args.certificate}: {exc}") from None
    progress(f"stage 2 on {args.certificate}: degree {args.degree}")
    result = explicit_feedback(
        cert,
        degree=args.degree,
        lam=args.lam,
        eps=args.eps,
        maximize=args.maximize,
        equilibrium=_point(args.equilibrium),
    )
    summary: dict[str, Any] = {
        "command": "explicit",
        "status": result.status,
        "verified": result.verified,
        "lambda_k": result.lam,
        "message": result.message,
        "steps": result.steps,
        "times": result.times,
        "files": {},
    }
    if result.verified:
        source = Path(args.certificate)
        outdir = Path(args.output or source.parent / f"{cert.name}_explicit")
        outdir.mkdir(parents=True, exist_ok=True)
        path = outdir / f"{cert.name}.cert.json"
        save_certificate(result.certificate, path)
        module = write_metric_module(result.certificate, outdir, result.verification)
        summary["files"] = {"certificate": str(path), "module": str(module)}
    text = "\n".join(
        [f"{args.certificate}: {'PROVED' if result.verified else result.status.upper()}"]
        + [f"  {result.message}"]
        + [f"  wrote {k}: {v}" for k, v in summary["files"].items()]
    )
    _io.emit(args, summary, text, progress)
    return 0 if result.verified else 1
