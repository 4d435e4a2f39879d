"""Verifier of extension ``tube``: the exact matrices of the tube's three kinds of condition.

``tube_disturbance``: ``[[W, Bw], [Bw', beta I_p]]``; ``tube_control``:
``[[W, rho B], [rho B', kappa I_m]]`` (only with kappa, for a form with
rho: a claimed kappa without rho is refused); ``tube_state_<i>``: ``[[s_i - W_ii]]``,
each claimed ``>= 0`` on the domain (margin 0). With ``W >= alpha1 I > 0``
(``metric_lower``) the Schur complements give ``Bw' W^-1 Bw <= beta I`` and
``rho^2 B' W^-1 B <= kappa I``.

With ``disturbance_fit`` (a non-polynomial Bw), ``system.Bw`` is the fit and
the corner is ``beta_fit``; the verifier re-derives the bounds ``|Bw_true -
Bw_fit| <= e`` from the stored trees with its own ball arithmetic
(:func:`sosccm.verify.remainder.check_entry_bounds`), checks ``norm^2 >=
sum e_ij^2`` and ``beta >= (sqrt(beta_fit) + norm / sqrt(alpha1))^2``
exactly, as ``t = beta - beta_fit - norm^2 / alpha1 >= 0`` and ``t^2 >= 4
beta_fit norm^2 / alpha1``.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from sosccm.certificate.extensions.tube import (
    CONTROL,
    DISTURBANCE,
    STATE_PREFIX,
    disturbance_corner,
)
from sosccm.certificate.model import Certificate
from sosccm.exact.poly import Poly, add_into, const, from_exact, mul, scale
from sosccm.verify.extensions.base import ExactExtension, register
from sosccm.verify.matrices import MetricParts, PolyMatrix, exact_matrix, zeros
from sosccm.verify.remainder import check_entry_bounds
from sosccm.verify.structure import CheckResult

__all__ = ["TubeVerifier", "fit_checks", "true_gain_holds"]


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
        out[DISTURBANCE] = schur_block(parts.W, Bw, const(disturbance_corner(fields), n))
        if fields.get("kappa") is not None and "rho" in cert.fields:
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
        if fields.get("kappa") is not None and "rho" not in cert.fields:
            bad.append(
                f"a control bound kappa is claimed, but form {cert.form} has no rho to bound "
                "(tube_control cannot be proved)"
            )
        message = "; ".join(bad) or "Bw, lambda and alpha2 fit the tube"
        out = [CheckResult("tube", not bad, message)]
        if fields.get("disturbance_fit") is not None:
            out += fit_checks(cert, fields)
        return out


def true_gain_holds(beta: Fraction, beta_fit: Fraction, norm: Fraction, alpha1: Fraction) -> bool:
    """Exactly whether ``beta >= (sqrt(beta_fit) + norm / sqrt(alpha1))^2`` (``alpha1 > 0``)."""
    t = beta - beta_fit - norm * norm / alpha1
    return t >= 0 and t * t >= 4 * beta_fit * norm * norm / alpha1


def fit_checks(cert: Certificate, fields: Any) -> list[CheckResult]:
    """The fitted Bw's remainders, their norm and the derived true gain."""
    fit = fields["disturbance_fit"]
    shape_ok = cert.Bw is not None and all(
        len(row) == len(trees) for row, trees in zip(cert.Bw, fit["true_Bw"], strict=True)
    )
    if cert.domain.kind != "box" or not shape_ok or cert.alpha1 <= 0:
        return [
            CheckResult(
                "tube.disturbance_fit",
                False,
                "a fitted Bw needs a box domain, the fit as system.Bw (the shape of true_Bw) "
                "and alpha1 > 0",
            )
        ]
    box = list(zip(cert.domain.lower, cert.domain.upper, strict=True))
    report = check_entry_bounds(fit["true_Bw"], cert.Bw, box, fit["bounds"])
    squares = sum((v * v for row in fit["bounds"] for v in row), Fraction(0))
    norm_ok = fit["norm"] ** 2 >= squares
    gain_ok = true_gain_holds(fields["beta"], fit["beta_fit"], fit["norm"], cert.alpha1)
    return [
        CheckResult(
            "tube.Bw_remainder",
            report.ok,
            f"|Bw_true - Bw_fit| <= e: {report.message} ({report.seconds:.2f} s, "
            "re-derived from the true Bw)",
        ),
        CheckResult(
            "tube.Bw_norm",
            norm_ok,
            f"norm^2 = {float(fit['norm'] ** 2):.4g} {'>=' if norm_ok else '<'} "
            f"||e||_F^2 = {float(squares):.4g}",
        ),
        CheckResult(
            "tube.true_gain",
            gain_ok,
            f"beta = {float(fields['beta']):.6g} {'>=' if gain_ok else '<'} "
            f"(sqrt(beta_fit) + norm / sqrt(alpha1))^2 with beta_fit = "
            f"{float(fit['beta_fit']):.6g}, norm = {float(fit['norm']):.4g}, "
            f"alpha1 = {float(cert.alpha1):.6g} (exact)",
        ),
    ]


register(TubeVerifier())
