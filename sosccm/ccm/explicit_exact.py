"""Exact cancellation analysis of stage 2 (the explicit law, extension ``explicit``).

With the metric fixed, the polynomial the verifier proves,

    p(z, y; kappa) = y' T' (P(c + H z) - eps_k I) T y,
    P = d_F W - A_cl W - W A_cl' - 2 lambda_k W,   F = f + B k,

is affine in the coefficients ``kappa`` of the law in scaled coordinates,
``k(x) = kappa((x - c) / h)``: ``p = p_0 + sum_j kappa_j p_j``, each ``p_j``
computed here exactly, by the verifier's own matrices and scaled target
(``p_j`` from ``P`` of the law ``z^e`` on input ``a`` minus ``P`` of the
zero law).

A term of ``p`` that no product of two Gram basis monomials reaches, and no
multiplier term produces, must vanish **exactly**: left to the solver it
vanishes to 1e-16, which no exact proof absorbs. As in stage 1
(:func:`sosccm.ccm.exact_basis.fixpoint`), the Gram basis is the Newton
basis of the terms that can be nonzero, the terms it strands are imposed as
exact rows, and the two alternate until neither changes. Here the rows are
affine, ``p_0[t] + sum_j kappa_j p_j[t] = 0``; with ``tau`` for the constant
they are homogeneous in ``(tau, kappa)``, their rational null space is
computed, and the program searches ``kappa = kappa_0 + N xi`` (the vectors
with ``tau = 1`` and ``tau = 0``). The law is then ``kappa_0 + N xi`` in
rationals, so every stranded term is exactly zero. When every solution has
``tau = 0``, no law of the degree cancels them: stage 2 is infeasible, said
so plainly. The equilibrium ``f(x_eq) + B k(x_eq) = 0`` (optional) joins the
rows, so it too holds exactly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from ..certificate.extensions.explicit import CONDITION
from ..certificate.model import Certificate
from ..certificate.polynomial import ExactPolynomial
from ..exact.poly import Poly, substitute_scaled
from ..sos.newton import gram_basis, rows_in
from ..verify.extensions import exact_extension
from ..verify.identities import scaled_target
from ..verify.matrices import MetricParts
from .exact_basis import rational_null_space

__all__ = ["AffineLaw", "affine_law", "law_in_user_coordinates", "linear_terms"]


@dataclasses.dataclass(frozen=True)
class AffineLaw:
    """The admissible laws ``kappa = kappa_0 + N xi`` and the Gram basis of the condition.

    Attributes
    ----------
    particular : list of Fraction
        ``kappa_0`` (length ``K``, the number of law coefficients).
    directions : list of list of Fraction
        The columns of ``N`` (each of length ``K``); may be empty.
    basis : ndarray of int
        Gram basis of ``s_0`` over ``(z, y)``.
    rows : int
        Number of exact rows imposed (cancellations and equilibrium).
    """

    particular: list[Fraction]
    directions: list[list[Fraction]]
    basis: np.ndarray
    rows: int

    def combine(self, xi: Sequence[float]) -> list[Fraction]:
        """``kappa_0 + N xi`` exactly (the floats ``xi`` read as exact binary fractions)."""
        out = list(self.particular)
        for column, value in zip(self.directions, xi, strict=True):
            if value:
                f = Fraction(float(value))
                for j, v in enumerate(column):
                    if v:
                        out[j] += f * v
        return out


def law_in_user_coordinates(
    cert: Certificate, monomials: list[np.ndarray], kappa: Sequence[Fraction]
) -> tuple[ExactPolynomial, ...]:
    """``k_a(x) = sum_e kappa_(a, e) ((x - c) / h)^e``, exactly.

    `monomials` holds, per input, the exponent rows (in ``z``) of its
    coefficients, in the order of `kappa`.
    """
    c, h = cert.scaling_center, cert.scaling_halfwidth
    n = cert.nstates
    inv_c = [-Fraction(ci) / Fraction(hi) for ci, hi in zip(c, h, strict=True)]
    inv_h = [1 / Fraction(hi) for hi in h]
    out, j = [], 0
    for rows in monomials:
        total: Poly = {}
        for e in rows:
            value = kappa[j]
            j += 1
            if not value:
                continue
            for key, v in substitute_scaled(
                {tuple(int(d) for d in e): value}, inv_c, inv_h
            ).items():
                total[key] = total.get(key, 0) + v
        keep = sorted((e, v) for e, v in total.items() if v)
        out.append(ExactPolynomial(tuple(e for e, _ in keep), tuple(v for _, v in keep), n))
    return tuple(out)


def _condition_matrix(cert: Certificate, k, lam: Fraction):
    """The verifier's exact ``P`` of condition ``explicit_contraction`` for law `k`."""
    fields = {"k": k, "lambda": lam, "eps": Fraction(1), "equilibrium": None}
    probe = dataclasses.replace(cert, extensions={**cert.extensions, "explicit": fields})
    return exact_extension("explicit").matrices(probe, MetricParts.of(probe))[CONDITION]


def _difference(P, Q):
    """``P - Q`` entry by entry (exact polynomial matrices)."""
    out = []
    for prow, qrow in zip(P, Q, strict=True):
        row = []
        for p, q in zip(prow, qrow, strict=True):
            d = dict(p)
            for e, v in q.items():
                d[e] = d.get(e, 0) - v
            row.append({e: v for e, v in d.items() if v})
        out.append(row)
    return out


def linear_terms(
    cert: Certificate, monomials: list[np.ndarray], congruence: Sequence[Sequence[Fraction]]
) -> dict[tuple[int, ...], dict[int, Fraction]]:
    """The parts ``p_j`` of ``p`` linear in the law's coefficients, exactly.

    Keyed by the exponent over ``(z, y)``; ``{1 + j: p_j[t]}`` per term.
    ``p_j`` is ``P`` of the law ``z^e`` minus ``P`` of the zero law, which
    depends on neither ``lambda_k`` nor ``eps_k``: computed once per degree
    and reused by every rate of a bisection and every facial round.
    """
    n, m = cert.nstates, len(cert.inputs)
    size = sum(rows.shape[0] for rows in monomials)
    c, h = cert.scaling_center, cert.scaling_halfwidth
    lam = Fraction(1)  # any rate: its term -2 lambda W cancels in the difference
    P0 = _condition_matrix(cert, tuple(ExactPolynomial((), (), n) for _ in range(m)), lam)
    out: dict[tuple[int, ...], dict[int, Fraction]] = {}
    for j in range(size):
        unit = [Fraction(0)] * size
        unit[j] = Fraction(1)
        Pj = _condition_matrix(cert, law_in_user_coordinates(cert, monomials, unit), lam)
        part = scaled_target(_difference(Pj, P0), Fraction(0), congruence, c, h)
        for key, v in part.items():
            out.setdefault(key, {})[1 + j] = v
    return out


def affine_law(
    cert: Certificate,
    monomials: list[np.ndarray],
    lam: Fraction,
    eps: Fraction,
    congruence: Sequence[Sequence[Fraction]],
    extra: np.ndarray | None,
    equilibrium: Sequence[Fraction] | None = None,
    restrict: np.ndarray | None = None,
    linear: dict[tuple[int, ...], dict[int, Fraction]] | None = None,
) -> AffineLaw | None:
    """The exact cancellation fixpoint of stage 2; None when no law cancels the stranded terms.

    Parameters
    ----------
    cert : Certificate
        The stage-1 certificate (the metric, f, B, domain and scaling).
    monomials : list of ndarray of int
        Per input, the exponent rows (in ``z``) of the law's coefficients.
    lam, eps : Fraction
        ``lambda_k`` and ``eps_k``.
    congruence : sequence of sequence of Fraction
        ``T`` as the certificate will hold it.
    extra : ndarray of int or None
        Exponent rows over ``(z, y)`` the multiplier terms can produce.
    equilibrium : sequence of Fraction, optional
        ``x_eq`` of ``f(x_eq) + B k(x_eq) = 0``, imposed exactly.
    restrict : ndarray of int, optional
        A facially reduced Gram basis to intersect with.
    linear : dict, optional
        :func:`linear_terms` of the same arguments (computed when None).
    """
    n, m = cert.nstates, len(cert.inputs)
    size = sum(rows.shape[0] for rows in monomials)
    if linear is None:
        linear = linear_terms(cert, monomials, congruence)
    c, h = cert.scaling_center, cert.scaling_halfwidth
    P0 = _condition_matrix(cert, tuple(ExactPolynomial((), (), n) for _ in range(m)), lam)
    target = {e: {0: v} for e, v in scaled_target(P0, eps, congruence, c, h).items()}
    for key, parts in linear.items():
        target.setdefault(key, {}).update(parts)
    keys = list(target)
    exponents = np.array(keys, dtype=np.int64).reshape(len(keys), -1)
    naux = len(congruence[0])
    rows = _equilibrium_rows(cert, monomials, equilibrium) if equilibrium is not None else []
    while True:
        vectors = rational_null_space(rows, 1 + size)
        live = np.array([_moves(target[key], vectors) for key in keys], dtype=bool)
        support = exponents[live]
        if extra is not None and extra.shape[0]:
            support = np.vstack([support, extra])
        basis = gram_basis(support, naux)
        if restrict is not None and basis.shape[0]:
            basis = basis[rows_in(basis, restrict)]
        i, jj = np.triu_indices(basis.shape[0])
        reach = [basis[i] + basis[jj]]
        if extra is not None and extra.shape[0]:
            reach.append(extra)
        stranded = live & ~rows_in(exponents, np.vstack(reach))
        if not stranded.any():
            break
        rows = rows + [dict(target[keys[t]]) for t in np.flatnonzero(stranded)]
    pivot = next((v for v in vectors if v.get(0)), None)
    if pivot is None:
        return None
    scale = pivot[0]
    particular = [pivot.get(1 + q, Fraction(0)) / scale for q in range(size)]
    directions = []
    for v in vectors:
        if v is pivot:
            continue
        t = v.get(0, Fraction(0)) / scale
        column = [
            v.get(1 + q, Fraction(0)) - t * pivot.get(1 + q, Fraction(0)) for q in range(size)
        ]
        directions.append(column)
    return AffineLaw(particular, directions, basis, len(rows))


def _moves(row: dict[int, Fraction], vectors: list[dict[int, Fraction]]) -> bool:
    """Whether ``row . v != 0`` for some null-space vector ``v`` (the term can be nonzero)."""
    for v in vectors:
        total = Fraction(0)
        for k, w in row.items():
            x = v.get(k)
            if x:
                total += w * x
        if total:
            return True
    return False


def _equilibrium_rows(
    cert: Certificate, monomials: list[np.ndarray], point: Sequence[Fraction]
) -> list[dict[int, Fraction]]:
    """``f_i(x_eq) + sum_a B_ia kappa_a(z_eq) = 0`` as rows over ``(tau, kappa)``."""
    c, h = cert.scaling_center, cert.scaling_halfwidth
    z = [(Fraction(p) - Fraction(ci)) / Fraction(hi) for p, ci, hi in zip(point, c, h, strict=True)]
    B = [[p.coefficients[0] if p.exponents else Fraction(0) for p in row] for row in cert.B]
    out = []
    for i, fi in enumerate(cert.f):
        row: dict[int, Fraction] = {}
        value = _value(fi.exponents, fi.coefficients, point)
        if value:
            row[0] = value
        j = 0
        for a, rows in enumerate(monomials):
            for e in rows:
                if B[i][a]:
                    v = B[i][a] * _value([tuple(e)], [Fraction(1)], z)
                    if v:
                        row[1 + j] = v
                j += 1
        if row:
            out.append(row)
    return out


def _value(exponents, coefficients, point) -> Fraction:
    total = Fraction(0)
    for e, coef in zip(exponents, coefficients, strict=True):
        term = Fraction(coef)
        for v, d in zip(point, e, strict=True):
            term *= Fraction(v) ** int(d)
        total += term
    return total
