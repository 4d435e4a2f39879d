"""Synthesis of extension ``explicit``: stage 2 of the seed's two-stage explicit feedback.

Stage 1 is an ordinary CCM search; its proved metric ``W(x)`` is then held
fixed and stage 2 searches polynomials ``k(x)`` (one per input, of a given
degree) such that, with ``K = dk/dx`` and the closed loop
``x' = F(x) = f(x) + B k(x)`` (constant ``B``),

    C_k = -d_F W + (A + B K) W + W (A + B K)' + 2 lambda_k W <= -eps_k I

on the domain. With ``W`` fixed, ``d_F W = d_f W + sum_i (B k)_i dW/dx_i`` and
``B K W + W K' B'`` are linear in the coefficients of ``k``, so stage 2 is a
single SOS program (an SDP), solved in the scaled coordinates of the
certificate, ``x = c + H z``, where the condition reads
``-C_k,z - eps_k H^-2 >= 0`` exactly as stage 1's does. ``K`` is a gradient,
so the seed's Poincare condition ``dK_i/dx = (dK_i/dx)'`` holds by
construction and ``u = u_ref + k(x) - k(x_ref)`` integrates the differential
feedback ``delta_u = K delta_x`` exactly.

Before the solve, the exact cancellation analysis of
:mod:`sosccm.ccm.explicit_exact` (the stage-2 counterpart of stage 1's
:func:`~sosccm.ccm.exact_basis.fixpoint`) restricts the law to the exact
affine set ``kappa = kappa_0 + N xi`` on which every term no Gram product
reaches vanishes, and gives the Gram basis; the law is then read back in
rationals, so those terms are exactly zero for the verifier. Optionally
``f(x_eq) + B k(x_eq) = 0`` (the seed's equilibrium constraint) joins those
exact rows, so it holds exactly too.

``lambda_k`` may be below stage 1's rate; ``maximize`` bisects on it. When no
law of the degree exists, the result says so plainly and keeps the stage-1
certificate: whether a curl-free ``K`` always exists when ``W`` does is open
(seed paper, end of the section).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp

from ...certificate.extensions.explicit import CONDITION
from ...certificate.model import Certificate, GramData, SOSConstraintData
from ...certificate.polynomial import ExactPolynomial
from ...errors import ArgumentError, OptionError
from ...poly import PolyMatrix, Polynomial, jacobian, monomials_up_to
from ...poly.exact_io import from_exact, to_exact
from ...sos import SOSProgram
from ...sos.program import multiplier_support, quadratic_form
from ...sos.sets import GeneratorSet
from ...sos.solution import Status
from ...verify import check, project_gram
from ...verify.structure import killing
from ..conditions import contraction_matrix
from ..explicit_exact import affine_law, law_in_user_coordinates, linear_terms
from .base import SynthesisExtension, register

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ...sos.solution import SOSSolution
    from ..options import CCMOptions
    from ..program import CCMProgram
    from ..result import CCMResult
    from ..system import System

__all__ = ["ExplicitResult", "ExplicitSynthesis", "explicit_feedback", "EXPLICIT_DEFAULTS"]

#: Settings of ``metric.extensions.explicit`` (and of :func:`explicit_feedback`).
EXPLICIT_DEFAULTS: dict[str, Any] = {
    "degree": 2,
    "lambda": None,  # stage 1's rate
    "eps": None,  # stage 1's eps
    "maximize": False,
    "tol": 0.01,
    "equilibrium": None,
    "multiplier_degree": 2,
}
MAX_DEGREE = 6
FACIAL_TOL = 1e-6
FACIAL_ROUNDS = 3
UNCANCELLABLE = (
    "no law of this degree satisfies the exact conditions (every term of the condition "
    "that no Gram product reaches must vanish exactly, and the equilibrium when one is asked)"
)
TIGHT = {"clarabel": {"tol_feas": 1e-10, "tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10}}


@dataclasses.dataclass
class ExplicitResult:
    """The outcome of stage 2.

    Attributes
    ----------
    status : {"verified", "infeasible", "unverified", "solver_error"}
        ``"verified"`` only when the independent verifier proved the whole
        certificate (stage-1 metric and the law).
    message : str
    certificate : Certificate
        With the law when verified; otherwise the stage-1 certificate, unchanged.
    lam : float or None
        The proved ``lambda_k`` (None when none was proved).
    verification : VerificationReport or None
    steps : list of dict
        ``{"lambda", "status"}`` per solve (one, or the bisection's).
    times : dict
        ``"solve"``, ``"verify"`` and ``"total"`` in seconds.
    """

    status: str
    message: str
    certificate: Certificate
    lam: float | None = None
    verification: Any | None = None
    steps: list[dict] = dataclasses.field(default_factory=list)
    times: dict[str, float] = dataclasses.field(default_factory=dict)

    @property
    def verified(self) -> bool:
        """True only when the verifier proved the law."""
        return self.status == "verified"


def check_settings(value: Mapping[str, Any], n: int, m: int, constant_b: bool) -> dict[str, Any]:
    """Validate and complete the settings (``OptionError("extensions.explicit...")``)."""
    key = "extensions.explicit"
    if not isinstance(value, Mapping):
        raise OptionError(key, "expected a mapping of settings (degree, lambda, ...)")
    unknown = sorted(set(value) - set(EXPLICIT_DEFAULTS))
    if unknown:
        raise OptionError(
            f"{key}.{unknown[0]}", f"unknown setting; known: {', '.join(EXPLICIT_DEFAULTS)}"
        )
    if m == 0:
        raise OptionError(key, "an explicit feedback law needs inputs")
    if not constant_b:
        raise OptionError(
            key,
            "B depends on the state: the closed loop's differential dynamics then carry the "
            "term (dB/dx dx) k(x), which stage 2 does not prove; an explicit law needs a "
            "constant B",
        )
    out = {**EXPLICIT_DEFAULTS, **dict(value)}
    degree = out["degree"]
    if isinstance(degree, bool) or not isinstance(degree, int) or not 1 <= degree <= MAX_DEGREE:
        raise OptionError(f"{key}.degree", f"expected an integer from 1 to {MAX_DEGREE}")
    for name in ("lambda", "eps"):
        v = out[name]
        if v is not None and (isinstance(v, bool) or not float(v) > 0 or not np.isfinite(v)):
            raise OptionError(f"{key}.{name}", "expected a positive number")
    if not isinstance(out["maximize"], bool):
        raise OptionError(f"{key}.maximize", "expected true or false")
    if not 0 < float(out["tol"]) < 1:
        raise OptionError(f"{key}.tol", "expected a number in (0, 1)")
    md = out["multiplier_degree"]
    if isinstance(md, bool) or not isinstance(md, int) or md < 0 or md % 2:
        raise OptionError(f"{key}.multiplier_degree", "expected an even integer >= 0")
    eq = out["equilibrium"]
    if eq is not None:
        eq = [Fraction(v) for v in eq] if isinstance(eq, Sequence) else None
        if eq is None or len(eq) != n:
            raise OptionError(f"{key}.equilibrium", f"expected a list of {n} numbers")
        out["equilibrium"] = eq
    return out


class Stage2Program:
    """The stage-2 SOS program at one rate, in the certificate's scaled coordinates.

    The law's coefficients ``kappa`` (in ``z``) range over the exact affine
    set of :func:`~sosccm.ccm.explicit_exact.affine_law`, ``kappa = kappa_0 +
    N xi``, and the condition's Gram basis is the one found there; the
    program searches ``xi``. ``program`` is None when that set is empty (no
    law of the degree cancels the terms no Gram product reaches). `shared`
    carries the exact linear parts (:func:`~sosccm.ccm.explicit_exact.linear_terms`)
    from one program of the same certificate and degree to the next.
    """

    def __init__(
        self,
        cert: Certificate,
        degree: int,
        lam: float,
        eps: float,
        settings: dict,
        restrict: np.ndarray | None = None,
        shared: dict | None = None,
    ):
        states = cert.states
        n, m = cert.nstates, len(cert.inputs)
        self.cert, self.states = cert, states
        self.c = np.array([float(v) for v in cert.scaling_center])
        self.h = np.array([float(v) for v in cert.scaling_halfwidth])
        c, h = self.c, self.h
        self.sub = (states, np.diag(h), c)
        D = PolyMatrix.from_numbers(np.diag(1.0 / h), states)
        Wx = PolyMatrix([[from_exact(p, states) for p in row] for row in cert.W], states)
        self.Wz = D @ Wx.substitute_affine(*self.sub) @ D
        self.fz = [
            from_exact(p, states).substitute_affine(*self.sub).scale(1.0 / h[i])
            for i, p in enumerate(cert.f)
        ]
        self.Bz = (
            np.array(
                [[float(p.coefficients[0]) if p.exponents else 0.0 for p in row] for row in cert.B]
            )
            / h[:, None]
        )
        self.lam, self.eps = lam, eps
        self.congruence = tuple(map(tuple, np.diag(1.0 / h).tolist()))
        mindegree = 0 if settings["equilibrium"] is not None else 1
        self.monomials = [monomials_up_to(n, degree, mindegree)] * m
        gens = GeneratorSet.of(cert.domain) if cert.domain.kind != "global" else None
        self.domain = None
        if gens is not None:
            self.domain = GeneratorSet(
                states,
                tuple(g.substitute_affine(*self.sub) for g in gens.inequalities),
                tuple(q.substitute_affine(*self.sub) for q in gens.equalities),
            )
        md = settings["multiplier_degree"]
        # The structural support: the condition with one column per coefficient.
        generic = _generic_law(states, self.monomials)
        G = self._condition(generic)
        extra = None
        if self.domain is not None:
            aux = tuple(f"_y{a}" for a in range(n))
            form = quadratic_form(G, aux)
            extra = multiplier_support(G.degree, self.domain, md, n, target=form)
        T = [[Fraction(v) for v in row] for row in self.congruence]
        shared = {} if shared is None else shared
        if shared.get("law") != (degree, mindegree):
            shared.update(law=(degree, mindegree), linear=linear_terms(cert, self.monomials, T))
        self.affine = affine_law(
            cert,
            self.monomials,
            Fraction(lam),
            Fraction(eps),
            T,
            extra,
            settings["equilibrium"],
            restrict,
            shared["linear"],
        )
        self.program: SOSProgram | None = None
        if self.affine is None:
            return
        self.program = program = SOSProgram(states)
        self.kappa = self._kappa(program, generic)
        G = self._condition(self.kappa)
        basis = self.affine.basis
        if self.domain is None:
            self.constraint = program.add_sos_matrix(G, name=CONDITION, basis=basis)
        else:
            self.constraint = program.add_nonneg_on(
                G, self.domain, multiplier_degree=md, name=CONDITION, basis=basis
            )
        program.maximize_gram_margin(1.0)

    def _kappa(self, program: SOSProgram, generic: list[Polynomial]) -> list[Polynomial]:
        """``kappa = kappa_0 + N xi`` as polynomials in z with decision variables ``xi``."""
        states, affine = self.states, self.affine
        sizes = [e.shape[0] for e in self.monomials]
        starts = np.cumsum([0, *sizes])
        fixed = [
            Polynomial(
                states,
                e,
                np.array([float(v) for v in affine.particular[starts[a] : starts[a + 1]]]).reshape(
                    -1, 1
                ),
            )
            for a, e in enumerate(self.monomials)
        ]
        self._xi_offset = program.nvars
        if not affine.directions:
            return fixed
        N = np.array([[float(v) for v in col] for col in affine.directions]).T
        image = program.new_matrix_in_image(PolyMatrix([generic], states), N, name="xi")
        return [fixed[a] + image.entries[0, a] for a in range(len(generic))]

    def _condition(self, kappa: list[Polynomial]) -> PolyMatrix:
        """``-C_k - eps H^-2`` in z for the law `kappa` (the matrix proved PSD)."""
        states, n, m = self.states, len(self.states), len(kappa)
        Bz = self.Bz
        F = [
            self.fz[i]
            + sum(
                (kappa[a].scale(Bz[i, a]) for a in range(m) if Bz[i, a]),
                Polynomial.zero(states),
            )
            for i in range(n)
        ]
        A = jacobian(tuple(F), states)
        B = PolyMatrix.from_numbers(Bz, states)
        C = contraction_matrix(self.Wz, tuple(F), A, B, None, self.lam)
        return -C - PolyMatrix.from_numbers(np.diag(1.0 / self.h**2), states) * self.eps

    def law(self, x: np.ndarray) -> tuple[ExactPolynomial, ...]:
        """``k`` in user coordinates, ``k(x) = kappa((x - c) / h)``, exactly.

        ``kappa = kappa_0 + N xi`` in rationals, so the exact rows of the
        analysis (the stranded terms, the equilibrium) hold exactly.
        """
        count = len(self.affine.directions)
        xi = x[self._xi_offset : self._xi_offset + count]
        kappa = self.affine.combine(xi)
        return law_in_user_coordinates(self.cert, self.monomials, kappa)

    def constraint_data(self, sol: SOSSolution, eps: Fraction) -> SOSConstraintData:
        c = self.constraint
        variables = tuple(c.certified.variables)
        return SOSConstraintData(
            name=CONDITION,
            condition=CONDITION,
            margin=eps,
            congruence=self.congruence,
            variables=variables,
            sos=_gram(sol.gram(c)),
            multipliers=tuple((i, _gram(g)) for i, g in sol.multiplier_grams(c)),
            equality_multipliers=tuple(
                (j, to_exact(t.assign(sol.x), variables)) for j, t in c.equality_multipliers
            ),
        )

    def facially_reduced(self, sol: SOSSolution) -> np.ndarray | None:
        """The Gram basis without the monomials the solution leaves at zero (None: none).

        A condition with no strictly feasible Gram matrix (some monomial's
        diagonal forced to zero) ends at a margin of about 0, where no exact
        proof holds; dropping those monomials and re-running the analysis
        (which then strands their terms and imposes them exactly) gives the
        face on which a margin exists, as stage 1 does.
        """
        diag = np.diag(sol.gram(self.constraint).Q)
        keep = diag > FACIAL_TOL * max(float(diag.max(initial=0.0)), FACIAL_TOL)
        if keep.all() or not keep.any():
            return None
        return self.constraint.gram.basis[keep]


def _generic_law(states: tuple[str, ...], monomials: list[np.ndarray]) -> list[Polynomial]:
    """The law with one coefficient column per coefficient: columns ``1..K``, input by input."""
    size = sum(e.shape[0] for e in monomials)
    out, offset = [], 1
    for e in monomials:
        t = e.shape[0]
        cols = sp.csr_array(
            (np.ones(t), (np.arange(t), offset + np.arange(t))), shape=(t, 1 + size)
        )
        out.append(Polynomial(states, e, cols))
        offset += t
    return out


def _gram(gram: Any) -> GramData:
    Q = np.asarray(gram.Q, dtype=float)
    return GramData(basis=np.asarray(gram.basis), gram=0.5 * (Q + Q.T))


def _attempt(
    cert: Certificate,
    settings: dict,
    lam: float,
    eps: Fraction,
    solver: str,
    times: dict,
    shared: dict,
) -> tuple[str, Certificate | None, Any, str]:
    """Solve and verify stage 2 at one rate: (status, certificate, report, why).

    Each round builds the exact analysis and the program, solves it (then
    once more with tight tolerances) and verifies; a round whose Gram matrix
    leaves monomials at zero is followed by one on the facially reduced
    basis, up to ``FACIAL_ROUNDS`` rounds.
    """
    report, restrict = None, None
    for _ in range(FACIAL_ROUNDS):
        start = time.perf_counter()
        stage = Stage2Program(cert, settings["degree"], lam, float(eps), settings, restrict, shared)
        times["analysis"] = times.get("analysis", 0.0) + time.perf_counter() - start
        if stage.program is None:
            return "infeasible", None, None, "exact analysis: " + UNCANCELLABLE
        for tight in (False, True):
            start = time.perf_counter()
            sol = stage.program.solve(solver, **(TIGHT.get(solver, {}) if tight else {}))
            times["solve"] = times.get("solve", 0.0) + time.perf_counter() - start
            if sol.status in (Status.INFEASIBLE, Status.INFEASIBLE_INACCURATE):
                return "infeasible", None, None, f"solver: {sol.solver_status}"
            if sol.x is None or sol.status not in (Status.OPTIMAL, Status.OPTIMAL_INACCURATE):
                why = f"solver status {sol.status} ({sol.solver_status})"
                return "solver_error", None, None, why
            fields = {
                "k": stage.law(sol.x),
                "lambda": Fraction(lam),
                "eps": eps,
                "equilibrium": settings["equilibrium"],
            }
            candidate = dataclasses.replace(
                cert,
                extensions={**cert.extensions, "explicit": fields},
                constraints=(
                    *(c for c in cert.constraints if c.condition != CONDITION),
                    stage.constraint_data(sol, eps),
                ),
                verification=None,
                sha256="",
                sha256_ok=True,
            )
            start = time.perf_counter()
            report = check(candidate)
            if not report.proved:
                repaired = project_gram(candidate)
                second = check(repaired)
                if second.proved:
                    candidate, report = repaired, second
            times["verify"] = times.get("verify", 0.0) + time.perf_counter() - start
            if report.proved:
                return "verified", candidate, report, "proved"
        restrict = stage.facially_reduced(sol)
        if restrict is None:
            break
    return "unverified", None, report, report.message if report is not None else "not proved"


def explicit_feedback(
    certificate: Certificate,
    *,
    degree: int = 2,
    lam: float | None = None,
    eps: float | None = None,
    maximize: bool = False,
    tol: float = 0.01,
    equilibrium: Sequence[float] | None = None,
    multiplier_degree: int = 2,
    solver: str = "clarabel",
) -> ExplicitResult:
    """Stage 2: a proved explicit law ``u = u_ref + k(x) - k(x_ref)`` for a proved metric.

    Parameters
    ----------
    certificate : Certificate
        A stage-1 certificate (form rho or bperp, constant B) that the
        verifier proves; it is checked first.
    degree : int, default 2
        Degree of each ``k_i`` (1 to 6).
    lam : float, optional
        The rate ``lambda_k`` (default: stage 1's); with ``maximize`` the
        upper end of the bisection.
    eps : float, optional
        The margin ``eps_k`` (default: stage 1's eps).
    maximize : bool, default False
        Bisect on ``lambda_k`` in ``(0, lam]`` to relative tolerance `tol`.
    equilibrium : sequence of float, optional
        ``x_eq`` with ``f(x_eq) + B k(x_eq) = 0`` imposed (and proved exactly).
    multiplier_degree : int, default 2
    solver : str, default "clarabel"

    Returns
    -------
    ExplicitResult
        ``verified`` only when the verifier proved the metric and the law;
        otherwise the stage-1 certificate is returned unchanged and the
        message says why, plainly.

    Raises
    ------
    ArgumentError
        If the certificate is not proved, has no inputs or a state-dependent B, or
        its W changes along the input directions (a B-perp metric may).
    """
    start = time.perf_counter()
    if not isinstance(certificate, Certificate):
        raise ArgumentError("explicit_feedback: expected a Certificate")
    n, m = certificate.nstates, len(certificate.inputs)
    constant_b = all(p.is_constant() for row in certificate.B for p in row)
    raw = {
        "degree": degree,
        "lambda": lam,
        "eps": eps,
        "maximize": maximize,
        "tol": tol,
        "equilibrium": None if equilibrium is None else list(equilibrium),
        "multiplier_degree": multiplier_degree,
    }
    try:
        settings = check_settings(raw, n, m, constant_b)
    except OptionError as exc:
        raise ArgumentError(str(exc)) from None
    full = killing(certificate)
    if m and not full.ok:
        raise ArgumentError(
            "explicit_feedback: an explicit law needs dW/dx B = 0 on all of W (its tracking "
            f"loop moves W along B), but {full.message}; synthesize the metric with "
            "extensions={'explicit': ...} or with W free of the actuated states"
        )
    base = dataclasses.replace(
        certificate,
        extensions={k: v for k, v in certificate.extensions.items() if k != "explicit"},
        constraints=tuple(c for c in certificate.constraints if c.condition != CONDITION),
        sha256="",
        sha256_ok=True,
    )
    first = check(base)
    if not first.proved:
        raise ArgumentError(
            f"explicit_feedback: the stage-1 certificate is not proved ({first.message}); "
            "stage 2 needs a proved metric"
        )
    upper = float(base.lam if settings["lambda"] is None else settings["lambda"])
    eps_k = Fraction(base.eps if settings["eps"] is None else float(settings["eps"]))
    times: dict[str, float] = {}
    shared: dict = {}  # the exact linear parts, for every rate (Stage2Program)
    steps: list[dict] = []
    best: tuple[float, Certificate, Any] | None = None
    last_why = ""
    statuses: list[str] = []
    candidates = [upper]
    lo, hi = 0.0, upper
    while candidates:
        rate = candidates.pop()
        status, cert, report, why = _attempt(base, settings, rate, eps_k, solver, times, shared)
        steps.append({"lambda": rate, "status": status})
        statuses.append(status)
        last_why = why
        if status == "verified":
            best, lo = (rate, cert, report), rate
        else:
            hi = rate
        if settings["maximize"] and hi - lo > settings["tol"] * upper:
            candidates.append(0.5 * (lo + hi))
    times["total"] = time.perf_counter() - start
    if best is not None:
        rate, cert, report = best
        return ExplicitResult(
            "verified",
            f"explicit law of degree {settings['degree']} proved at lambda_k = {rate:g} "
            "(u = u_ref + k(x) - k(x_ref); K = dk/dx is curl-free by construction)",
            cert,
            rate,
            report,
            steps,
            times,
        )
    status = "infeasible" if set(statuses) == {"infeasible"} else "unverified"
    what = (
        "no polynomial feedback k(x) of this degree makes the closed loop contract in the "
        f"stage-1 metric ({last_why})"
        if status == "infeasible"
        else f"stage 2 gave no proved law ({last_why})"
    )
    message = (
        f"stage 2 {status}: {what} at lambda_k <= {upper:g} (degree {settings['degree']}). "
        "Whether a curl-free K = dk/dx exists whenever the metric does is an open question "
        "(seed paper); the stage-1 metric is kept, still proved, with its geodesic controller. "
        "Try a higher degree or a smaller lambda."
    )
    return ExplicitResult(status, message, base, None, first, steps, times)


class ExplicitSynthesis(SynthesisExtension):
    """``metric.extensions.explicit``: stage 2 runs after stage 1 is proved."""

    name = "explicit"
    forms = ("rho", "bperp")
    stage = 2
    # The tracking loop x' = f + B k + B (u_ref - k(x_ref)) moves W along B by
    # the reference's term: its claim needs dW/dx B = 0 on all of W.
    full_killing = True

    def settings(
        self, value: Mapping[str, Any], system: System, options: CCMOptions
    ) -> dict[str, Any]:
        return check_settings(value, system.nstates, system.ninputs, system.constant_B)

    def impose(self, program: CCMProgram) -> None:
        """Nothing in stage 1: the law is searched with the proved metric fixed."""

    def fields(self, program: CCMProgram, solution: SOSSolution) -> dict[str, Any]:
        raise ArgumentError("extension 'explicit' is a second stage; it has no stage-1 fields")

    def second_stage(self, result: CCMResult, settings: Mapping[str, Any]) -> CCMResult:
        """Run :func:`explicit_feedback` on a verified result and fold its outcome in."""
        if not result.verified:
            return result
        s = dict(settings)
        out = explicit_feedback(
            result.certificate,
            degree=s["degree"],
            lam=s["lambda"],
            eps=s["eps"],
            maximize=s["maximize"],
            tol=s["tol"],
            equilibrium=s["equilibrium"],
            multiplier_degree=s["multiplier_degree"],
            solver=result.options.solver,
        )
        result.search["explicit"] = {"status": out.status, "lambda": out.lam, "steps": out.steps}
        result.times["explicit"] = out.times.get("total", 0.0)
        if out.verified:
            result.certificate, result.verification = out.certificate, out.verification
            result.message += "; " + out.message
        else:
            result.warnings.append(out.message)
        return result


register(ExplicitSynthesis())
