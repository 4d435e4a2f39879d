"""Objectives of a CCM search: what the SOS program optimises, one module each.

An objective decides the metric bounds' decision variables (``alpha1`` and
``alpha2`` fixed or searched), sets the SOS program's objective, and names
the *primary* quantity an optimising search backs off from (so that the
certificate has a strict margin). A new objective is one module defining a
subclass plus its :func:`register` call.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar

from ...errors import OptionError
from ...poly import Polynomial

if TYPE_CHECKING:  # pragma: no cover - typing only
    from ..program import CCMProgram

__all__ = ["Objective", "register", "objective_kind", "objectives"]

_OBJECTIVES: dict[str, Objective] = {}


class Objective(ABC):
    """One objective (subclass, then :func:`register` an instance).

    Attributes
    ----------
    name : str
        ``metric.objective`` in system files.
    needs_bounded : bool
        Whether it needs W bounded above (a compact domain or a constant W).
    """

    name: ClassVar[str]
    needs_bounded: ClassVar[bool] = False

    def check(self, form: str, bounded: bool, values: Any) -> None:
        """Raise :class:`~sosccm.errors.OptionError` if the objective does not fit."""
        if form == "guaranteed_cost":
            raise OptionError(
                "objective",
                f"form guaranteed_cost needs objective guaranteed_cost, got {self.name}",
            )
        if self.needs_bounded and not bounded:
            raise OptionError(
                "objective",
                f"{self.name} needs a bounded W: give a domain, or degree 0; a non-constant "
                "polynomial W is unbounded on R^n",
            )

    def alpha1(self, program: CCMProgram) -> float | Polynomial:
        """``alpha1`` of ``alpha1 I <= W``: the option's value, or a decision variable."""
        return program.options.alpha1

    def alpha2(self, program: CCMProgram) -> float | Polynomial | None:
        """``alpha2`` of ``W <= alpha2 I`` (None: W unbounded, no upper bound)."""
        if not program.bounded:
            return None
        opts = program.options
        if opts.max_condition is not None:
            return opts.max_condition * opts.alpha1
        return program.program.new_scalar("alpha2")

    def search(self, system: Any, options: Any) -> Any | None:
        """A search of its own over several programs (None: the plain search)."""
        return None

    def certified_quantity(self, program: CCMProgram, result: Any) -> tuple[str, float] | None:
        """The optimised quantity's name and certified value (None: the search's default)."""
        return None

    @abstractmethod
    def apply(self, program: CCMProgram) -> None:
        """Set the SOS program's objective (and ``program.primary``)."""


def register(instance: Objective) -> Objective:
    """Register an objective under its name (at the end of its module)."""
    _OBJECTIVES[instance.name] = instance
    return instance


def objective_kind(name: str) -> Objective:
    """The registered objective `name`."""
    return _OBJECTIVES[name]


def objectives() -> dict[str, Objective]:
    """Objective name -> objective."""
    return dict(_OBJECTIVES)
