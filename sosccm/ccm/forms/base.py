"""The synthesis side of a form: the matrix its main condition imposes.

One module per form (its certificate side is :mod:`sosccm.certificate.forms`,
its exact check :mod:`sosccm.verify.forms`). A form says whether it searches
a multiplier rho, which congruence states its condition, the polynomial
matrix that must be PSD on the scaled domain (``L' (-C) L - eps T' T`` for a
contraction condition), how that matrix moves with the rate, and the
certificate fields it writes. :class:`~sosccm.ccm.program.CCMProgram` does
the rest (scaling, the decision metric, the metric bounds, the objective).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from fractions import Fraction
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...poly import PolyMatrix, Polynomial
from ...sos.program import quadratic_form
from ..exact_basis import killing_rows

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ...certificate.numbers import Number
    from ..exact_basis import Layout
    from ..program import CCMProgram
    from ..system import System

__all__ = ["SynthesisForm", "register", "synthesis_form", "synthesis_forms"]

_FORMS: dict[str, SynthesisForm] = {}


class SynthesisForm(ABC):
    """The synthesis side of one form (subclass, then :func:`register` an instance).

    Attributes
    ----------
    name : str
        As in :mod:`sosccm.certificate.forms`.
    condition : str
        The name of its main SOS condition.
    has_rho : bool
        Whether a multiplier rho(x) is a decision polynomial.
    exact_analysis : bool
        Whether the exact cancellation analysis runs on its condition (the
        rate-parametric contraction conditions); otherwise only the
        structural rows (Killing, odd top degrees) are imposed.
    invariance : str
        The condition on W along the input directions that the form needs,
        as messages name it (:meth:`killing_rows` imposes it).
    """

    name: ClassVar[str]
    condition: ClassVar[str] = "contraction"
    has_rho: ClassVar[bool] = False
    exact_analysis: ClassVar[bool] = True
    invariance: ClassVar[str] = "dW/dx B = 0"

    def check(self, system: System, values: Any) -> None:  # noqa: B027 (a no-op by default)
        """Raise :class:`~sosccm.errors.OptionError` if the form does not fit the system."""

    def congruence(self, program: CCMProgram) -> tuple[np.ndarray, np.ndarray]:
        """``(T, L)``: the certificate's congruence (user coordinates) and the left factor in z.

        Default ``T = H^-1``, ``L = I``: ``T' (-C_x - eps I) T = -C_z - eps H^-2``.
        """
        n, h = program.system.nstates, program.halfwidth
        return np.diag(1.0 / h), np.eye(n)

    def killing_rows(self, system: System, layout: Layout) -> list[dict[int, Fraction]]:
        """Exact rows over the coefficients of ``layout`` of the condition :attr:`invariance`.

        Imposed only when W may vary along an input direction (some actuated
        state in ``depends_on``, or a state-dependent B). Default: the
        Killing condition ``d_{b_j} W - (db_j/dx) W - W (db_j/dx)' = 0`` on
        every entry of W, which the multiplier forms need (the path integral
        of ``rho`` must not see the input, docs/system-file.md).
        """
        return killing_rows(system, layout.symbolic()[0])

    def user_congruence(self, system: System) -> np.ndarray:
        """The congruence in user coordinates used by the structural analysis."""
        return np.eye(system.nstates)

    def certificate_congruence(self, program: CCMProgram) -> Sequence[Sequence[Number]]:
        """The main condition's T as the certificate carries it (exact numbers).

        By default the float T of :meth:`congruence`, which is exact as it
        stands; a form whose T is rational but not a float overrides this.
        """
        return self.congruence(program)[0].tolist()

    @abstractmethod
    def matrix(self, program: CCMProgram, W: PolyMatrix, rho: Polynomial | None) -> PolyMatrix:
        """The matrix that must be PSD on the scaled domain, margin included."""

    def rate_direction(self, program: CCMProgram) -> Polynomial | None:
        """d/d lambda of the certified polynomial ``y' G y`` (None: no rate)."""
        T, left = self.congruence(program)
        L = PolyMatrix.from_numbers(left, program.system.states)
        return quadratic_form(L.T @ (program.W * -2.0) @ L, program.aux_names(L.shape[1]))

    def fields(self, program: CCMProgram, rho: Any) -> dict[str, Any]:
        """The certificate's form fields (``rho``: the exact multiplier, or None)."""
        return {}


def register(instance: SynthesisForm) -> SynthesisForm:
    """Register a form's synthesis under its name (at the end of its module)."""
    _FORMS[instance.name] = instance
    return instance


def synthesis_form(name: str) -> SynthesisForm:
    """The registered synthesis of form `name`."""
    return _FORMS[name]


def synthesis_forms() -> dict[str, SynthesisForm]:
    """Form name -> its synthesis side."""
    return dict(_FORMS)
