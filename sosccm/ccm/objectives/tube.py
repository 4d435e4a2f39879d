"""Objective ``tube``: the smallest certified tube per unit disturbance at a fixed rate.

With extension ``tube`` (:mod:`sosccm.ccm.extensions.tube`) the Euclidean
tube radius per unit ``w_max`` is ``r = sqrt(alpha2 beta) / lambda``. Its
square ``alpha2 beta`` is not jointly convex, but it is invariant under the
scaling ``(W, rho) -> (s W, s rho)``: every condition of the rho form is
homogeneous in (W, rho), ``alpha2`` scales by ``s`` and ``beta`` by ``1/s``
(``[[s W, Bw], [Bw', beta/s I]] >= 0`` iff ``[[W, Bw], [Bw', beta I]] >= 0``).
So fixing ``alpha2`` and minimising ``beta`` (a linear objective of an
SDP) is an exact reformulation, as long as the lower bound ``alpha1 I <= W``
does not bind: the fixed ``alpha2 = max_condition * alpha1`` (default
:data:`DEFAULT_CONDITION_CAP`) caps the condition number of W, and with a
cap that does not bind the minimum is the smallest tube over all metrics of
the chosen degrees at this rate. The control gain ``kappa`` and the
W-diagonal bounds (and beta again) are then computed for the metric found,
with the metric fixed (:meth:`TubeSynthesis.tighten`).

:func:`tube_line_search` sweeps the rate for the smallest radius (each rate
is a separate SDP; the radius is not convex in lambda), as RobustMP sweeps
lambda in [0.7, 0.95] for its PVTOL tube.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ...errors import OptionError
from .base import Objective, register

__all__ = ["Tube", "DEFAULT_CONDITION_CAP", "tube_line_search", "tube_radius_per_unit"]

#: ``alpha2 / alpha1`` when ``max_condition`` is not given.
DEFAULT_CONDITION_CAP = 100.0


class Tube(Objective):
    """Minimise beta at a fixed alpha2 (module docstring)."""

    name = "tube"
    needs_bounded = True

    def alpha2(self, program: Any) -> Any:
        opts = program.options
        cap = DEFAULT_CONDITION_CAP if opts.max_condition is None else opts.max_condition
        return cap * opts.alpha1

    def apply(self, program: Any) -> None:
        tube = program.extension_vars.get("tube")
        if not tube:
            raise OptionError(
                "objective", "objective tube needs extension tube (metric.extensions.tube: {})"
            )
        # No regulariser here: rho grows with the scale of W, and even a tiny
        # weight on it would trade away beta (the back-off adds it, within
        # the slack of beta's optimum).
        program.primary = (tube["objective"], "minimize")
        program.program.minimize(tube["objective"])

    def search(self, system: Any, options: Any) -> Any | None:
        settings = options.extensions.get("tube", {})
        search = settings.get("lambda_search")
        if search is None:
            return None
        rest = {k: v for k, v in settings.items() if k != "lambda_search"}
        plain = dataclasses.replace(options, extensions={**options.extensions, "tube": rest})
        return tube_line_search(system, plain, **search)

    def certified_quantity(self, program: Any, result: Any) -> tuple[str, float]:
        beta = float(result.certificate.extensions["tube"]["beta"])
        weight = program.options.extensions["tube"]["control_weight"]
        if not weight:
            return "beta", beta
        _, rho_z = program.to_scaled(result.W, result.rho)
        mean = float(program.mean_value(rho_z).numeric_coefficients().sum())
        return "beta + control_weight mean(rho)", beta + weight * mean


def tube_radius_per_unit(result: Any) -> float:
    """``sqrt(alpha2 beta) / lambda`` of a result's certificate (inf without one)."""
    cert = getattr(result, "certificate", None)
    if cert is None or "tube" not in cert.extensions or not result.verified:
        return math.inf
    beta = cert.extensions["tube"]["beta"]
    return math.sqrt(float(cert.alpha2) * float(beta)) / float(cert.lam)


def tube_line_search(
    system: Any,
    options: Any = None,
    *,
    lower: float = 0.7,
    upper: float = 0.95,
    steps: int = 6,
    refine: int = 4,
    **overrides: Any,
) -> Any:
    """The rate with the smallest certified tube: a grid on [lower, upper], then golden sections.

    Each rate is solved with objective ``tube`` and extension ``tube``
    (``synthesize(..., objective="tube")``); only *verified* results count.
    The radius ``sqrt(alpha2 beta) / lambda`` is not convex in lambda, so
    the grid brackets the best rate and ``refine`` golden-section steps
    narrow the bracket around it.

    Returns
    -------
    CCMResult
        The verified result with the smallest radius (else the last result);
        ``search["tube_line_search"]`` lists every rate tried with its
        radius per unit w_max.
    """
    from ..options import CCMOptions
    from ..synthesis import synthesize

    base = CCMOptions.from_keywords(options, **overrides)
    extensions = dict(base.extensions)
    extensions.setdefault("tube", {})
    base = dataclasses.replace(base, objective="tube", extensions=extensions, lam_search=None)
    tried: dict[float, tuple[float, Any]] = {}

    def at(lam: float) -> float:
        lam = float(lam)
        if lam not in tried:
            result = synthesize(system, dataclasses.replace(base, lam=lam))
            tried[lam] = (tube_radius_per_unit(result), result)
        return tried[lam][0]

    grid = list(np.linspace(lower, upper, steps)) if steps > 1 else [lower]
    radii = [at(lam) for lam in grid]
    k = int(np.argmin(radii))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(refine if math.isfinite(radii[k]) and b > a else 0):
        c, d = b - ratio * (b - a), a + ratio * (b - a)
        if at(c) <= at(d):
            b = d
        else:
            a = c
    best_lam = min(tried, key=lambda lam: tried[lam][0])
    best = tried[best_lam][1]
    best.search = {
        **best.search,
        "tube_line_search": [
            {"lambda": lam, "radius_per_unit_w": r, "status": str(res.status)}
            for lam, (r, res) in sorted(tried.items())
        ],
    }
    return best


register(Tube())
