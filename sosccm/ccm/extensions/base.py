"""The synthesis side of an extension: the conditions it adds to a CCM program.

One module per extension (its certificate side is
:mod:`sosccm.certificate.extensions`, its exact check
:mod:`sosccm.verify.extensions`). An extension is switched on by its entry
in ``CCMOptions.extensions`` (``metric.extensions.<name>`` in a system
file), validates its settings there, adds decision variables and SOS
conditions to the program (:meth:`CCMProgram.impose`), may add to the margin
of the form's condition, and writes its certificate fields from the solution.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ...poly import PolyMatrix, Polynomial
    from ...sos.solution import SOSSolution
    from ..options import CCMOptions
    from ..program import CCMProgram
    from ..result import CCMResult
    from ..system import System

__all__ = ["SynthesisExtension", "register", "synthesis_extension", "synthesis_extensions"]

_EXTENSIONS: dict[str, SynthesisExtension] = {}


class SynthesisExtension(ABC):
    """The synthesis side of one extension (subclass, then :func:`register` an instance).

    Attributes
    ----------
    name : str
        As in :mod:`sosccm.certificate.extensions`.
    forms : tuple of str
        The forms it may extend (empty: any).
    stage : int
        1: imposed in the CCM program beside the form's condition; 2: run
        after stage 1 is proved, with its metric fixed
        (:meth:`second_stage`), e.g. an explicit feedback law.
    full_killing : bool
        Whether its claim needs ``dW/dx B = 0`` on all of W even when the
        form needs less (form bperp needs only ``Bperp' (d_b W) Bperp = 0``):
        then the program imposes the full condition.
    shapes_form : bool
        Whether it changes the form's own condition (its margin or its rate,
        as ``remainder`` does). Then the first, cheap proof of the form's
        conditions (before extensions that re-solve their own conditions
        compute their fields) must carry its fields: without them the
        certificate states another claim than the one the program imposed.
    """

    name: ClassVar[str]
    forms: ClassVar[tuple[str, ...]] = ()
    stage: ClassVar[int] = 1
    full_killing: ClassVar[bool] = False
    shapes_form: ClassVar[bool] = False

    def settings(
        self, value: Mapping[str, Any], system: System, options: CCMOptions
    ) -> dict[str, Any]:
        """Validate and complete its settings; raise ``OptionError("extensions.<name>...", ...)``."""
        return dict(value)

    def required(self, system: System) -> bool:
        """Whether the system needs it (then it is switched on with default settings)."""
        return False

    def rate_shift(self, program: CCMProgram) -> float:
        """What it adds to the rate of the form's polynomial condition (default 0).

        The form's condition is imposed at ``program.lam + program.rate_offset``;
        the certificate's lambda stays ``program.lam``.
        """
        return 0.0

    def extra_margin(self, program: CCMProgram) -> float | Polynomial:
        """What it adds to the margin of the form's condition (default 0)."""
        return 0.0

    def analysis_matrices(
        self, program: CCMProgram, W: PolyMatrix, rho: Polynomial | None
    ) -> dict[str, PolyMatrix]:
        """Its conditions' matrices for a symbolic (W_z, rho_z), for the exact analysis.

        Its own scalars stand as numbers (their terms must not decide which
        monomials the Gram bases reach). Default: none, so its conditions
        get the plain Newton-polytope bases.
        """
        return {}

    def congruence(self, program: CCMProgram, condition: str) -> list[list[float]]:
        """The certificate's T of one of its conditions (default ``H^-1``)."""
        return np.diag(1.0 / program.halfwidth).tolist()

    def certificate_conditions(self, program: CCMProgram) -> tuple[str, ...]:
        """The conditions the certificate gets for it (default: those it imposed)."""
        return program.extension_conditions[self.name]

    def certificate_data(
        self, program: CCMProgram, condition: str, solution: SOSSolution
    ) -> tuple[Any, SOSSolution]:
        """The constraint and solution whose Gram data the certificate holds for `condition`.

        Called after :meth:`fields`; default: the program's own. An
        extension that re-solves its conditions (with the metric fixed, say)
        returns that program's.
        """
        return program.constraints[condition], solution

    @abstractmethod
    def impose(self, program: CCMProgram) -> None:
        """Add its decision variables and SOS conditions to the program."""

    @abstractmethod
    def fields(self, program: CCMProgram, solution: SOSSolution) -> dict[str, Any]:
        """Its certificate fields at the solution."""

    def second_stage(self, result: CCMResult, settings: Mapping[str, Any]) -> CCMResult:
        """A stage-2 extension's search on a verified stage-1 result (default: unchanged)."""
        return result


def register(instance: SynthesisExtension) -> SynthesisExtension:
    """Register an extension's synthesis under its name (at the end of its module)."""
    _EXTENSIONS[instance.name] = instance
    return instance


def synthesis_extension(name: str) -> SynthesisExtension:
    """The registered synthesis of extension `name`."""
    return _EXTENSIONS[name]


def synthesis_extensions() -> dict[str, SynthesisExtension]:
    """Extension name -> its synthesis side."""
    return dict(_EXTENSIONS)
