"""Synthesis of form ``transverse``: ``-d_f W + A W + W A' - rho f f' + 2 lambda W <= -eps I``.

W and the multiplier rho (any sign) are searched together; in the scaled
coordinates ``f_z = H^-1 f`` plays the part of ``B`` in the rho form, so the
condition is the rho form's matrix with ``B = f_z`` (a state-dependent
column), without any ``dW/dx B = 0`` condition (nothing is controlled).
"""

from __future__ import annotations

from typing import Any

from ...errors import OptionError
from ...poly import PolyMatrix, Polynomial
from ..conditions import contraction_matrix
from .base import SynthesisForm, register

__all__ = ["TransverseSynthesis"]


class TransverseSynthesis(SynthesisForm):
    """Transverse contraction of an autonomous system (see the module docstring)."""

    name = "transverse"
    has_rho = True

    def check(self, system: Any, values: Any) -> None:
        if system.ninputs:
            raise OptionError(
                "form", "form transverse is for autonomous systems x' = f(x) (no inputs)"
            )

    def matrix(self, program: Any, W: PolyMatrix, rho: Polynomial | None) -> PolyMatrix:
        states = program.system.states
        T, left = self.congruence(program)
        flow = PolyMatrix([[fi] for fi in program.f], states)
        C = contraction_matrix(W, program.f, program.A, flow, rho, program.lam)
        L = PolyMatrix.from_numbers(left, states)
        return L.T @ (-C) @ L - PolyMatrix.from_numbers(T.T @ T, states) * program.margin

    def fields(self, program: Any, rho: Any) -> dict[str, Any]:
        return {"rho": rho}


register(TransverseSynthesis())
