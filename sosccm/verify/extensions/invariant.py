"""Verifier of extension ``invariant``: the region ``V_inner >= inner, V <= outer`` traps the flow.

From the certificate alone, exactly: ``dV/dt = sum_i f_i dV/dx_i`` and the four
1 x 1 matrices ``[-dV/dt + t_o (outer - V)]``, ``[dV/dt + t_i (V - inner)]``,
``[f' f]`` and ``[V - sigma x' x]`` (see
:mod:`sosccm.certificate.extensions.invariant`). Its checks: the domain is
exactly that annulus (so its boundary lies in the two level sets), and the
``sublevel_bounded`` constraint carries no multiplier (so it holds for every
x, not only on the domain).
"""

from __future__ import annotations

from fractions import Fraction

from sosccm.certificate.extensions.invariant import GLOBAL_CONDITION
from sosccm.certificate.model import Certificate
from sosccm.exact.poly import Poly, add_into, const, diff, from_exact, mul
from sosccm.verify.extensions.base import ExactExtension, register
from sosccm.verify.matrices import MetricParts, PolyMatrix
from sosccm.verify.structure import CheckResult

__all__ = ["InvariantVerifier"]


def _level(V: Poly, level: Fraction, sign: int, n: int) -> Poly:
    """``sign * (V - level)``."""
    out: Poly = {}
    add_into(out, V, sign)
    add_into(out, const(Fraction(level), n), -sign)
    return out


def _rate(V: Poly, f: list[Poly]) -> Poly:
    """``dV/dt = sum_i f_i dV/dx_i``."""
    out: Poly = {}
    for i, fi in enumerate(f):
        d = diff(V, i)
        if d and fi:
            add_into(out, mul(fi, d))
    return out


class InvariantVerifier(ExactExtension):
    """The exact matrices and checks of the invariant annulus."""

    name = "invariant"

    def matrices(self, cert: Certificate, parts: MetricParts) -> dict[str, PolyMatrix]:
        fields = cert.extensions[self.name]
        n = parts.n
        V, U = from_exact(fields["V"]), from_exact(fields["V_inner"])
        outer: Poly = {}
        add_into(outer, _rate(V, parts.f), -1)
        add_into(outer, mul(from_exact(fields["t_outer"]), _level(V, fields["outer"], -1, n)))
        inner: Poly = {}
        add_into(inner, _rate(U, parts.f))
        add_into(inner, mul(from_exact(fields["t_inner"]), _level(U, fields["inner"], 1, n)))
        flow: Poly = {}
        for fi in parts.f:
            add_into(flow, mul(fi, fi))
        bounded: Poly = dict(V)
        for i in range(n):
            e = tuple(2 if j == i else 0 for j in range(n))
            add_into(bounded, {e: -Fraction(fields["sigma"])})
        return {
            "invariant_outer": [[outer]],
            "invariant_inner": [[inner]],
            "flow_nonzero": [[flow]],
            "sublevel_bounded": [[{k: v for k, v in bounded.items() if v}]],
        }

    def checks(self, cert: Certificate) -> list[CheckResult]:
        fields = cert.extensions[self.name]
        n = cert.nstates
        V, U = from_exact(fields["V"]), from_exact(fields["V_inner"])
        expected = {
            frozenset(_level(U, fields["inner"], 1, n).items()),
            frozenset(_level(V, fields["outer"], -1, n).items()),
        }
        domain = cert.domain
        found = [frozenset(from_exact(g).items()) for g in domain.inequalities()]
        exact = (
            domain.kind == "semialgebraic"
            and not domain.equalities()
            and len(found) == 2
            and set(found) == expected
        )
        out = [
            CheckResult(
                "invariant.domain",
                exact,
                "the domain is exactly {V_inner >= inner, V <= outer}"
                if exact
                else "the domain is not exactly {V_inner - inner >= 0, outer - V >= 0}: the level-set "
                "conditions would not bound it",
            )
        ]
        bad = [
            i
            for i, c in enumerate(cert.constraints)
            if c.condition == GLOBAL_CONDITION and (c.multipliers or c.equality_multipliers)
        ]
        out.append(
            CheckResult(
                "invariant.bounded",
                not bad,
                "V - sigma x'x >= offset is proved for every x (no multipliers): the region is "
                "bounded"
                if not bad
                else f"constraints{bad}: sublevel_bounded must hold globally (no multipliers)",
            )
        )
        return out


register(InvariantVerifier())
