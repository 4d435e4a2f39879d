"""The solver interface: what every back end declares and how it is called.

A back end is a class whose class attributes say what it can do (cvxpy's
style): its name, the cones it supports, the settings a user may pass (an
allow-list, see :mod:`.settings`) and the settings sosccm passes by default
for SOS programs. :meth:`Solver.solve` refuses bad settings and unsupported
cones before any solver runs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Set
from typing import ClassVar

from ...errors import ArgumentError, SolverNotInstalled
from ..compile import ConicProblem
from .result import RawResult, Status
from .settings import Setting, check_settings

__all__ = ["Solver"]


class Solver(ABC):
    """A conic solver back end.

    Attributes
    ----------
    NAME : str
        Lower-case name users pass (``solver="scs"``, ``solver: {name: scs}``).
    DISPLAY : str
        The solver's own spelling, for messages.
    PACKAGE : str
        What to install (``pip install <PACKAGE>``) when it is missing.
    SUPPORTED_CONES : frozenset of str
        Cone kinds of :class:`~sosccm.sos.compile.ConicProblem` it solves:
        ``"zero"``, ``"nonneg"``, ``"soc"`` (second-order, for SDSOS), ``"psd"``.
    SETTINGS : mapping of str to Setting
        The allow-list: every setting a user may pass, with its admitted values.
    FILE_SETTINGS : frozenset of str
        Settings the solver has that name files; refused with that reason.
    DEFAULTS : mapping of str to value
        What sosccm passes unless the user sets it (checked like user settings).
    ITERATION_SETTING : str
        The setting that raises the iteration limit, for advice in messages.
    """

    NAME: ClassVar[str]
    DISPLAY: ClassVar[str]
    PACKAGE: ClassVar[str]
    SUPPORTED_CONES: ClassVar[frozenset[str]]
    SETTINGS: ClassVar[Mapping[str, Setting]]
    FILE_SETTINGS: ClassVar[frozenset[str]] = frozenset()
    DEFAULTS: ClassVar[Mapping[str, bool | int | float | str]] = {}
    ITERATION_SETTING: ClassVar[str] = "max_iter"

    @classmethod
    @abstractmethod
    def installed(cls) -> bool:
        """Whether the solver can be called on this machine."""

    @classmethod
    def require_installed(cls) -> None:
        """Raise :class:`SolverNotInstalled`, saying what to install, if it is missing."""
        if not cls.installed():
            raise SolverNotInstalled(
                f"solver {cls.NAME!r} is not installed (pip install {cls.PACKAGE})"
            )

    @classmethod
    def check_settings(cls, settings: Mapping[str, object]) -> dict[str, bool | int | float | str]:
        """The settings checked against :attr:`SETTINGS` (raises :class:`SettingError`)."""
        return check_settings(cls.NAME, cls.DISPLAY, cls.SETTINGS, cls.FILE_SETTINGS, settings)

    @classmethod
    def check_cones(cls, kinds: Set[str]) -> None:
        """Raise :class:`ArgumentError` if some cone kind in `kinds` is not supported.

        Called on the kinds a Gram cone choice needs before anything is
        built, and on the compiled program's cones before the solver runs.
        """
        missing = set(kinds) - cls.SUPPORTED_CONES
        if missing:
            raise ArgumentError(
                f"{cls.NAME}: the program needs {', '.join(sorted(missing))} cones, "
                f"which {cls.DISPLAY} does not support"
            )

    def solve(self, conic: ConicProblem, settings: Mapping[str, object]) -> RawResult:
        """Solve compiled conic data.

        Parameters
        ----------
        conic : ConicProblem
        settings : mapping
            User settings; they override :attr:`DEFAULTS`.

        Returns
        -------
        RawResult
            A program whose identities no variable can satisfy is infeasible
            without a solver call.

        Raises
        ------
        SettingError
            For a setting not on the allow-list or out of range.
        ArgumentError
            When the program needs a cone the solver does not support.
        SolverNotInstalled
            When the solver cannot be imported.
        """
        checked = self.check_settings(settings)
        self.require_installed()
        self.check_cones({kind for kind, _ in conic.cones})
        if conic.inconsistent:
            return RawResult(
                Status.INFEASIBLE,
                "InconsistentIdentity",
                None,
                {
                    "message": "coefficient identities with no free variable cannot hold: "
                    + ", ".join(conic.inconsistent)
                },
            )
        return self._run(conic, {**self.check_settings(self.DEFAULTS), **checked})

    @abstractmethod
    def _run(self, conic: ConicProblem, settings: dict[str, bool | int | float | str]) -> RawResult:
        """Call the solver with checked settings on a consistent program."""
