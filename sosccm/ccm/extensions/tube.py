"""Synthesis of extension ``tube``: disturbance gain, control bound and W-diagonal bounds.

Scalars ``beta``, ``kappa`` and ``s_1..s_n`` (user coordinates) and, on the
scaled domain (``x = c + H z``, ``W_z = H^-1 W_x H^-1``, ``B_z = H^-1 B``,
``Bw_z = H^-1 Bw``), the conditions

* ``tube_disturbance``: ``[[W_z, Bw_z], [Bw_z', beta I]] >= 0``, which is
  ``T' [[W_x, Bw], [Bw', beta I]] T`` with ``T = blockdiag(H^-1, I)``;
* ``tube_control``: ``[[W_z, rho B_z], [rho B_z', kappa I]] >= 0`` (same T),
  only for a form with a multiplier rho (``rho``); without one (``bperp``,
  run by the min-norm law) there is no kappa and no such condition;
* ``tube_state_<i>``: ``(s_i - W_x,ii) / h_i^2 >= 0`` (``T = [[1 / h_i]]``),

linear in (W, rho, beta, kappa, s). For a non-polynomial Bw
(``System.Bw_model``) the conditions use its polynomial fit, and the
certificate's beta is the true gain derived from the fit's
(:func:`true_gain`, ``docs/tubes.md``). Objective ``tube`` puts beta and
``tube_disturbance`` into the main program and minimises beta
(:mod:`sosccm.ccm.objectives.tube`). Whatever the objective, the
certificate's bounds come from :meth:`TubeSynthesis.tighten`: with (W, rho)
fixed at a candidate whose own conditions are proved, each scalar is its
own small SDP, so the bounds are the tightest this SOS order gives for the
metric found (the corner blocks scaled by ``sigma``, which the congruence
records).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

import numpy as np

from ...certificate.extensions.tube import CONTROL, DISTURBANCE, STATE_PREFIX
from ...errors import OptionError
from ...poly import PolyMatrix, Polynomial, as_polynomial
from ...sos import SOSProgram
from .base import SynthesisExtension, register

__all__ = ["TubeSynthesis", "ROUND_UP", "TIGHTEN_SLACK", "norm_bound", "sqrt_up", "true_gain"]

#: Relative slack added to the solver's beta, kappa, s_i in the certificate.
ROUND_UP = 1e-9
#: Relative slack of the re-solve with the metric fixed (room for the proof).
TIGHTEN_SLACK = 1e-3
#: Domain samples of the estimates that scale the re-solves.
ESTIMATE_SAMPLES = 400


def schur(W: PolyMatrix, C: PolyMatrix, corner: Polynomial) -> PolyMatrix:
    """``[[W, C], [C', corner I]]`` as one polynomial matrix."""
    n, k = W.shape[0], C.shape[1]
    zero = Polynomial.zero(W.variables)
    raw = [[zero] * (n + k) for _ in range(n + k)]
    for i in range(n):
        for j in range(n):
            raw[i][j] = W.entries[i, j]
        for j in range(k):
            raw[i][n + j] = raw[n + j][i] = C.entries[i, j]
    for j in range(k):
        raw[n + j][n + j] = corner
    return PolyMatrix(raw, W.variables)


def _number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float) and np.isfinite(value)


def _lambda_search(value: Any) -> dict[str, Any]:
    """``{lower, upper, steps, refine}`` of the rate line search, checked."""
    where = "extensions.tube.lambda_search"
    if not isinstance(value, Mapping):
        raise OptionError(where, "expected {lower, upper, steps, refine}")
    unknown = sorted(set(value) - {"lower", "upper", "steps", "refine"})
    if unknown:
        raise OptionError(f"{where}.{unknown[0]}", "unknown setting")
    out = {"lower": 0.7, "upper": 0.95, "steps": 6, "refine": 4, **value}
    if not (_number(out["lower"]) and _number(out["upper"]) and 0 < out["lower"] < out["upper"]):
        raise OptionError(where, "needs numbers 0 < lower < upper")
    for key, low, top in (("steps", 1, 50), ("refine", 0, 20)):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= top:
            raise OptionError(f"{where}.{key}", f"expected an integer in {low}..{top}")
    return {k: (float(v) if k in ("lower", "upper") else int(v)) for k, v in out.items()}


class TubeSynthesis(SynthesisExtension):
    """The tube's decision variables and conditions (module docstring)."""

    name = "tube"
    forms = ("rho", "bperp")

    def settings(self, value: Mapping[str, Any], system: Any, options: Any) -> dict[str, Any]:
        unknown = sorted(set(value) - {"control_weight", "lambda_search"})
        if unknown:
            raise OptionError(f"extensions.tube.{unknown[0]}", "unknown setting")
        weight = value.get("control_weight", 0.0)
        if not _number(weight) or not weight >= 0:
            raise OptionError("extensions.tube.control_weight", "expected a number >= 0")
        for key in ("control_weight", "lambda_search"):
            if value.get(key) and options.objective != "tube":
                raise OptionError(f"extensions.tube.{key}", "only used with objective tube")
        out: dict[str, Any] = {"control_weight": float(weight)}
        if value.get("lambda_search") is not None:
            if options.lam_search is not None:
                raise OptionError(
                    "extensions.tube.lambda_search", "give a fixed lambda, not lambda.maximize"
                )
            out["lambda_search"] = _lambda_search(value["lambda_search"])
        if system.Bw is None:
            raise OptionError(
                "extensions.tube",
                "needs a disturbance matrix (disturbance_matrix in the system file, Bw in the API)",
            )
        if system.domain is None:
            raise OptionError("extensions.tube", "needs a domain (the tube holds on it)")
        return out

    def matrices(
        self, program: Any, W: PolyMatrix, rho: Polynomial, beta: Any, kappa: Any, bounds: list
    ) -> dict[str, PolyMatrix]:
        """Its conditions' matrices in z for (W_z, rho_z) and its scalars (numbers or variables)."""
        system = program.system
        states, h, c = system.states, program.halfwidth, program.center
        sub = (states, np.diag(h), c)
        Bw = PolyMatrix(
            [
                [e.substitute_affine(*sub).scale(1.0 / h[i]) for e in row]
                for i, row in enumerate(system.Bw.entries)
            ],
            states,
        )
        out = {DISTURBANCE: schur(W, Bw, as_polynomial(beta, states))}
        if rho is not None:
            rhoB = program.B.map(lambda e: e * rho)
            out[CONTROL] = schur(W, rhoB, as_polynomial(kappa, states))
        for i, s in enumerate(bounds):
            corner = as_polynomial(s, states).scale(1.0 / h[i] ** 2)
            out[f"{STATE_PREFIX}{i}"] = PolyMatrix([[corner - W.entries[i, i]]], states)
        return out

    def analysis_matrices(
        self, program: Any, W: PolyMatrix, rho: Polynomial | None
    ) -> dict[str, PolyMatrix]:
        # The scalars enter only the corners, whose terms every Gram basis
        # reaches; 1 stands for them in the exact analysis.
        names = self.in_main_program(program)
        n = program.system.nstates
        mats = self.matrices(program, W, rho, 1.0, 1.0, [1.0] * n) if names else {}
        return {name: mats[name] for name in names}

    def in_main_program(self, program: Any) -> tuple[str, ...]:
        """The conditions the main program carries: objective tube optimises beta."""
        return (DISTURBANCE,) if program.options.objective == "tube" else ()

    def impose(self, program: Any) -> None:
        # The bounds of the metric found are computed afterwards, with the
        # metric fixed (:meth:`tighten`); only objective tube needs beta here.
        program.extension_vars[self.name] = own = {}
        if not self.in_main_program(program):
            return
        n = program.system.nstates
        own["beta"] = beta = program.program.new_scalar("tube_beta")
        G = self.matrices(program, program.W, program.rho, beta, 1.0, [1.0] * n)[DISTURBANCE]
        program.impose(G, DISTURBANCE)
        # kappa ~ rho^2 B' M B: the mean of rho is its convex (linear) proxy.
        weight = program.options.extensions[self.name]["control_weight"]
        if weight and program.rho is None:
            raise OptionError("extensions.tube.control_weight", "the form has no rho to weigh")
        own["objective"] = beta + program.mean_value(program.rho).scale(weight) if weight else beta

    def condition_names(self, program: Any) -> tuple[str, ...]:
        """Its conditions: disturbance, control (a form with rho only) and one per state."""
        n = program.system.nstates
        control = (CONTROL,) if program.rho is not None else ()
        return (DISTURBANCE, *control, *(f"{STATE_PREFIX}{i}" for i in range(n)))

    def certificate_conditions(self, program: Any) -> tuple[str, ...]:
        # Without the re-solve's data the certificate lacks them and is not proved.
        if program.extension_vars[self.name].get("tightened") is None:
            return ()
        return self.condition_names(program)

    def congruence(self, program: Any, condition: str) -> list[list[float]]:
        h = program.halfwidth
        sigma = program.extension_vars[self.name]["tightened"][condition][3]
        if condition.startswith(STATE_PREFIX):
            return [[sigma / h[int(condition[len(STATE_PREFIX) :])]]]
        k = program.system.Bw.shape[1] if condition == DISTURBANCE else program.system.ninputs
        T = np.diag([*(1.0 / h), *([sigma] * k)])
        return T.tolist()

    def estimates(self, program: Any, W: PolyMatrix, rho: Polynomial | None) -> dict[str, float]:
        """Sampled suprema of ``Bw' W^-1 Bw``, ``rho^2 B' W^-1 B`` and ``W_ii`` (user units), by condition."""
        system, h, c = program.system, program.halfwidth, program.center
        points = system.domain.sample(ESTIMATE_SAMPLES, np.random.default_rng(0))
        z = (np.atleast_2d(points) - c) / h
        n = system.nstates

        def values(M: PolyMatrix) -> np.ndarray:
            rows, cols = M.shape
            out = np.empty((z.shape[0], rows, cols))
            for i in range(rows):
                for j in range(cols):
                    out[:, i, j] = np.asarray(M.entries[i, j].evaluate(z)).reshape(-1)
            return out

        Wv = values(W)
        mats = self.matrices(program, W, rho, 0.0, 0.0, [0.0] * n)
        out = {}
        for name in (DISTURBANCE, CONTROL):
            if name in mats:
                C = values(mats[name])[:, :n, n:]
                S = np.einsum("nik,nij,njl->nkl", C, np.linalg.inv(Wv), C)
                out[name] = float(np.max(np.linalg.eigvalsh(S)))
        out.update({f"{STATE_PREFIX}{i}": float(np.max(Wv[:, i, i]) * h[i] ** 2) for i in range(n)})
        return out

    def tighten(self, program: Any, solution: Any) -> dict[str, Any] | None:
        """Re-solve each scalar with (W, rho) fixed at `solution`: the tightest bounds of that metric.

        With (W, rho) fixed the conditions decouple, one scalar each; each
        is its own small SDP: minimise the scalar ``q``, then keep
        ``q <= (1 + TIGHTEN_SLACK) q*`` and maximise the Gram margin, so that
        the proof has room. Each is scaled by a sampled estimate ``e`` of its
        supremum (``q = e q'``, congruence ``sigma = e^-1/2`` on the corner
        block, or on the whole 1 x 1 condition), so that every SDP has data
        of order one whatever the size of rho. Returns each condition's
        constraint, solution, value and sigma (None if a solve failed).
        """
        if solution is None or solution.x is None:
            return None
        W = program.W.assign(solution.x)
        rho = None if program.rho is None else program.rho.assign(solution.x)
        states = program.system.states
        n = program.system.nstates
        estimates = self.estimates(program, W, rho)
        out: dict[str, Any] = {}
        opts = program.options
        slots = (DISTURBANCE, CONTROL, *(f"{STATE_PREFIX}{i}" for i in range(n)))
        for name in self.condition_names(program):
            k = slots.index(name)
            estimate = max(estimates[name], 1e-12)
            sigma = 1.0 / np.sqrt(estimate)
            sos = SOSProgram(states)
            q = sos.new_scalar("tube_q")
            scalars: list[Any] = [0.0] * (n + 2)
            scalars[k] = q.scale(estimate)
            G = self.matrices(program, W, rho, scalars[0], scalars[1], scalars[2:])[name]
            rows = G.shape[0]
            D = np.eye(rows) * sigma if k >= 2 else np.diag([1.0] * n + [sigma] * (rows - n))
            G = PolyMatrix.from_numbers(D, states) @ G @ PolyMatrix.from_numbers(D, states)
            if program.domain is None:
                c = sos.add_sos_matrix(G, name=name)
            else:
                c = sos.add_nonneg_on(
                    G, program.domain, multiplier_degree=program.multiplier_degree, name=name
                )
            sos.minimize(q)
            first = sos.solve(opts.solver, **dict(opts.solver_options))
            if first.x is None:
                return None
            bound = max(float(first[q]), 0.0) * (1.0 + TIGHTEN_SLACK) + 1e-12
            sos.add_sos(Polynomial.constant(states, bound) - q, name="tube_back_off")
            sos.maximize_gram_margin(1.0)
            second = sos.solve(opts.solver, **dict(opts.solver_options))
            if second.x is None:
                return None
            out[name] = (c, second, float(second[q]) * estimate, float(sigma))
        return out

    def certificate_data(self, program: Any, condition: str, solution: Any) -> tuple[Any, Any]:
        tight = program.extension_vars[self.name].get("tightened")
        if tight is None:
            return program.constraints[condition], solution
        return tight[condition][0], tight[condition][1]

    def fields(self, program: Any, solution: Any) -> dict[str, Any]:
        own = program.extension_vars[self.name]
        own["tightened"] = tight = self.tighten(program, solution)
        names = self.condition_names(program)
        # A failed re-solve leaves the conditions out of the certificate, which
        # the verifier then refuses (required_constraints); the numbers are moot.
        values = {c: 1.0 if tight is None else tight[c][2] for c in names}

        def up(value: float) -> float:
            return float(np.nextafter(max(value, 0.0) * (1 + ROUND_UP), np.inf))

        out: dict[str, Any] = {
            "beta": up(values[DISTURBANCE]),
            "state_bounds": tuple(up(v) for c, v in values.items() if c.startswith(STATE_PREFIX)),
            "disturbances": int(program.system.Bw.shape[1]),
        }
        # No rho (form bperp): no control bound is claimed.
        if CONTROL in values:
            out["kappa"] = up(values[CONTROL])
        model = program.system.Bw_model
        if model is not None:
            alpha1 = program.alpha1
            alpha1 = float(alpha1 if isinstance(alpha1, int | float) else solution[alpha1])
            norm = norm_bound(model.bounds)
            out["disturbance_fit"] = {
                "beta_fit": out["beta"],
                "fit_degree": model.degree,
                "true_Bw": model.true_trees(),
                "bounds": model.bounds,
                "norm": norm,
            }
            out["beta"] = up(float(true_gain(Fraction(out["beta"]), norm, Fraction(alpha1))))
        return out


def sqrt_up(q: Fraction, bits: int = 64) -> Fraction:
    """A rational ``>= sqrt(q)`` within ``2^-bits`` (``q >= 0``)."""
    scale = 1 << bits
    root = math.isqrt(math.ceil(q * scale * scale))
    return Fraction(root + 1, scale)


def norm_bound(bounds: tuple[tuple[Fraction, ...], ...]) -> Fraction:
    """A short decimal ``>= ||e||_F`` (4 significant digits), hence ``>= ||E||_2`` for ``|E| <= e``."""
    value = sqrt_up(sum((v * v for row in bounds for v in row), Fraction(0)))
    if value == 0:
        return Fraction(0)
    scale = Fraction(10) ** (math.floor(math.log10(value)) - 3)
    return math.ceil(value / scale) * scale


def true_gain(beta_fit: Fraction, norm: Fraction, alpha1: Fraction) -> Fraction:
    """An exact ``>= (sqrt(beta_fit) + norm / sqrt(alpha1))^2``: the true Bw's gain bound.

    ``||M^(1/2) Bw|| <= ||M^(1/2) Bw_p|| + ||M^(1/2)|| ||Bw - Bw_p|| <=
    sqrt(beta_fit) + norm / sqrt(alpha1)``, as ``W >= alpha1 I``.
    """
    return (sqrt_up(beta_fit) + norm * sqrt_up(1 / alpha1)) ** 2


register(TubeSynthesis())
