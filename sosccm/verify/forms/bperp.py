"""Verifier of form ``bperp``: ``P = d_f W - A W - W A' - 2 lambda W`` seen through ``Bperp``.

The claim ``T' (P - eps I) T >= 0`` with ``B' T = 0`` and ``rank T = n - rank B``
is ``Bperp' (-d_f W + A W + W A' + 2 lambda W) Bperp <= -eps I`` (T spans the
null space of ``B'``). B must be constant. Along the input directions the form
needs only ``Bperp' (d_{b_j} W - (db_j/dx) W - W (db_j/dx)') Bperp = 0``
(:func:`~sosccm.verify.structure.projected_killing`), not ``dW/dx B = 0``
on all of W.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

from sosccm.certificate.model import Certificate
from sosccm.exact.linalg import exact_rank
from sosccm.verify.forms.base import ExactForm, register
from sosccm.verify.matrices import MetricParts, PolyMatrix
from sosccm.verify.structure import CheckResult, projected_killing

__all__ = ["BperpVerifier"]


class BperpVerifier(ExactForm):
    """The exact matrix of the B-perp form and its congruence check."""

    name = "bperp"

    def matrix(self, cert: Certificate, parts: MetricParts) -> PolyMatrix:
        return parts.contraction(cert.lam)

    def checks(self, cert: Certificate) -> list[CheckResult]:
        constant = all(p.is_constant() for row in cert.B for p in row)
        message = "B is constant" if constant else "form bperp needs a constant B"
        return [projected_killing(cert), CheckResult("constant_B", constant, message)]

    def congruence(self, cert: Certificate, T: Sequence[Sequence[Fraction]]) -> tuple[bool, str]:
        n, m = cert.nstates, len(cert.inputs)
        if not all(p.is_constant() for row in cert.B for p in row):
            return False, "form bperp needs a constant B"
        B = [[sum(p.coefficients, Fraction(0)) for p in row] for row in cert.B]
        k = len(T[0])
        BtT = [[sum(B[r][a] * T[r][q] for r in range(n)) for q in range(k)] for a in range(m)]
        nonzero = any(v != 0 for row in BtT for v in row)
        rank_T, rank_B = exact_rank(T), exact_rank(B)
        ok = not nonzero and rank_T == k == n - rank_B
        if ok:
            return True, f"B'T = 0, rank T = {k} = n - rank B"
        return False, (
            f"need B'T = 0 (nonzero: {nonzero}) and rank T = {rank_T} = k = {k} ="
            f" n - rank B = {n - rank_B}"
        )


register(BperpVerifier())
