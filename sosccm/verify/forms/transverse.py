"""Verifier of form ``transverse``: ``P = d_f W - A W - W A' + rho f f' - 2 lambda W``."""

from __future__ import annotations

from sosccm.certificate.model import Certificate
from sosccm.exact.poly import add_into, from_exact, mul
from sosccm.verify.forms.base import ExactForm, register
from sosccm.verify.matrices import MetricParts, PolyMatrix
from sosccm.verify.structure import CheckResult

__all__ = ["TransverseVerifier"]


class TransverseVerifier(ExactForm):
    """The exact transverse contraction matrix (``Q = f f'`` in place of ``B B'``)."""

    name = "transverse"

    def matrix(self, cert: Certificate, parts: MetricParts) -> PolyMatrix:
        P = parts.contraction(cert.lam)
        rho = from_exact(cert.fields["rho"])
        if not rho:
            return P
        for i in range(parts.n):
            for j in range(parts.n):
                fij = mul(parts.f[i], parts.f[j])
                if fij:
                    add_into(P[i][j], mul(rho, fij))
        return P

    def checks(self, cert: Certificate) -> list[CheckResult]:
        ok = not cert.inputs
        return [
            CheckResult(
                "transverse.autonomous",
                ok,
                "no inputs: x' = f(x)" if ok else "form transverse needs an autonomous system",
            )
        ]


register(TransverseVerifier())
