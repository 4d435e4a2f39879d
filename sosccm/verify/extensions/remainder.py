"""Verifier of extension ``remainder``: the claim for the true dynamics.

From the certificate alone: the remainder bounds ``d``, ``D`` are re-derived
from the stored true trees and the certificate's polynomial ``f`` (the fit)
by :func:`sosccm.verify.remainder.check_remainders`, its own Taylor models
with outward-rounded ball arithmetic; ``D_norm^2 >= sum D_ij^2`` is checked
exactly (``||A - A_p||_2 <= ||D||_2 <= ||D||_F``); every state with
``d_k > 0`` has a proved bound ``g_k`` on ``||dW/dx_k||`` or W does not
depend on it; the conditions ``g_k I -+ dW/dx_k >= 0`` are SOS conditions
like any other, and the form's margin ``eps + sum d_k g_k + 2 D_norm
alpha2`` (``eps + sum d_k g_k + D_norm^2 alpha2 / (2 s)`` with the rate
shift ``s``, whose ``-2 s W`` :meth:`RemainderVerifier.form_term` adds to the
form's matrix) is checked by the common margin check. Finally the true
contraction condition ``T' (-C_f - eps I) T >= 0`` is sampled with the true
drift and its exact tree Jacobian (a falsification, not a proof).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction

import numpy as np

from sosccm.certificate.extensions.remainder import (
    congruence_rows,
    gradient_condition,
    rate_shift,
)
from sosccm.certificate.forms import form
from sosccm.certificate.model import Certificate
from sosccm.exact.poly import Poly, diff, is_zero, scale
from sosccm.verify.extensions.base import ExactExtension, register
from sosccm.verify.forms import exact_form
from sosccm.verify.matrices import MetricParts, PolyMatrix, exact_matrix
from sosccm.verify.remainder import check_remainders, true_drift, true_jacobian
from sosccm.verify.structure import CheckResult

__all__ = ["RemainderVerifier", "true_condition_samples"]

# Points of the true-model sampling, and its tolerance (as in falsify.py).
SAMPLES = 2000
REL_TOL = 1e-8


class RemainderVerifier(ExactExtension):
    """``g_k I -+ dW/dx_k`` exactly, the re-derived remainders and the true-model samples."""

    name = "remainder"

    def matrices(self, cert: Certificate, parts: MetricParts) -> dict[str, PolyMatrix]:
        out: dict[str, PolyMatrix] = {}
        for k, g in enumerate(cert.extensions[self.name]["dW_bounds"]):
            if g is None:
                continue
            dW = [[diff(p, k) for p in row] for row in parts.W]
            out[gradient_condition(k, "upper")] = [[scale(p, -1) for p in row] for row in dW]
            out[gradient_condition(k, "lower")] = dW
        return out

    def form_term(self, cert: Certificate, parts: MetricParts) -> PolyMatrix | None:
        """``-2 s W`` for the rate shift ``s > 0``: the polynomial condition at ``lambda + s``."""
        s = rate_shift(cert.extensions[self.name])
        if s == 0:
            return None
        return [[scale(p, -2 * s) for p in row] for row in parts.W]

    def checks(self, cert: Certificate) -> list[CheckResult]:
        fields = cert.extensions[self.name]
        if cert.domain.kind != "box" or cert.alpha2 is None:
            return [
                CheckResult(
                    "remainder.domain",
                    False,
                    "the remainder bounds need a box domain and a bound alpha2 on W",
                )
            ]
        box = list(zip(cert.domain.lower, cert.domain.upper, strict=True))
        out = []
        report = check_remainders(fields["true_f"], cert.f, box, fields["d"], fields["D"])
        out.append(
            CheckResult(
                "remainder.bounds",
                report.ok,
                f"{report.message} ({report.seconds:.2f} s, re-derived from the true f)",
            )
        )
        condition = form(cert.form).condition
        T = next((c.congruence for c in cert.constraints if c.condition == condition), None)
        rows = range(cert.nstates) if T is None else congruence_rows(T)
        squares = sum((v * v for i in rows for v in fields["D"][i]), Fraction(0))
        norm_ok = fields["D_norm"] ** 2 >= squares
        out.append(
            CheckResult(
                "remainder.D_norm",
                norm_ok,
                f"D_norm^2 = {float(fields['D_norm'] ** 2):.4g} "
                f"{'>=' if norm_ok else '<'} ||D_S||_F^2 = {float(squares):.4g} "
                f"(rows S = {list(rows)} of the form's congruence)",
            )
        )
        W = exact_matrix(cert.W)
        missing = [
            cert.states[k]
            for k, (dk, g) in enumerate(zip(fields["d"], fields["dW_bounds"], strict=True))
            if dk > 0 and g is None and any(not is_zero(diff(p, k)) for row in W for p in row)
        ]
        out.append(
            CheckResult(
                "remainder.dW_bounds",
                not missing,
                f"W depends on {', '.join(missing)} with d > 0 but no bound on dW/dx is claimed"
                if missing
                else "every state with d_k > 0 has a bound g_k on ||dW/dx_k|| or W ignores it",
            )
        )
        worst, point = true_condition_samples(cert, SAMPLES)
        sampled_ok = worst[0] >= -REL_TOL * worst[1]
        out.append(
            CheckResult(
                "remainder.true_model_sampling",
                sampled_ok,
                f"smallest eigenvalue of T'(-C_true - eps I)T over {SAMPLES} samples of the "
                f"true model: {worst[0]:.4g}" + ("" if sampled_ok else f" at x = {point}"),
            )
        )
        return out


def _values(polys: Sequence[Poly], X: np.ndarray) -> np.ndarray:
    """Evaluate dict polynomials at the rows of X, shape ``(N, len(polys))``."""
    index: dict[tuple[int, ...], int] = {}
    for p in polys:
        for e in p:
            index.setdefault(e, len(index))
    C = np.zeros((len(index), len(polys)))
    for col, p in enumerate(polys):
        for e, c in p.items():
            C[index[e], col] = float(c)
    if not index:
        return np.zeros((X.shape[0], len(polys)))
    exps = np.array(list(index), dtype=np.int64)
    mono = np.ones((X.shape[0], exps.shape[0]))
    for v in range(exps.shape[1]):
        powers = X[:, v : v + 1] ** np.arange(exps[:, v].max() + 1)
        mono *= powers[:, exps[:, v]]
    return mono @ C


def _matrix_values(M: PolyMatrix, X: np.ndarray) -> np.ndarray:
    n, m = len(M), len(M[0]) if M else 0
    return _values([p for row in M for p in row], X).reshape(X.shape[0], n, m)


def true_condition_samples(
    cert: Certificate, count: int = SAMPLES, seed: int = 0, points: np.ndarray | None = None
) -> tuple[tuple[float, float], list[float]]:
    """Sample the form's condition for the TRUE drift, with margin eps only.

    ``P_true = P_p + sum_k e_k dW/dx_k - E W - W E'`` with ``e = f - p`` and
    ``E = df/dx - dp/dx`` (the polynomial ``P_p = d_p W - A_p W - W A_p' - 2
    lambda W (+ rho B B')`` comes from the form's verifier), then the smallest
    eigenvalue of ``T' (P_true - eps I) T`` over the samples.

    Returns
    -------
    ((float, float), list of float)
        ``(smallest eigenvalue, 1 + its matrix's largest entry)`` and the
        point where it is attained.
    """
    fields: Mapping = cert.extensions["remainder"]
    n = cert.nstates
    X = cert.domain.sample(count, np.random.default_rng(seed)) if points is None else points
    X = np.atleast_2d(np.asarray(X, dtype=float))
    parts = MetricParts.of(cert)
    P = _matrix_values(exact_form(cert.form).matrix(cert, parts), X)
    W = _matrix_values(parts.W, X)
    e = true_drift(fields["true_f"], X) - _values(parts.f, X)
    E = true_jacobian(fields["true_f"], X) - _matrix_values(parts.A, X)
    for k in range(n):
        dW = [[diff(p, k) for p in row] for row in parts.W]
        if any(not is_zero(p) for row in dW for p in row):
            P = P + e[:, k, None, None] * _matrix_values(dW, X)
    EW = E @ W
    P = P - EW - np.swapaxes(EW, 1, 2)
    condition = form(cert.form).condition
    T = next(
        (
            np.array([[float(v) for v in row] for row in c.congruence])
            for c in cert.constraints
            if c.condition == condition
        ),
        np.eye(n),
    )
    G = np.einsum("ip,nij,jq->npq", T, P - float(cert.eps) * np.eye(n), T)
    G = (G + np.swapaxes(G, 1, 2)) / 2
    finite = np.all(np.isfinite(G), axis=(1, 2))
    if not finite.any():
        return (float("nan"), 1.0), []
    lam = np.linalg.eigvalsh(G[finite])[:, 0]
    scale_ = 1.0 + np.abs(G[finite]).max(axis=(1, 2))
    k = int(np.argmin(lam / scale_))
    return (float(lam[k]), float(scale_[k])), X[finite][k].tolist()


register(RemainderVerifier())
