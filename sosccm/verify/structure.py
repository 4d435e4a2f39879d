"""Pieces every form and extension verifier shares: check results, congruences, Killing."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from sosccm.certificate.model import Certificate
from sosccm.exact.linalg import exact_rank, null_space
from sosccm.exact.poly import add_into, from_exact, is_zero
from sosccm.verify.matrices import (
    PolyMatrix,
    directional,
    exact_matrix,
    first_nonzero,
    jacobian,
    matmul,
    transpose,
)

__all__ = ["CheckResult", "invertible", "killing", "projected_killing", "killing_residual"]


@dataclass
class CheckResult:
    """One structural check.

    Attributes
    ----------
    name : str
        What was checked (e.g. ``"killing"``).
    ok : bool
    message : str
        Details, naming the failing entry when not ok.
    """

    name: str
    ok: bool
    message: str = ""

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-able dict."""
        return {"name": self.name, "ok": self.ok, "message": self.message}


def invertible(T: Sequence[Sequence[Fraction]], size: int) -> tuple[bool, str]:
    """Whether T is square of order `size` and invertible (exact rank)."""
    k = len(T[0]) if T else 0
    rank = exact_rank(T)
    ok = len(T) == k == size and rank == size
    return (
        ok,
        "T is invertible" if ok else f"T must be {size} x {size} invertible (k = {k}, rank {rank})",
    )


def killing_residual(cert: Certificate, j: int) -> PolyMatrix:
    """``K_j = d_{b_j} W - (db_j/dx) W - W (db_j/dx)'`` of input column ``j``, exactly."""
    n = cert.nstates
    W = exact_matrix(cert.W)
    b = [from_exact(cert.B[i][j]) for i in range(n)]
    Db = jacobian(b, n)
    K = directional(W, b)
    DbW, WDbt = matmul(Db, W), matmul(W, transpose(Db))
    for r in range(n):
        for c in range(n):
            add_into(K[r][c], DbW[r][c], -1)
            add_into(K[r][c], WDbt[r][c], -1)
    return K


def killing(cert: Certificate) -> CheckResult:
    """``d_{b_j} W - (db_j/dx) W - W (db_j/dx)' = 0`` for every input column ``b_j``.

    The condition ``dW/dx B = 0`` of the seed paper (for a constant B it is
    ``d_{b_j} W = 0``), in the form of Manchester and Slotine (IEEE TAC 2017)
    that also holds for a state-dependent B.
    """
    problems = []
    for j in range(len(cert.inputs)):
        hit = first_nonzero(killing_residual(cert, j))
        if hit is not None:
            problems.append(f"input {cert.inputs[j]}: entry [{hit[0]}][{hit[1]}] nonzero")
    message = "; ".join(problems) or "d_b W - (db/dx) W - W (db/dx)' = 0 for every input column"
    return CheckResult("killing", not problems, message)


def projected_killing(cert: Certificate) -> CheckResult:
    """``N' (d_{b_j} W - (db_j/dx) W - W (db_j/dx)') N = 0`` for every input column (B constant).

    The B-perp form's condition along the input directions (Manchester and
    Slotine, IEEE TAC 2017, strong CCM condition (C2)): only the block of W
    seen through the null space of ``B'`` must not change along ``b_j``.
    ``N`` is the verifier's own exact basis of that null space (not the
    certificate's T); since ``K_j`` is symmetric, ``N' K_j N = 0`` says
    ``eta' K_j eta = 0`` for every ``eta`` with ``B' eta = 0``, which is
    what the claim uses. The check is named ``killing`` like the full one.
    """
    n, m = cert.nstates, len(cert.inputs)
    if not all(p.is_constant() for row in cert.B for p in row):
        return CheckResult("killing", False, "form bperp needs a constant B")
    Bt = [[sum(cert.B[i][j].coefficients, Fraction(0)) for i in range(n)] for j in range(m)]
    N = null_space(Bt, n)
    k = len(N[0]) if N else 0
    problems = []
    for j in range(m):
        K = killing_residual(cert, j)
        hit = next(
            (
                (a, b)
                for a in range(k)
                for b in range(a, k)
                if not is_zero(_congruent_entry(K, N, a, b))
            ),
            None,
        )
        if hit is not None:
            problems.append(
                f"input {cert.inputs[j]}: entry [{hit[0]}][{hit[1]}] of Bperp' K Bperp nonzero"
            )
    message = "; ".join(problems) or (
        "Bperp' (d_b W - (db/dx) W - W (db/dx)') Bperp = 0 for every input column"
    )
    return CheckResult("killing", not problems, message)


def _congruent_entry(K: PolyMatrix, N: Sequence[Sequence[Fraction]], a: int, b: int):
    """Entry ``(a, b)`` of ``N' K N``."""
    out: dict = {}
    for r, row in enumerate(K):
        if not N[r][a]:
            continue
        for c, p in enumerate(row):
            if p and N[c][b]:
                add_into(out, p, N[r][a] * N[c][b])
    return out
