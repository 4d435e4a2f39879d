"""Verifier of extension ``explicit``: the closed loop of ``u = u_ref + k(x) - k(x_ref)``.

From the certificate alone, in exact arithmetic: ``K = dk/dx`` (so the law is
curl-free by construction), ``F = f + B k``, ``A_cl = A + B K`` and

    P = d_F W - A_cl W - W A_cl' - 2 lambda_k W,

claimed as ``T' (P - eps_k I) T >= 0`` on the domain (condition
``explicit_contraction``). The differential dynamics of ``x' = F(x)`` are
``d(dx)/dt = A_cl dx`` only for a constant ``B``, so a state-dependent ``B``
fails the check ``explicit.constant_B``. An equilibrium, when claimed, must
satisfy ``f(x_eq) + B k(x_eq) = 0`` exactly. The tracking loop is ``x' = F(x) + B
(u_ref - k(x_ref))``, whose second term moves ``M`` by ``sum_j c_j d_{b_j} M``:
the claim (about ``F`` alone) covers it only when ``dW/dx B = 0`` on all of W
(check ``explicit.killing``; form bperp alone needs less).
"""

from __future__ import annotations

from fractions import Fraction

from sosccm.certificate.extensions.explicit import CONDITION
from sosccm.certificate.model import Certificate
from sosccm.exact.poly import Poly, add_into, diff, from_exact, mul
from sosccm.verify.extensions.base import ExactExtension, register
from sosccm.verify.matrices import (
    MetricParts,
    PolyMatrix,
    directional,
    exact_matrix,
    matmul,
    transpose,
    zeros,
)
from sosccm.verify.structure import CheckResult, killing

__all__ = ["ExplicitVerifier", "closed_loop"]


def closed_loop(cert: Certificate) -> tuple[list[Poly], PolyMatrix]:
    """``F = f + B k`` and ``A_cl = A + B dk/dx``, exactly (B as in the certificate)."""
    n = cert.nstates
    fields = cert.extensions["explicit"]
    f = [from_exact(p) for p in cert.f]
    B = exact_matrix(cert.B)
    k = [from_exact(p) for p in fields["k"]]
    F = [dict(p) for p in f]
    A = [[diff(f[i], j) for j in range(n)] for i in range(n)]
    for i in range(n):
        for a, ka in enumerate(k):
            if B[i][a] and ka:
                add_into(F[i], mul(B[i][a], ka))
                for j in range(n):
                    d = diff(ka, j)
                    if d:
                        add_into(A[i][j], mul(B[i][a], d))
    return F, A


class ExplicitVerifier(ExactExtension):
    """The exact closed-loop contraction matrix and the checks of the law."""

    name = "explicit"

    def matrices(self, cert: Certificate, parts: MetricParts) -> dict[str, PolyMatrix]:
        lam = Fraction(cert.extensions[self.name]["lambda"])
        F, A = closed_loop(cert)
        n = parts.n
        dW = directional(parts.W, F)
        AW = matmul(A, parts.W)
        WAt = transpose(AW)  # W is checked symmetric (W_symmetric)
        P = zeros(n, n)
        for i in range(n):
            for j in range(n):
                add_into(P[i][j], dW[i][j])
                add_into(P[i][j], AW[i][j], -1)
                add_into(P[i][j], WAt[i][j], -1)
                add_into(P[i][j], parts.W[i][j], -2 * lam)
        return {CONDITION: P}

    def checks(self, cert: Certificate) -> list[CheckResult]:
        constant = all(p.is_constant() for row in cert.B for p in row)
        full = killing(cert)
        out = [
            CheckResult(
                "explicit.constant_B",
                constant,
                "B is constant: the closed loop's differential dynamics are (A + B K) dx"
                if constant
                else "B depends on the state: the claim omits the term (dB/dx dx) k(x), so "
                "an explicit law is only certified for a constant B",
            ),
            # Tracking, x' = F(x) + B (u_ref - k(x_ref)): the reference's term moves
            # M along B, which the claim (of F alone) leaves out unless dW/dx B = 0.
            CheckResult(
                "explicit.killing",
                full.ok,
                "dW/dx B = 0 on all of W: the reference's input term does not move M"
                if full.ok
                else "the law's tracking loop adds B (u_ref - k(x_ref)), along which W "
                f"changes ({full.message}); an explicit law needs dW/dx B = 0 on all of W",
            ),
        ]
        point = cert.extensions[self.name]["equilibrium"]
        if point is not None:
            F, _ = closed_loop(cert)
            values = [_evaluate(p, point) for p in F]
            ok = all(v == 0 for v in values)
            out.append(
                CheckResult(
                    "explicit.equilibrium",
                    ok,
                    f"f(x_eq) + B k(x_eq) = 0 exactly at x_eq = {[str(v) for v in point]}"
                    if ok
                    else f"f(x_eq) + B k(x_eq) = {[str(v) for v in values]} is not 0",
                )
            )
        return out


def _evaluate(p: Poly, point) -> Fraction:
    total = Fraction(0)
    for e, c in p.items():
        term = Fraction(c)
        for v, k in zip(point, e, strict=True):
            term *= Fraction(v) ** k
        total += term
    return total


register(ExplicitVerifier())
