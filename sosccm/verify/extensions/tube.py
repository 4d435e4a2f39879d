"""Verifier of extension ``tube``: the exact matrices of the tube's three kinds of condition.

``tube_disturbance``: ``[[W, Bw], [Bw', beta I_p]]``; ``tube_control``:
``[[W, rho B], [rho B', kappa I_m]]``; ``tube_state_<i>``: ``[[s_i - W_ii]]``,
each claimed ``>= 0`` on the domain (margin 0). With ``W >= alpha1 I > 0``
(``metric_lower``) the Schur complements give ``Bw' W^-1 Bw <= beta I`` and
``rho^2 B' W^-1 B <= kappa I``.
"""

from __future__ import annotations

from sosccm.certificate.extensions.tube import CONTROL, DISTURBANCE, STATE_PREFIX
from sosccm.certificate.model import Certificate
from sosccm.exact.poly import Poly, add_into, const, from_exact, mul, scale
from sosccm.verify.extensions.base import ExactExtension, register
from sosccm.verify.matrices import MetricParts, PolyMatrix, exact_matrix, zeros
from sosccm.verify.structure import CheckResult

__all__ = ["TubeVerifier"]


def schur_block(W: PolyMatrix, C: PolyMatrix, corner: Poly) -> PolyMatrix:
    """``[[W, C], [C', corner I]]`` for an ``n x k`` matrix ``C``."""
    n, k = len(W), len(C[0]) if C else 0
    out = zeros(n + k, n + k)
    for i in range(n):
        for j in range(n):
            add_into(out[i][j], W[i][j])
        for j in range(k):
            add_into(out[i][n + j], C[i][j])
            add_into(out[n + j][i], C[i][j])
    for j in range(k):
        add_into(out[n + j][n + j], corner)
    return out


class TubeVerifier(ExactExtension):
    """Exact matrices of the disturbance gain, control bound and W-diagonal bounds."""

    name = "tube"

    def matrices(self, cert: Certificate, parts: MetricParts) -> dict[str, PolyMatrix]:
        fields = cert.extensions[self.name]
        n = parts.n
        out: dict[str, PolyMatrix] = {}
        Bw = exact_matrix(cert.Bw) if cert.Bw is not None else [[] for _ in range(n)]
        out[DISTURBANCE] = schur_block(parts.W, Bw, const(fields["beta"], n))
        rho = from_exact(cert.fields["rho"])
        rhoB = [[mul(rho, b) for b in row] for row in exact_matrix(cert.B)]
        out[CONTROL] = schur_block(parts.W, rhoB, const(fields["kappa"], n))
        for i, bound in enumerate(fields["state_bounds"]):
            entry = scale(parts.W[i][i], -1)
            add_into(entry, const(bound, n))
            out[f"{STATE_PREFIX}{i}"] = [[entry]]
        return out

    def checks(self, cert: Certificate) -> list[CheckResult]:
        fields = cert.extensions[self.name]
        bad = []
        if cert.Bw is None:
            bad.append("the system has no disturbance matrix Bw")
        elif any(len(row) != fields["disturbances"] for row in cert.Bw):
            bad.append(f"Bw does not have {fields['disturbances']} columns")
        if cert.lam <= 0:
            bad.append(f"lambda = {cert.lam} must be > 0 for a tube")
        if cert.alpha2 is None:
            bad.append("the tube's Euclidean radius needs alpha2")
        message = "; ".join(bad) or "Bw, lambda and alpha2 fit the tube"
        return [CheckResult("tube", not bad, message)]


register(TubeVerifier())
