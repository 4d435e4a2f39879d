"""Synthesis of extension ``remainder``: a robust margin that covers the fit's remainder.

For a system with non-polynomial drift (:attr:`System.model`), the program
uses the polynomial fit ``p``; with ``|f - p| <= d`` and ``|A - A_p| <= D``
on the box, the true contraction matrix differs from the polynomial one by

    ||C_f - C_p||_2 <= sum_k d_k ||dW/dx_k||_2 + 2 ||D||_2 ||W||_2.

New decision scalars ``g_k`` (one per state with ``d_k > 0`` that W depends
on) with the SOS conditions ``g_k I -+ dW/dx_k >= 0`` on the box bound the
first terms; the metric's own ``W <= alpha2 I`` bounds the last, with
``||D_S||_2 <= ||D_S||_F <= D_norm`` (a rational; ``D_S``: the rows of D
in which the form's congruence T is non-zero, see the certificate side).
The form's condition gets the margin ``eps + sum_k d_k g_k + 2 D_norm
alpha2``, affine in the unknowns. With the setting ``rate_shift: s > 0``
Young's inequality ``E W + W E' <= 2 s W + alpha2 E E' / (2 s)`` is used
instead: the form's polynomial condition is imposed at rate ``lambda + s``
with the margin ``eps + sum_k d_k g_k + D_norm^2 alpha2 / (2 s)``
(certificate side, ``rate_shift``), far smaller when ``D_norm`` is small.
In scaled coordinates (``W_z = H^-1 W_x H^-1``, ``x = c + H z``) the
conditions are ``g_k H^-2 -+ (1/h_k) dW_z/dz_k >= 0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any

import numpy as np

from ...certificate.extensions.remainder import (
    congruence_rows,
    gradient_condition,
    remainder_margin,
)
from ...errors import ArgumentError, OptionError
from .base import SynthesisExtension, register

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ...poly import Polynomial
    from ...sos.solution import SOSSolution
    from ..options import CCMOptions
    from ..program import CCMProgram
    from ..system import System

__all__ = ["MAX_RATE_SHIFT", "RemainderSynthesis", "frobenius_bound"]

#: Largest accepted rate shift (a rate, 1/s).
MAX_RATE_SHIFT = 100


def frobenius_bound(D: tuple[tuple[Fraction, ...], ...]) -> Fraction:
    """A short rational ``>= ||D||_F`` (3 significant digits, rounded up, checked exactly)."""
    squares = sum((v * v for row in D for v in row), Fraction(0))
    if squares == 0:
        return Fraction(0)
    value = math.sqrt(float(squares))
    exponent = math.floor(math.log10(value)) - 2
    scale = Fraction(10) ** exponent
    bound = math.ceil(Fraction(value) / scale) * scale
    while bound * bound < squares:
        bound += scale
    return bound


class RemainderSynthesis(SynthesisExtension):
    """Decision bounds on ``||dW/dx_k||`` and the robust margin of the form's condition."""

    name = "remainder"
    shapes_form = True  # its margin and rate shift are the form's
    forms = ("rho", "bperp", "analysis")

    def required(self, system: System) -> bool:
        return system.model is not None

    def settings(
        self, value: Mapping[str, Any], system: System, options: CCMOptions
    ) -> dict[str, Any]:
        if system.model is None:
            raise OptionError(
                "extensions.remainder",
                "the dynamics are polynomial: there is no remainder to cover",
            )
        unknown = [k for k in value if k != "rate_shift"]
        if unknown:
            raise OptionError(
                f"extensions.remainder.{unknown[0]}",
                "unknown setting; the extension takes rate_shift only "
                "(set the fit with fit_degree)",
            )
        shift = value.get("rate_shift", 0)
        if (
            isinstance(shift, bool)
            or not isinstance(shift, (int, float, Fraction))
            or not math.isfinite(shift)
            or not 0 <= shift <= MAX_RATE_SHIFT
        ):
            raise OptionError(
                "extensions.remainder.rate_shift",
                f"expected a number in [0, {MAX_RATE_SHIFT}], got {shift!r}",
            )
        return {"rate_shift": float(shift)} if shift else {}

    def rate_shift(self, program: CCMProgram) -> float:
        return float(program.options.extensions[self.name].get("rate_shift", 0.0))

    def _exact_shift(self, program: CCMProgram) -> Fraction:
        """The certificate's shift: the setting's shortest decimal, exactly.

        The solver's float is its nearest; the exact projection absorbs the
        difference, as it does for lambda.
        """
        return Fraction(repr(self.rate_shift(program)))

    def extra_margin(self, program: CCMProgram) -> float | Polynomial:
        model = program.system.model
        if program.alpha2 is None:
            raise ArgumentError("the remainder margin needs a bounded metric (W <= alpha2 I)")
        depends = set(program.depends_on)
        gradients = {}
        margin: float | Polynomial = 0.0
        for k, state in enumerate(program.system.states):
            if model.d[k] > 0 and state in depends:
                gradients[k] = program.program.new_scalar(f"remainder_g{k}")
                margin = margin + gradients[k] * float(model.d[k])
        # Only the rows of D in which the certificate's T is non-zero count
        # (certificate side, extensions/remainder.py).
        rows = congruence_rows(program.form.certificate_congruence(program))
        D_norm = frobenius_bound(tuple(model.D[i] for i in rows))
        program.extension_vars[self.name] = {"gradients": gradients, "D_norm": D_norm}
        fields = {
            "d": (Fraction(0),) * program.system.nstates,
            "dW_bounds": (None,) * program.system.nstates,
            "D_norm": D_norm,
            "rate_shift": self._exact_shift(program),
        }
        # The certificate side's formula, per unit of alpha2 (it is linear in alpha2).
        per_alpha2 = float(remainder_margin(fields, Fraction(1)))
        return margin + program.alpha2 * per_alpha2

    def impose(self, program: CCMProgram) -> None:
        data = program.extension_vars[self.name]
        h = program.halfwidth
        for k, g in data["gradients"].items():
            dW = program.W.diff(program.system.states[k]) * (1.0 / h[k])
            bound = program.I_h * g
            program.impose(bound - dW, gradient_condition(k, "upper"))
            program.impose(bound + dW, gradient_condition(k, "lower"))

    def fields(self, program: CCMProgram, solution: SOSSolution) -> dict[str, Any]:
        model = program.system.model
        data = program.extension_vars[self.name]
        bounds: list[Fraction | None] = [None] * program.system.nstates
        for k, g in data["gradients"].items():
            # A hair above the solver's value: the bound is then strict.
            bounds[k] = Fraction(float(np.nextafter(solution[g] * (1 + 1e-9), np.inf)))
        return {
            "true_f": model.true_trees(),
            "fit_degree": model.degree,
            "d": model.d,
            "D": model.D,
            "D_norm": data["D_norm"],
            "dW_bounds": tuple(bounds),
            "rate_shift": self._exact_shift(program),
        }


register(RemainderSynthesis())
