"""CCM synthesis: find W(x) and rho(x), prove them, report honestly.

:func:`synthesize` solves one SOS program (or, with ``lam_search``, bisects
on the rate, reusing the program). Every result is checked by
:mod:`sosccm.verify`, independently of the solver; a result is ``verified``
only when that proof succeeded.

An optimum lies on the boundary of the feasible set, where Gram matrices are
singular and no rigorous proof is possible. An optimising search therefore
backs off: it keeps the objective within a slack of the solver's optimum,
maximises the Gram margin instead, and keeps the *first slack the verifier
proves*, trying small slacks first (:data:`BACK_OFF_SLACKS`). A candidate
proved only at or above the 1% standard (:data:`PRICE_TARGET`; on ill-conditioned
programs every margin solve of a small slack may stop short) is blended with
a point on the boundary within the target, ``(1 - w) anchor + w candidate``,
feasible by convexity, and the smallest weight the verifier proves is kept
(:data:`BLEND_WEIGHTS`). The price of the proof, the certified value against
the solver's optimum, is reported.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..certificate.forms import form as certificate_form
from ..errors import ArgumentError
from ..poly import Polynomial, polynomial_sum
from ..sos.reduce import diagonal_face, reduced_bases
from ..sos.size import ProgramTooLarge, check_memory, program_size
from ..sos.solution import SOSSolution, Status
from ..sos.solvers import solver_class
from ..verify import check, project_gram
from .advice import gain_warnings, infeasible_advice
from .certificate import build_certificate, first_proof_extensions
from .extensions import synthesis_extension
from .objectives import objective_kind
from .options import CCMOptions, LambdaSearch
from .program import CCMProgram
from .result import CCMResult, Outcome
from .system import System

__all__ = ["synthesize", "maximize_lambda", "BACK_OFF_SLACKS"]

#: The price of a proof synthesis holds itself to (the project's standard, 1%):
#: a candidate proved only at this slack or a larger one is blended back below it.
PRICE_TARGET = 1e-2
#: Relative slacks of the back-off, smallest first: the first one the
#: verifier proves is kept, so the certified value is as close to the
#: solver's optimum as a proof allows. Above :data:`PRICE_TARGET` a
#: candidate mostly serves the blend, and the largest slack has the largest
#: margin (the best margin is concave and nondecreasing in the slack); 0.1
#: stays for when no blend is proved (SCS on van der Pol: its lean anchor is
#: too inaccurate, and 0.1 is its first proved slack), 3e-2 is gone (it cost
#: the dense family at n = 8 two solves of about 90 s and proved nothing).
BACK_OFF_SLACKS = (1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 0.1, 0.25)
#: Solver settings of a margin-maximising solve (1e-8 leaves margins of 1e-7 unproved).
MARGIN_SETTINGS = {"clarabel": {"tol_feas": 1e-10, "tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10}}
#: A failed proof whose eigenvalue bounds are all above minus this is re-solved tighter.
MARGIN_SHORTFALL = 1e-4
#: Weights of a proved candidate in its blend with a boundary point, smallest
#: first: the first blend the verifier proves is kept (see :func:`_toward_optimum`).
BLEND_WEIGHTS = (1e-4, 1e-3, 1e-2, 0.1, 0.3, 0.6)
#: A back-off candidate whose Gram margin is below this lies on a face: no slack helps.
FACE_MARGIN = 1e-8
EPS_REPAIR_FACTOR = 10.0
AUTO_MULTIPLIER_DEGREES = (0, 2)
FACIAL_ROUNDS = 3
A_PRIORI_ROUNDS = 5

Progress = Callable[[dict], None]


def synthesize(
    system: System,
    options: CCMOptions | None = None,
    *,
    progress: Progress | None = None,
    **overrides: Any,
) -> CCMResult:
    """Search for a control contraction metric and prove it.

    Parameters
    ----------
    system : System
    options : CCMOptions, optional
        The search (what a system file's ``metric`` and ``solver`` sections
        give, :meth:`sosccm.systemfile.SystemSpec.to_options`). Default:
        ``CCMOptions()``.
    progress : callable, optional
        Called with a record (``{"lambda": ..., "status": ..., "solve": ...}``)
        after each step of a rate search.
    **overrides
        Any field of :class:`CCMOptions` (``degree=4``, ``lam=0.8``,
        ``objective="condition"``, ``cost=(Q, R)``, ...), applied on top of
        `options`. An unknown name is an error with a "did you mean" hint.

    Returns
    -------
    CCMResult
        ``status`` is ``"verified"`` only when the independent verifier
        proved the certificate; ``optimum`` gives the price of the proof of
        an optimising search; ``times["total"]`` the whole search.

    Examples
    --------
    >>> import sympy as sp
    >>> from sosccm import Box
    >>> from sosccm.ccm import System, synthesize
    >>> x1, x2 = sp.symbols("x1 x2")
    >>> box = Box([x1, x2], [-1, -1], [1, 1])
    >>> system = System([x1, x2], ["u"], [-x1 + x2, -x1**3 - x2], [[0], [1]], domain=box)
    >>> synthesize(system, degree=2, lam=0.5).status
    <Outcome.VERIFIED: 'verified'>
    """
    start = time.perf_counter()
    opts = CCMOptions.from_keywords(options, **overrides).resolve(system)
    own = objective_kind(opts.objective).search(system, opts)
    if own is not None:
        result = own  # e.g. objective tube's line search over the rate
    elif opts.lam_search is not None:
        result = _maximize(system, opts, progress)
    else:
        result = _over_multiplier_degrees(system, opts)
    for name, settings in opts.extensions.items():
        result = synthesis_extension(name).second_stage(result, settings)
    result.times["total"] = time.perf_counter() - start
    return result


def maximize_lambda(
    system: System,
    options: CCMOptions | None = None,
    *,
    upper: float = 5.0,
    lower: float = 0.0,
    tol: float = 1e-3,
    progress: Progress | None = None,
    **overrides: Any,
) -> CCMResult:
    """Largest rate lambda for which a metric exists (bisection on ``(lower, upper]``).

    The condition is quasi-convex in lambda: for fixed lambda it is an SDP,
    and feasibility is monotone. Without ``max_condition`` (or a compact
    domain's upper bound), large rates are often bought with huge condition
    numbers; set it to make the answer meaningful. The same as
    ``synthesize(system, options, lam_search=LambdaSearch(upper, tol, lower))``.

    Returns
    -------
    CCMResult
        The verified result at the best rate found; ``search`` holds ``best``
        (best verified lambda), ``first_infeasible``, ``upper_bound`` and
        ``steps``.
    """
    search = LambdaSearch(upper=upper, tol=tol, lower=lower)
    return synthesize(system, options, progress=progress, lam_search=search, **overrides)


# ---------------------------------------------------------------------------
# one rate


def _over_multiplier_degrees(system: System, opts: CCMOptions) -> CCMResult:
    """The cheapest multipliers first: constant ones often suffice and solve much faster."""
    if opts.multiplier_degree != "auto" or system.domain is None:
        return _at_degree(system, opts)
    result = previous = None
    for degree in AUTO_MULTIPLIER_DEGREES:
        result = _at_degree(system, dataclasses.replace(opts, multiplier_degree=degree))
        if _kept(result, opts):
            break
        if result.status == Outcome.TOO_LARGE and previous is not None:
            result.message += (
                f" (multiplier degree {previous.options.multiplier_degree}: {previous.status})"
            )
        previous = result
    return result


def reduced_program(system: System, opts: CCMOptions) -> CCMProgram:
    """[scale hook] The CCM program on the face that diagonal certificates prove.

    Builds the program, finds the monomials every feasible point leaves at
    zero (:func:`sosccm.sos.reduce.diagonal_face`) and rebuilds with those
    bases, whose exact analysis then forces the terms only they could
    produce; repeated until nothing drops. The feasible set is the same, so
    the first solve already has the small Gram blocks that a posteriori
    facial reduction would find. A form without exact analysis (guaranteed
    cost) cannot carry a restriction and is built as it is.
    """
    ccm = CCMProgram(system, opts)
    if not ccm.form.exact_analysis:
        return ccm
    for _ in range(A_PRIORI_ROUNDS):
        restrict = reduced_bases(diagonal_face(ccm.program), ccm.constraints)
        if restrict is None:
            break
        ccm = CCMProgram(system, opts, restrict={**ccm.restrict, **restrict})
    return ccm


def _at_degree(system: System, opts: CCMOptions) -> CCMResult:
    """One search at a concrete multiplier degree: solve, reduce, repair."""
    start = time.perf_counter()
    ccm = reduced_program(system, opts)
    result, sol, ccm = _solve(ccm, {"build": time.perf_counter() - start})
    for _ in range(FACIAL_ROUNDS):
        if (
            result.verified
            or result.status in (Outcome.INFEASIBLE, Outcome.TOO_LARGE)
            or not ccm.form.exact_analysis
        ):
            break
        restrict = ccm.facially_reduced(sol)
        if restrict is None:
            break
        start = time.perf_counter()
        ccm = CCMProgram(system, opts, restrict={**ccm.restrict, **restrict})
        times = {
            "build": result.times["build"] + time.perf_counter() - start,
            "solve_before_reduction": result.times.get("solve", 0.0)
            + result.times.get("solve_before_reduction", 0.0),
        }
        reduced, sol, ccm = _solve(ccm, times)
        if reduced.status == Outcome.INFEASIBLE:
            break  # the reduction went too far; keep the honest first answer
        result = _priced_against(reduced, result)
    if result.status == Outcome.UNVERIFIED and opts.verify:
        # A larger strictness margin leaves more room for rounding errors.
        stronger = dataclasses.replace(opts, eps=opts.eps * EPS_REPAIR_FACTOR)
        retry, _, _ = _solve(reduced_program(system, stronger), dict(result.times))
        if retry.verified:
            retry.message += f" (after re-solving with eps = {stronger.eps:g})"
            return retry
    return result


def _solve(ccm: CCMProgram, times: dict) -> tuple[CCMResult, SOSSolution, CCMProgram]:
    """Solve, then (for an optimising objective) back off until the verifier proves it.

    The back-off keeps the objective within a slack of the solver's optimum
    and maximises the Gram margin; the first slack whose candidate the
    verifier proves is kept, smallest first. At an optimum, some Gram
    monomials are often forced to zero (the optimum lies on a face of the
    cone): then no slack gives the Gram matrices a margin, every candidate
    is PSD only to rounding and its margin is at noise level. The monomials
    such a candidate leaves at zero are dropped, the program is rebuilt on
    that face (its optimum may rise a little), and the same slack is tried
    again. The price of the proof is measured against the first optimum.
    Returns the result, the last solution and the program it came from.
    """
    opts = ccm.options
    # [scale hook] refuse a program the solver cannot afford, before it allocates.
    try:
        check_memory(ccm.program.compile(), opts.memory_budget)
    except ProgramTooLarge as exc:
        return _too_large(ccm, str(exc), times), None, ccm
    sol = _timed_solve(ccm, times)
    usable = _usable(sol)
    if ccm.primary is None or not usable or ccm.backed_off:
        # Without an optimised quantity this solve is the final candidate
        # (the program already maximises the Gram margin): the proof, not
        # the solver's accuracy flag, decides.
        final = ccm.primary is None or ccm.backed_off
        return _outcome(ccm, sol, times, candidate=final), sol, ccm
    anchor = sol  # the solver's optimum of the current program
    first = sol[ccm.primary[0]]
    tried: list[dict] = []
    reductions = 0
    before_face = None  # (program, anchor) to go back to if the face does not help
    slacks = list(BACK_OFF_SLACKS)
    while slacks:
        slack = slacks[0]
        ccm.back_off(anchor[ccm.primary[0]], slack)
        # The verifier is the judge: a candidate the solver calls inaccurate
        # is still checked (and kept only if proved). A candidate PSD only to
        # the solver's default tolerance is solved again, tighter; not one
        # whose solve already stopped short of those tolerances: tighter ones
        # change only when an interior-point path stops, so it would stop at
        # the same iterate (measured on the dense family at n = 8: six such
        # re-solves of about 100 s, each with the same margin and iteration
        # count as the solve before it).
        for tight in (False, True):
            sol = _timed_solve(ccm, times, tight)
            result = _outcome(ccm, sol, times, candidate=True)
            if result.verified or not _margin_short(result) or sol.status != Status.OPTIMAL:
                break
        tried.append({"slack": slack, "status": str(result.status), "why": _why(result, sol)})
        if _kept(result, opts):
            break
        if before_face is not None and _unabsorbable(result):
            # Dropping monomials left a residual no term can absorb: the face
            # was not the right one; go on with the program as it was.
            ccm, anchor = before_face
            before_face = None
            reductions = FACIAL_ROUNDS
            tried[-1]["why"] += "; went back to the program before the reduction"
            continue
        margin = sol.info.get("gram_margin")
        if reductions < FACIAL_ROUNDS and _usable(sol) and (margin is None or margin < FACE_MARGIN):
            face = _on_the_face(ccm, sol, times)
            if face is not None:
                before_face = (ccm, anchor)
                ccm, anchor = face
                reductions += 1
                tried[-1]["why"] += "; dropped the Gram monomials it leaves at zero"
                continue
        slacks.pop(0)
    weight = 1.0
    if _kept(result, opts) and tried[-1]["slack"] >= PRICE_TARGET:
        result, sol, weight = _toward_optimum(ccm, anchor, sol, result, times)
    result.search["back_off"] = tried
    if result.W is not None:
        result.optimum = _price(ccm, result, first, tried[-1]["slack"], weight)
    return result, sol, ccm


def _toward_optimum(
    ccm: CCMProgram, anchor: SOSSolution, sol: SOSSolution, result: CCMResult, times: dict
) -> tuple[CCMResult, SOSSolution, float]:
    """A candidate proved at :data:`PRICE_TARGET` or above moved back below it.

    The blend ``(1 - w) anchor + w candidate`` (:meth:`SOSSolution.blended`)
    of a point on the boundary with the candidate is feasible by convexity,
    has Gram eigenvalues of about ``w`` times the candidate's margin less the
    anchor's rounding, and an objective only ``w`` of the way from the
    anchor's; the verifier alone decides, so the smallest of
    :data:`BLEND_WEIGHTS` it proves is kept. The anchor is the solver's
    optimum when the form has no rho; otherwise the point of least mean rho
    with the objective within half the target of the optimum
    (:meth:`CCMProgram.least_gains`, one more solve), because the optimum
    itself carries huge gains: blended with it, the dense family at n = 8 is
    proved 2.5e-5 above its optimum but with a mean rho of 5e5 against the
    candidate's 8e3. Returns the result, its solution and ``w`` (1 when no
    blend was proved).
    """
    if ccm.rho is not None:
        ccm.least_gains(anchor[ccm.primary[0]], PRICE_TARGET / 2)
        anchor = _timed_solve(ccm, times)
        if not _usable(anchor):
            return result, sol, 1.0
    for weight in BLEND_WEIGHTS:
        blend = sol.blended(anchor, weight)
        blended = _outcome(ccm, blend, times, candidate=True)
        if _kept(blended, ccm.options):
            return blended, blend, weight
    return result, sol, 1.0


def _kept(result: CCMResult, opts: CCMOptions) -> bool:
    """Whether a candidate ends the search: proved, or unproved because verification is off."""
    return result.verified or (not opts.verify and result.status == Outcome.UNVERIFIED)


def _margin_short(result: CCMResult) -> bool:
    """Whether the proof failed only by a small negative eigenvalue bound (solver accuracy)."""
    report = result.verification
    if report is None or result.verified:
        return False
    bounds = [c.proved_min_eigenvalue for c in report.constraints if not c.proved]
    return bool(bounds) and all(b is not None and b > -MARGIN_SHORTFALL for b in bounds)


def _unabsorbable(result: CCMResult) -> bool:
    """Whether the verifier met a residual that no Gram or multiplier term can absorb."""
    report = result.verification
    return report is not None and any(
        not c.proved and c.proved_min_eigenvalue is None for c in report.constraints
    )


def _usable(sol: SOSSolution) -> bool:
    return sol.status in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE) and sol.x is not None


def _timed_solve(ccm: CCMProgram, times: dict, tight: bool = False) -> SOSSolution:
    settings = dict(ccm.options.solver_options)
    if tight:
        # A Gram margin is what the proof needs, and at a backed-off optimum it
        # is small: solve to tighter tolerances than the solver's defaults
        # (the user's settings win).
        settings = {**MARGIN_SETTINGS.get(ccm.options.solver, {}), **settings}
    start = time.perf_counter()
    sol = ccm.program.solve(ccm.options.solver, **settings)
    times["solve"] = times.get("solve", 0.0) + time.perf_counter() - start
    return sol


def _on_the_face(
    ccm: CCMProgram, sol: SOSSolution, times: dict
) -> tuple[CCMProgram, SOSSolution] | None:
    """The program rebuilt on the face a candidate lies on, and its optimum (None: no face)."""
    restrict = ccm.facially_reduced(sol)
    if restrict is None:
        return None
    start = time.perf_counter()
    reduced = CCMProgram(ccm.system, ccm.options, restrict={**ccm.restrict, **restrict})
    times["build"] = times.get("build", 0.0) + time.perf_counter() - start
    rsol = _timed_solve(reduced, times)
    if not _usable(rsol):
        return None
    return reduced, rsol


def _priced_against(result: CCMResult, earlier: CCMResult) -> CCMResult:
    """`result` with its price of proof measured against `earlier`'s solver optimum.

    A rebuilt (reduced) program's optimum can only be worse than the first
    one's, so the first is the honest reference.
    """
    if result.optimum and earlier.optimum:
        solver_value = earlier.optimum["solver_value"]
        certified = result.optimum["certified_value"]
        gap = None if not solver_value else certified / solver_value - 1.0
        result.optimum = {**result.optimum, "solver_value": solver_value, "gap": gap}
    return result


def _why(result: CCMResult, sol: SOSSolution) -> str:
    if result.status == Outcome.VERIFIED:
        return "proved"
    if result.verification is not None:
        return result.verification.message or "not proved"
    margin = sol.info.get("gram_margin")
    return f"solver status {sol.status}" + ("" if margin is None else f", Gram margin {margin:.3g}")


def _price(ccm: CCMProgram, result: CCMResult, optimum: float, slack: float, weight: float) -> dict:
    """The certified value of the optimised quantity next to the solver's optimum."""
    quantity, certified = _certified_quantity(ccm, result)
    solver_value = optimum / ccm.options.alpha1 if quantity == "condition" else optimum
    return {
        "quantity": quantity,
        "solver_value": solver_value,
        "certified_value": certified,
        "gap": None if not solver_value else certified / solver_value - 1.0,
        "back_off": slack,
        "blend_weight": weight,
    }


def _certified_quantity(ccm: CCMProgram, result: CCMResult) -> tuple[str, float]:
    own = ccm.objective.certified_quantity(ccm, result)
    if own is not None:
        return own
    if ccm.options.objective == "condition":
        return "condition", result.alpha2 / result.alpha1
    if ccm.options.cost_objective == "min_eigenvalue":
        return "alpha1", result.alpha1
    # Mean trace of W_x over the domain: the same functional the program maximised.
    h, n = ccm.halfwidth, ccm.system.nstates
    W_scaled, _ = ccm.to_scaled(result.W, None)
    trace = polynomial_sum(W_scaled.entries[i, i].scale(h[i] ** 2) for i in range(n))
    return "mean trace", float(ccm.mean_value(trace).numeric_coefficients().sum())


def _outcome(ccm: CCMProgram, sol: SOSSolution, times: dict, candidate: bool = False) -> CCMResult:
    """The result of one solve: the metric, its certificate and the verdict.

    A `candidate` (a back-off solve, or the one solve of a program with
    no optimised quantity) that the solver calls ``optimal_inaccurate`` is
    still verified: only the proof decides whether it is kept.
    """
    opts = ccm.options
    result = CCMResult(
        status=Outcome.UNVERIFIED,
        message="",
        system=ccm.system,
        options=opts,
        lam=ccm.lam,
        eps=opts.eps,
        alpha1=opts.alpha1,
        solver=_solver_info(sol),
        times=dict(times),
        sizes=_sizes(ccm, sol),
    )
    if sol.status in (Status.INFEASIBLE, Status.INFEASIBLE_INACCURATE):
        result.status = Outcome.INFEASIBLE
        result.message = (
            f"no metric of this form exists at these settings (solver: {sol.solver_status}); "
            + infeasible_advice(ccm.system, opts)
        )
        return result
    checkable = candidate and sol.status == Status.OPTIMAL_INACCURATE and sol.x is not None
    if not sol.ok and not checkable:
        failed = sol.status == Status.SOLVER_ERROR
        result.status = Outcome.SOLVER_ERROR if failed else Outcome.INACCURATE
        result.message = (
            f"the solver failed ({sol.solver_status}); no metric is reported. Try another solver "
            "or looser tolerances"
            if failed
            else f"the solver stopped with status {sol.status} ({sol.solver_status}); no metric "
            f"is reported. Try more iterations (solver {solver_class(opts.solver).ITERATION_SETTING})"
            " or a smaller domain"
        )
        return result
    result.W, result.rho = ccm.metric_in_user_coordinates(sol.x)
    if isinstance(ccm.alpha2, Polynomial):
        # The certificate must hold the number the solver proved feasible; a
        # hair of slack above it makes the bound strict for the verifier.
        result.alpha2 = float(np.nextafter(sol[ccm.alpha2] * (1 + 1e-9), np.inf))
    else:
        result.alpha2 = ccm.alpha2
    if isinstance(ccm.alpha1, Polynomial):
        result.alpha1 = sol[ccm.alpha1]
    if ccm.form.rate_direction(ccm) is None:
        result.lam = 0.0  # a form without a rate (guaranteed cost) claims none
    result.warnings = gain_warnings(
        result.alpha1, result.alpha2, _rho_max(ccm, result), controlled=ccm.system.ninputs > 0
    )
    if not opts.verify:
        result.certificate = build_certificate(ccm, sol, result)
        result.message = "solved; verification was skipped, so this metric is NOT proved"
        return result
    # Extensions may re-solve their own conditions for the metric found:
    # only for a metric whose own conditions are proved.
    report = None
    if len(first_proof_extensions(ccm)) < len(ccm.extensions):
        result.certificate = build_certificate(ccm, sol, result, with_extensions=False)
        report = _checked(result)
    if report is None or report.proved:
        result.certificate = build_certificate(ccm, sol, result)
        report = _checked(result)
    result.verification = report
    if report.proved:
        result.status = Outcome.VERIFIED
        result.message = "metric found and proved by the independent verifier"
    else:
        result.message = (
            "the solver returned a metric but the verifier could not prove it "
            f"({_first_failure(report)}); it must not be used as a certificate. "
            "Try a larger eps or tighter solver tolerances"
        )
    return result


def _checked(result: CCMResult) -> Any:
    """Verify the result's certificate (repairing the Gram data once if needed)."""
    start = time.perf_counter()
    report = check(result.certificate)
    if not report.proved:
        repaired = project_gram(result.certificate)
        second = check(repaired)
        if second.proved:
            result.certificate, report = repaired, second
    result.times["verify"] = result.times.get("verify", 0.0) + time.perf_counter() - start
    return report


def _rho_max(ccm: CCMProgram, result: CCMResult) -> float | None:
    if result.rho is None or ccm.system.domain is None:
        return None
    points = ccm.system.domain.sample(200, np.random.default_rng(0))
    return float(np.max(np.abs(result.rho.evaluate(points)), initial=0.0)) if len(points) else None


def _first_failure(report: Any) -> str:
    for c in getattr(report, "constraints", ()):
        if not c.proved:
            return f"{c.name}: {c.message}"
    return getattr(report, "message", "not proved")


def _solver_info(sol: SOSSolution) -> dict:
    info = {"status": str(sol.status), "solver_status": sol.solver_status}
    info.update(
        {k: v for k, v in sol.info.items() if isinstance(v, int | float | str | type(None))}
    )
    return info


def _sizes(ccm: CCMProgram, sol: SOSSolution) -> dict:
    return {
        "variables": ccm.program.nvars,
        "gram_blocks": [b.size for b in sol.conic.blocks],
        "equality_rows": sol.conic.nzero,
        "solver_memory_estimate": program_size(sol.conic).memory,
    }


def _too_large(ccm: CCMProgram, message: str, times: dict) -> CCMResult:
    """[scale hook] The result for a program above the memory budget (nothing solved)."""
    size = program_size(ccm.program.compile())
    return CCMResult(
        status=Outcome.TOO_LARGE,
        message=message,
        system=ccm.system,
        options=ccm.options,
        lam=ccm.lam,
        eps=ccm.options.eps,
        alpha1=ccm.options.alpha1,
        times=dict(times),
        sizes={
            "variables": size.variables,
            "gram_blocks": list(size.psd_sides),
            "equality_rows": size.equality_rows,
            "solver_memory_estimate": size.memory,
        },
    )


# ---------------------------------------------------------------------------
# rate search


def _maximize(system: System, opts: CCMOptions, progress: Progress | None) -> CCMResult:
    """Bisection on lambda; the program is built once and moved along the rate."""
    search = opts.lam_search
    if certificate_form(opts.form).condition != "contraction":
        raise ArgumentError(f"form {opts.form!r} has no rate to maximise")
    degree = opts.multiplier_degree
    if degree == "auto" and system.domain is not None:
        degree = 2  # one program for the whole search: no trying 0 first
    opts = dataclasses.replace(opts, lam=search.upper, lam_search=None, multiplier_degree=degree)
    start = time.perf_counter()
    ccm = CCMProgram(system, opts)
    build = time.perf_counter() - start
    steps: list[dict] = []
    best: CCMResult | None = None
    first_infeasible = None
    lo, hi = search.lower, search.upper
    candidates = [search.upper]
    while candidates:
        lam = candidates.pop()
        if ccm.rate_fixed:
            start = time.perf_counter()
            ccm = reduced_program(system, dataclasses.replace(opts, lam=lam))  # [scale hook]
            build = time.perf_counter() - start
        elif ccm.backed_off:
            # The back-off of an optimising step bounds the objective by that
            # step's optimum and maximises the Gram margin instead: kept, it
            # would judge the next rate against the last one's optimum (a
            # rate needing a larger alpha2 would read as infeasible).
            start = time.perf_counter()
            ccm = CCMProgram(system, dataclasses.replace(opts, lam=lam))
            build = time.perf_counter() - start
        else:
            ccm.set_rate(lam)
        result, _, _ = _solve(ccm, {"build": build})
        steps.append(
            {"lambda": lam, "status": str(result.status), "solve": result.times.get("solve")}
        )
        if progress is not None:
            progress(steps[-1])
        if _kept(result, opts):
            best, lo = result, lam
        else:
            hi = lam
            first_infeasible = lam if result.status == Outcome.INFEASIBLE else first_infeasible
        if hi - lo > search.tol and lam != search.lower:
            candidates.append(0.5 * (lo + hi))
    if best is None:
        best = result  # the last step: the reason none was proved
        best.message = (
            f"no verified metric for any lambda in [{search.lower}, {search.upper}]: "
            + best.message
        )
    elif best.lam == search.upper:
        best.warnings.append(
            f"the upper end of the search, lambda = {search.upper:g}, was proved: the largest "
            "rate may be higher; raise lambda.upper"
        )
    best.search = {
        **best.search,
        "best": best.lam if best.W is not None else None,
        "first_infeasible": first_infeasible,
        "upper_bound": hi,
        "steps": steps,
    }
    return best
