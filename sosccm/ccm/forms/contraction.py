"""The contraction matrix shared by the rho, B-perp and analysis forms.

``C = -d_f W + A W + W A' - rho B B' + 2 lambda W`` (no rho term without a
multiplier); the condition imposed is ``L' (-C) L - eps T' T >= 0`` with the
form's congruence.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ...poly import PolyMatrix, Polynomial
from ..conditions import contraction_matrix

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ..program import CCMProgram

__all__ = ["contraction_condition"]


def contraction_condition(
    program: CCMProgram, W: PolyMatrix, rho: Polynomial | None, congruence
) -> PolyMatrix:
    """``L' (-C) L - margin T' T`` for the congruence ``(T, L)``.

    The margin is ``eps`` plus what extensions add (``program.margin``,
    possibly an affine function of decision variables); the rate is
    ``program.lam`` plus the extensions' ``program.rate_offset``.
    """
    states = program.system.states
    T, left = congruence
    rate = program.lam + program.rate_offset
    C = contraction_matrix(W, program.f, program.A, program.B, rho, rate)
    L = PolyMatrix.from_numbers(left, states)
    return L.T @ (-C) @ L - PolyMatrix.from_numbers(T.T @ T, states) * program.margin
