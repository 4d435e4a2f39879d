"""Exact polynomial matrices for the verifier, and the parts every condition shares.

A matrix is a list of rows of :data:`~sosccm.exact.poly.Poly` dicts. The
verifier builds every condition matrix from the certificate alone, with
``A = df/dx`` and ``d_f W = sum_k f_k dW/dx_k`` computed once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from sosccm.exact.poly import Poly, add, add_into, diff, from_exact, is_zero, mul, scale

__all__ = [
    "PolyMatrix",
    "MetricParts",
    "exact_matrix",
    "matmul",
    "transpose",
    "directional",
    "jacobian",
    "first_nonzero",
    "zeros",
    "negated",
    "added",
]

PolyMatrix = list[list[Poly]]


def exact_matrix(rows: Sequence[Sequence[Any]]) -> PolyMatrix:
    """A matrix of certificate polynomials as dict polynomials."""
    return [[from_exact(p) for p in row] for row in rows]


def zeros(rows: int, cols: int) -> PolyMatrix:
    """The zero matrix."""
    return [[{} for _ in range(cols)] for _ in range(rows)]


def matmul(X: PolyMatrix, Y: PolyMatrix) -> PolyMatrix:
    """The product ``X Y``."""
    n, m, p = len(X), len(Y), len(Y[0]) if Y else 0
    out = zeros(n, p)
    for i in range(n):
        for k in range(m):
            if not X[i][k]:
                continue
            for j in range(p):
                if Y[k][j]:
                    add_into(out[i][j], mul(X[i][k], Y[k][j]))
    return out


def transpose(X: PolyMatrix) -> PolyMatrix:
    """The transpose ``X'``."""
    return [list(col) for col in zip(*X, strict=True)] if X else []


def added(X: PolyMatrix, Y: PolyMatrix) -> PolyMatrix:
    """``X + Y`` (same shape)."""
    return [[add(p, q) for p, q in zip(rx, ry, strict=True)] for rx, ry in zip(X, Y, strict=True)]


def negated(X: PolyMatrix) -> PolyMatrix:
    """``-X``."""
    return [[scale(p, -1) for p in row] for row in X]


def directional(W: PolyMatrix, v: Sequence[Poly]) -> PolyMatrix:
    """``sum_k v_k dW/dx_k``: the derivative of `W` along the vector field `v`."""
    n = len(W)
    out = zeros(n, n)
    for k, vk in enumerate(v):
        if not vk:
            continue
        for i in range(n):
            for j in range(n):
                d = diff(W[i][j], k)
                if d:
                    add_into(out[i][j], mul(vk, d))
    return out


def jacobian(v: Sequence[Poly], n: int) -> PolyMatrix:
    """``dv/dx`` in `n` variables."""
    return [[diff(vi, k) for k in range(n)] for vi in v]


def first_nonzero(X: PolyMatrix) -> tuple[int, int] | None:
    """The first non-zero entry of `X`, or None."""
    for i, row in enumerate(X):
        for j, p in enumerate(row):
            if not is_zero(p):
                return i, j
    return None


@dataclass
class MetricParts:
    """``W``, ``f``, ``A``, ``A W``, ``W A'`` and ``d_f W`` of a certificate, exactly.

    Attributes
    ----------
    n : int
    W : PolyMatrix
    f : list of Poly
    A : PolyMatrix
        ``df/dx``.
    AW, WAt : PolyMatrix
        ``A W`` and ``W A'`` (computed even when W is not symmetric, so that
        every matrix is exactly the schema's formula).
    dfW : PolyMatrix
        ``d_f W``.
    """

    n: int
    W: PolyMatrix
    f: list[Poly]
    A: PolyMatrix
    AW: PolyMatrix
    WAt: PolyMatrix
    dfW: PolyMatrix

    @classmethod
    def of(cls, cert: Any) -> MetricParts:
        """The parts of a certificate."""
        n = cert.nstates
        W = exact_matrix(cert.W)
        f = [from_exact(p) for p in cert.f]
        A = jacobian(f, n)
        AW = matmul(A, W)
        symmetric = all(W[i][j] == W[j][i] for i in range(n) for j in range(i))
        WAt = transpose(AW) if symmetric else matmul(W, transpose(A))
        return cls(n, W, f, A, AW, WAt, directional(W, f))

    def contraction(self, lam: Any) -> PolyMatrix:
        """``d_f W - A W - W A' - 2 lam W``: the claim's matrix without input terms."""
        n = self.n
        P = zeros(n, n)
        for i in range(n):
            for j in range(n):
                add_into(P[i][j], self.dfW[i][j])
                add_into(P[i][j], self.AW[i][j], -1)
                add_into(P[i][j], self.WAt[i][j], -1)
                add_into(P[i][j], self.W[i][j], -2 * lam)
        return P
