"""Synthesis of form ``bperp``: ``Bperp' (-d_f W + A W + W A' + 2 lambda W) Bperp <= -eps I``.

Along the input directions the form needs only the projected condition of
Manchester and Slotine's strong CCM (IEEE TAC 2017, condition (C2)),

    Bperp' (d_{b_j} W - (db_j/dx) W - W (db_j/dx)') Bperp = 0,   j = 1..m,

(here B is constant, so it is ``Bperp' (d_{b_j} W) Bperp = 0``), not
``dW/dx B = 0`` on every entry of W: the blocks of W outside
``Bperp' W Bperp`` may depend on the actuated states (docs/system-file.md,
"W and the actuated states").
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from ...errors import OptionError
from ...poly import PolyMatrix, Polynomial
from ..exact_basis import Layout, rational_null_space_of_matrix
from .base import SynthesisForm, register
from .contraction import contraction_condition

__all__ = ["BperpSynthesis", "projected_killing_rows"]


class BperpSynthesis(SynthesisForm):
    """No multiplier: the condition seen through the null space of B' (B constant)."""

    name = "bperp"
    invariance = "Bperp' (d_b W) Bperp = 0"

    def check(self, system: Any, values: Any) -> None:
        if not system.constant_B:
            used = sorted({v for e in system.B.entries.flat for v in _variables_of(e)})
            raise OptionError(
                "form",
                f"form bperp needs a constant input_matrix, but B depends on {', '.join(used)}; "
                "use form rho",
            )

    def killing_rows(self, system: Any, layout: Layout) -> list[dict[int, Fraction]]:
        return projected_killing_rows(system, layout)

    def user_congruence(self, system: Any) -> np.ndarray:
        # The nearest floats of the exact null space (the program's T).
        return np.array(_exact_bperp(system), dtype=float)

    def certificate_congruence(self, program: Any) -> list[list[Fraction]]:
        # The rationals themselves: B' T = 0 holds exactly for the verifier.
        return _exact_bperp(program.system)

    def congruence(self, program: Any) -> tuple[np.ndarray, np.ndarray]:
        T = program.congruence_user
        return T, np.diag(program.halfwidth) @ T

    def matrix(self, program: Any, W: PolyMatrix, rho: Polynomial | None) -> PolyMatrix:
        return contraction_condition(program, W, None, self.congruence(program))


def projected_killing_rows(system: Any, layout: Layout) -> list[dict[int, Fraction]]:
    """Exact rows of ``T' (d_{b_j} W) T = 0`` for every input column (B constant).

    With ``W_ic = sum_m w_{ic,m} x^m`` and ``T`` the exact null space of
    ``B'`` (:func:`_exact_bperp`), the entry ``(a, b)`` of ``T' d_{b_j} W T``
    is ``sum_{i<=c} s_ab(i, c) sum_m w_{ic,m} sum_k B_kj m_k x^(m - e_k)``
    with ``s_ab(i, c) = T_ia T_cb + T_ca T_ib`` (``T_ia T_ib`` for
    ``i = c``). One row per ``(j, a <= b, monomial)``, all in rationals (B's
    floats read exactly, as the certificate carries them), so the certified
    ``W = N xi`` satisfies the identity to the last bit.
    """
    T = _exact_bperp(system)
    B = [[Fraction(float(v)) for v in row] for row in system.B_numeric()]
    n, k = len(T), len(T[0]) if T else 0
    monomials = [tuple(int(e) for e in row) for row in layout.w_monomials]
    t = len(monomials)
    blocks = [(a, b) for a in range(k) for b in range(a, k)]
    weight = {}
    for p, (i, c) in enumerate(layout.pairs):
        for a, b in blocks:
            s = T[i][a] * T[c][b] + (T[c][a] * T[i][b] if i != c else 0)
            if s:
                weight[p, a, b] = s
    rows: dict[tuple, dict[int, Fraction]] = {}
    for j in range(len(B[0]) if B else 0):
        for state in (q for q in range(n) if B[q][j]):
            for m, mono in enumerate(monomials):
                if not mono[state]:
                    continue
                lower = mono[:state] + (mono[state] - 1,) + mono[state + 1 :]
                factor = B[state][j] * mono[state]
                for (p, a, b), s in weight.items():
                    row = rows.setdefault((j, a, b, lower), {})
                    col = p * t + m
                    row[col] = row.get(col, Fraction(0)) + factor * s
    return [kept for row in rows.values() if (kept := {c: v for c, v in row.items() if v})]


def _exact_bperp(system: Any) -> list[list[Fraction]]:
    """The null space of B' in rationals, B's floats read exactly."""
    return rational_null_space_of_matrix(system.B_numeric().T)


def _variables_of(p: Polynomial) -> list[str]:
    used = p.exponents.any(axis=0) if p.nterms else []
    return [v for v, u in zip(p.variables, used, strict=False) if u]


register(BperpSynthesis())
