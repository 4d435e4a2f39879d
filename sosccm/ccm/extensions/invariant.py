"""Synthesis of extension ``invariant``: SOS proofs that an annulus of V traps the flow.

``V``, ``inner`` and ``outer`` are given (``metric.extensions.invariant``);
the domain must be the annulus ``inner <= V <= outer``. In the scaled
coordinates ``x = c + H z`` of the program, with ``V_z(z) = V(c + H z)`` and
``dV/dt = grad_z V_z . f_z`` (the chain rule: ``grad_z V_z = H grad_x V``,
``f_z = H^-1 f``), it imposes on the domain (free polynomials ``t_o``,
``t_i`` of degree ``t_degree``)

    -dV/dt + t_o (outer - V) - margin >= 0,    dU/dt + t_i (U - inner) - margin >= 0     (U = V_inner, default V),
    sum_i (h_i f_z,i)^2 - flow_margin >= 0,

and, globally (an SOS matrix, no multipliers),
``V_z - sigma sum_i (c_i + h_i z_i)^2 - offset >= 0``. See
:mod:`sosccm.certificate.extensions.invariant` for what they prove.
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np
import sympy

from ...errors import OptionError
from ...expression import ExpressionError, parse_expression, parse_number
from ...poly import PolyMatrix, Polynomial, polynomial_sum
from ...poly.exact_io import exact_from_expression, from_exact, to_exact
from .base import SynthesisExtension, register

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ...sos.solution import SOSSolution
    from ..options import CCMOptions
    from ..program import CCMProgram
    from ..system import System

__all__ = ["InvariantSynthesis", "INVARIANT_DEFAULTS"]

INVARIANT_DEFAULTS: dict[str, Any] = {
    "V": None,
    "V_inner": None,
    "inner": None,
    "outer": None,
    "margin": 1e-3,
    "flow_margin": 1e-3,
    "sigma": 1e-3,
    "offset": -1.0,
    "t_degree": 2,
}


def _polynomial(value: Any, system: System, where: str) -> Any:
    """An exact polynomial in the states; text goes through the safe expression parser."""
    if isinstance(value, str):
        symbols = {s: sympy.Symbol(s) for s in system.states}
        try:
            value = parse_expression(value, symbols, where)
        except ExpressionError as exc:
            raise OptionError(where, str(exc)) from None
    return exact_from_expression(value, system.states, where)


class InvariantSynthesis(SynthesisExtension):
    """``metric.extensions.invariant: {V, inner, outer, ...}`` (see the module docstring)."""

    name = "invariant"
    forms = ("transverse", "analysis")

    def settings(
        self, value: Mapping[str, Any], system: System, options: CCMOptions
    ) -> dict[str, Any]:
        key = "extensions.invariant"
        if not isinstance(value, Mapping):
            raise OptionError(key, "expected a mapping with V, inner and outer")
        unknown = sorted(set(value) - set(INVARIANT_DEFAULTS))
        if unknown:
            raise OptionError(f"{key}.{unknown[0]}", "unknown setting")
        if system.ninputs:
            raise OptionError(key, "an invariant region is for autonomous systems (no inputs)")
        out = {**INVARIANT_DEFAULTS, **dict(value)}
        for k in ("V", "inner", "outer"):
            if out[k] is None:
                raise OptionError(f"{key}.{k}", "required")
        out["V"] = _polynomial(out["V"], system, f"{key}.V")
        inner_v = out["V"] if out["V_inner"] is None else out["V_inner"]
        out["V_inner"] = _polynomial(inner_v, system, f"{key}.V_inner")
        for k in ("inner", "outer", "margin", "flow_margin", "sigma", "offset"):
            v = out[k]
            try:
                if isinstance(v, str):  # a system file's "6/5": the safe parser, exactly
                    v = parse_number(v, f"{key}.{k}")
                out[k] = Fraction(v) if isinstance(v, (int, float, Fraction)) else Fraction(str(v))
            except (TypeError, ValueError, ZeroDivisionError, ExpressionError):
                raise OptionError(f"{key}.{k}", "expected a number") from None
        if out["V_inner"] == out["V"] and not out["inner"] < out["outer"]:
            raise OptionError(key, "inner must be below outer")
        for k in ("margin", "flow_margin", "sigma"):
            if out[k] <= 0:
                raise OptionError(f"{key}.{k}", "must be > 0")
        if not isinstance(out["t_degree"], int) or not 0 <= out["t_degree"] <= 8:
            raise OptionError(f"{key}.t_degree", "expected an integer from 0 to 8")
        if system.domain is None or system.domain.kind != "semialgebraic":
            raise OptionError(key, "the domain must be the annulus {inner <= V <= outer}")
        return out

    def _settings(self, program: CCMProgram) -> dict[str, Any]:
        return program.options.extensions[self.name]

    def impose(self, program: CCMProgram) -> None:
        s = self._settings(program)
        states = program.system.states
        c, h = program.center, program.halfwidth
        V = from_exact(s["V"], states).substitute_affine(states, np.diag(h), c)
        U = from_exact(s["V_inner"], states).substitute_affine(states, np.diag(h), c)
        fz = program.f
        Vdot = polynomial_sum(V.diff(i) * fz[i] for i in range(len(states)))
        Udot = polynomial_sum(U.diff(i) * fz[i] for i in range(len(states)))
        one = Polynomial.constant(states, 1.0)

        def number(v: Fraction) -> Polynomial:
            return one.scale(float(v))

        sos = program.program
        program.invariant_multipliers = t = {
            "outer": sos.new_free_poly(states, s["t_degree"], name="invariant.t_outer"),
            "inner": sos.new_free_poly(states, s["t_degree"], name="invariant.t_inner"),
        }
        outer = -Vdot + t["outer"] * (number(s["outer"]) - V) - number(s["margin"])
        inner = Udot + t["inner"] * (U - number(s["inner"])) - number(s["margin"])
        flow = polynomial_sum((fz[i] * fz[i]).scale(h[i] ** 2) for i in range(len(states)))
        program.impose(PolyMatrix([[outer]], states), "invariant_outer")
        program.impose(PolyMatrix([[inner]], states), "invariant_inner")
        program.impose(PolyMatrix([[flow - number(s["flow_margin"])]], states), "flow_nonzero")
        z = [Polynomial.variable(states, v) for v in states]
        square = polynomial_sum(
            (z[i].scale(h[i]) + number(Fraction(c[i]))) ** 2 for i in range(len(states))
        )
        bounded = V - square.scale(float(s["sigma"])) - number(s["offset"])
        constraint = sos.add_sos_matrix(PolyMatrix([[bounded]], states), name="sublevel_bounded")
        program.constraints["sublevel_bounded"] = constraint

    def congruence(self, program: CCMProgram, condition: str) -> list[list[float]]:
        """Its conditions are 1 x 1: T = [[1]] (margins: the certificate side's)."""
        return [[1.0]]

    def fields(self, program: CCMProgram, solution: SOSSolution) -> dict[str, Any]:
        s = self._settings(program)
        states = program.system.states
        inv = (states, np.diag(1.0 / program.halfwidth), -program.center / program.halfwidth)
        t = {
            k: to_exact(p.assign(solution.x).in_variables(states).substitute_affine(*inv), states)
            for k, p in program.invariant_multipliers.items()
        }
        return {
            "V": s["V"],
            "V_inner": s["V_inner"],
            "t_outer": t["outer"],
            "t_inner": t["inner"],
            **{k: s[k] for k in ("inner", "outer", "margin", "flow_margin", "sigma", "offset")},
        }


register(InvariantSynthesis())
