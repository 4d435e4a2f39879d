"""The options of a CCM search: one type from system file to result.

:class:`CCMOptions` is what a system file's ``metric`` and ``solver``
sections produce (:meth:`sosccm.systemfile.SystemSpec.to_options`) and what
:func:`sosccm.ccm.synthesize` takes. It is validated in one place,
:meth:`CCMOptions.resolve`, which also fills the defaults that depend on the
system (the form, the states W depends on, the objective); a problem raises
:class:`OptionError` naming the option, which the system-file reader turns
into ``<file>: metric.<option>: <problem>``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ArgumentError, OptionError
from ..limits import MAX_MAGNITUDE, MAX_METRIC_DEGREE, MAX_MULTIPLIER_DEGREE, option_maximum
from ..sos.cones import GRAM_CONES, SOLVER_CONES
from ..sos.solvers import SettingError, solver_class
from .extensions import synthesis_extension, synthesis_extensions
from .forms import synthesis_form, synthesis_forms
from .objectives import objective_kind, objectives
from .sparsity import resolve_sparsity
from .system import System

__all__ = ["CCMOptions", "LambdaSearch", "OptionError", "MAX_DEGREE"]

#: Largest degree of W (and rho) accepted: beyond it the SOS program is out
#: of reach for any system worth a CCM (:data:`sosccm.limits.MAX_METRIC_DEGREE`).
MAX_DEGREE = MAX_METRIC_DEGREE


@dataclass(frozen=True)
class LambdaSearch:
    """Search for the largest contraction rate by bisection.

    Attributes
    ----------
    upper : float
        Largest rate tried, > 0 (tried first).
    tol : float
        Bisection stops when the bracket is narrower than `tol` (``0 < tol < upper``).
    lower : float
        Smallest rate tried, ``0 <= lower < upper``.
    """

    upper: float
    tol: float = 1e-3
    lower: float = 0.0


@dataclass(frozen=True)
class CCMOptions:
    """Options of a CCM search (see :func:`sosccm.ccm.synthesize`).

    Fields left at None are filled by :meth:`resolve` from the system.

    Attributes
    ----------
    degree : int
        Degree of W(x), ``0 <= degree <= MAX_DEGREE``.
    depends_on : tuple of str or None
        States W may depend on. Default: the states no input acts on when B
        is constant with one input per actuated state (so ``dW/dx B = 0``
        holds by construction), else every state. When W may vary along an
        input direction, the form's condition there is imposed exactly: the
        Killing condition on all of W, or for form bperp only ``Bperp'
        (d_b W) Bperp = 0`` (:meth:`SynthesisForm.killing_rows`).
    form : str or None
        A registered form (:mod:`sosccm.ccm.forms`): ``"rho"``, ``"bperp"``,
        ``"analysis"``, ``"guaranteed_cost"``. Default: ``"guaranteed_cost"``
        for that objective, ``"analysis"`` without inputs, else ``"rho"``.
        Without inputs the B-perp condition is the analysis one, so
        ``"bperp"`` resolves to ``"analysis"``.
    rho_degree : int or None
        Degree of rho(x), form rho only (default 2).
    rho_depends_on : tuple of str or None
        States rho may depend on (default: as W).
    lam : float
        The rate: ``dV/dt <= -2 lam V`` (``+ 2 lam W`` in the condition), > 0.
    lam_search : LambdaSearch or None
        Search for the largest rate instead of using `lam`.
    eps : float
        Strictness margin of the main condition, > 0.
    alpha1 : float or None
        ``alpha1 I <= W`` (default 1; ``eps`` for guaranteed cost).
    max_condition : float or None
        Bound on ``alpha2 / alpha1`` (> 1); needs a bounded W.
    objective : str or None
        A registered objective (:mod:`sosccm.ccm.objectives`):
        ``"feasibility"``, ``"condition"``, ``"guaranteed_cost"``. Default:
        ``"condition"`` when W is bounded (compact domain or constant W),
        else ``"feasibility"``.
    cost : (ndarray, ndarray) or None
        ``(Q, R)`` of the guaranteed cost ``x'Qx + u'Ru``, symmetric positive
        definite (objective guaranteed_cost only).
    cost_objective : {"trace", "min_eigenvalue"}
        What guaranteed cost maximises: the mean trace of W over the domain,
        or its lower bound alpha1.
    multiplier_degree : int or "auto"
        Degree of the S-procedure multipliers (even, >= 0), or "auto": 0,
        then 2, the first that is proved. Ignored without a domain.
    cone : {"sos", "sdsos", "dsos"}
        The cone of every Gram matrix (:mod:`sosccm.sos.cones`): ``"sos"``
        positive semidefinite; ``"sdsos"`` scaled diagonally dominant
        (second-order cones); ``"dsos"`` diagonally dominant (linear). The
        last two are cheaper inner approximations (Ahmadi and Majumdar
        2019): a search may fail where SOS succeeds, and every metric found
        is proved by the same verifier (a DD or SDD matrix is PSD).
    solver : str
        ``"clarabel"`` or another registered back end; it must support the
        cones `cone` needs.
    solver_options : dict
        Settings of the solver.
    extensions : dict
        Extension name -> its settings (:mod:`sosccm.ccm.extensions`): extra
        certified conditions beside the form's (a disturbance tube, an
        explicit feedback law, ...).
    sparsity : mapping or None
        A pattern of structurally zero entries of W (:mod:`sosccm.ccm.sparsity`):
        ``{"bandwidth": k}`` (``W_ij = 0`` for ``|i - j| > k``) or
        ``{"zeros": [[a, b], ...]}`` (state names). A restriction of the
        search: a proved metric is a proved CCM.
    chordal : bool
        Impose every matrix condition as a sum of SOS matrices on the
        maximal cliques of a chordal extension of its sparsity graph
        (:mod:`sosccm.sos.chordal`): smaller Gram blocks, a sufficient
        condition (exact for constant matrices). Default False.
    verify : bool
        Run the independent verifier (a result is "verified" only then).
    memory_budget : float or None
        Bytes one solve may take, estimated before the solver runs
        (:mod:`sosccm.sos.size`); None: half the memory available. A program
        above it is not solved (outcome ``too_large``).
    """

    degree: int = 2
    depends_on: tuple[str, ...] | None = None
    form: str | None = None
    rho_degree: int | None = None
    rho_depends_on: tuple[str, ...] | None = None
    lam: float = 0.5
    lam_search: LambdaSearch | None = None
    eps: float = 1e-3
    alpha1: float | None = None
    max_condition: float | None = None
    objective: str | None = None
    cost: tuple[Any, Any] | None = field(default=None, compare=False)
    cost_objective: str = "trace"
    multiplier_degree: int | str = "auto"
    extensions: Mapping[str, Mapping[str, Any]] = field(default_factory=dict, compare=False)
    cone: str = "sos"
    sparsity: Mapping[str, Any] | None = field(default=None, compare=False)
    chordal: bool = False
    solver: str = "clarabel"
    solver_options: Mapping[str, Any] = field(default_factory=dict, compare=False)
    verify: bool = True
    # [scale hook] the memory budget of one solve
    memory_budget: float | None = None

    @classmethod
    def from_keywords(cls, base: CCMOptions | None = None, **overrides: Any) -> CCMOptions:
        """`base` (or the defaults) with keyword overrides; unknown names get a hint."""
        names = [f.name for f in dataclasses.fields(cls)]
        for key in overrides:
            if key not in names:
                close = difflib.get_close_matches(key, names, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ArgumentError(f"unknown option {key!r}{hint}; options: {', '.join(names)}")
        return dataclasses.replace(base or cls(), **overrides)

    @property
    def cost_Q(self) -> np.ndarray:
        """Q of the guaranteed cost."""
        return np.asarray(self.cost[0], dtype=float)

    @property
    def cost_R(self) -> np.ndarray:
        """R of the guaranteed cost."""
        return np.asarray(self.cost[1], dtype=float)

    def resolve(self, system: System) -> CCMOptions:
        """Validate the options for `system` and fill the system-dependent defaults.

        Returns
        -------
        CCMOptions
            With ``form``, ``depends_on``, ``rho_depends_on``, ``rho_degree``,
            ``alpha1`` and ``objective`` set.

        Raises
        ------
        OptionError
            Naming the option (as a ``metric`` key path) and the problem.
        """
        v = _Values()
        degree = v.integer(self.degree, "degree", 0, MAX_DEGREE)
        objective = (
            v.choice(self.objective, "objective", tuple(objectives())) if self.objective else None
        )
        form = self._form(system, objective, v)
        schema = synthesis_form(form)
        schema.check(system, v)
        depends_on = self._depends_on(system, v)
        rho_degree = rho_on = None
        if schema.has_rho:
            rho_degree = v.integer(
                2 if self.rho_degree is None else self.rho_degree, "rho_degree", 0, MAX_DEGREE
            )
            rho_on = (
                depends_on
                if self.rho_depends_on is None
                else v.states(self.rho_depends_on, "rho_depends_on", system)
            )
        elif self.rho_degree is not None and form != "guaranteed_cost":
            # (guaranteed cost replaces the form a file asked for, rho_degree included)
            raise OptionError("rho_degree", f"only used with form rho (form is {form})")
        w_constant = degree == 0 or not depends_on
        bounded = system.domain is not None or w_constant
        compact = system.domain is not None and system.domain.compact
        if objective is None:
            objective = "condition" if compact or w_constant else "feasibility"
            if form == "guaranteed_cost":
                objective = "guaranteed_cost"
        objective_kind(objective).check(form, bounded, v)
        eps = v.positive(self.eps, "eps")
        alpha1 = eps if self.alpha1 is None and form == "guaranteed_cost" else self.alpha1
        alpha1 = 1.0 if alpha1 is None else v.positive(alpha1, "alpha1")
        max_condition = None
        if self.max_condition is not None:
            max_condition = v.number(self.max_condition, "max_condition")
            if max_condition <= 1:
                raise OptionError(
                    "max_condition",
                    f"must be > 1 (it bounds alpha2/alpha1 >= 1), got {self.max_condition!r}",
                )
            if not bounded:
                raise OptionError(
                    "max_condition",
                    "needs a bounded W: give a domain, or degree 0; a non-constant polynomial W is unbounded on R^n",
                )
        cost = self._cost(system, objective, v)
        cost_objective = v.choice(
            self.cost_objective, "cost_objective", ("trace", "min_eigenvalue")
        )
        lam, search = self._rate(v)
        multiplier_degree = self._multiplier_degree(system, v)
        cone = v.choice(self.cone, "cone", GRAM_CONES)
        solver, solver_options = self._solver(cone)
        if not isinstance(self.verify, bool):
            raise OptionError("verify", f"expected true or false, got {self.verify!r}")
        if not isinstance(self.chordal, bool):
            raise OptionError("chordal", f"expected true or false, got {_kind(self.chordal)}")
        sparsity = resolve_sparsity(self.sparsity, system)
        memory_budget = (
            None if self.memory_budget is None else v.positive(self.memory_budget, "memory_budget")
        )
        resolved = dataclasses.replace(
            self,
            degree=degree,
            depends_on=depends_on,
            form=form,
            rho_degree=rho_degree,
            rho_depends_on=rho_on,
            lam=lam,
            lam_search=search,
            eps=eps,
            alpha1=alpha1,
            max_condition=max_condition,
            objective=objective,
            cost=cost,
            cost_objective=cost_objective,
            multiplier_degree=multiplier_degree,
            cone=cone,
            sparsity=sparsity,
            solver=solver,
            solver_options=solver_options,
            memory_budget=memory_budget,
        )
        return dataclasses.replace(resolved, extensions=self._extensions(system, resolved, v))

    # -- pieces of resolve --------------------------------------------------

    def _solver(self, cone: str) -> tuple[str, dict[str, Any]]:
        """The solver's registered name and its settings, checked before any build.

        A solver that cannot solve SDPs or the cones of `cone`, is not
        installed, or is given a setting off its allow-list is refused here,
        not after the program is compiled.
        """
        try:
            backend = solver_class(self.solver)
        except ArgumentError as exc:
            raise OptionError("solver", str(exc)) from None
        if not isinstance(self.solver_options, Mapping):
            raise OptionError("solver", "settings must be a mapping")
        try:
            settings = backend.check_settings(self.solver_options)
        except SettingError as exc:
            raise OptionError(f"solver.{exc.key}", exc.problem) from None
        try:
            backend.check_cones(SOLVER_CONES[cone])
        except ArgumentError as exc:
            raise OptionError("cone", f"{cone}: {exc}") from None
        backend.require_installed()
        return backend.NAME, settings

    def _form(self, system: System, objective: str | None, v: _Values) -> str:
        if objective == "guaranteed_cost" and self.form not in (None, "guaranteed_cost"):
            raise OptionError(
                "form", f"objective guaranteed_cost has its own form; got form {self.form!r}"
            )
        if objective == "guaranteed_cost":
            return "guaranteed_cost"
        if self.form is None:
            return "rho" if system.ninputs else "analysis"
        form = v.choice(self.form, "form", tuple(synthesis_forms()))
        if form == "bperp" and not system.ninputs:
            return "analysis"  # B-perp of no inputs is the identity
        return form

    def _depends_on(self, system: System, v: _Values) -> tuple[str, ...]:
        if self.depends_on is not None:
            return v.states(self.depends_on, "depends_on", system)
        actuated = system.actuated_states() if system.ninputs else ()
        axis_aligned = system.constant_B and (
            not system.ninputs or np.linalg.matrix_rank(system.B_numeric()) == len(actuated)
        )
        if axis_aligned:
            return tuple(s for s in system.states if s not in actuated)
        return system.states

    def _cost(
        self, system: System, objective: str, v: _Values
    ) -> tuple[np.ndarray, np.ndarray] | None:
        if objective != "guaranteed_cost":
            if self.cost is not None:
                raise OptionError(
                    "cost", f"only used with objective guaranteed_cost (objective is {objective})"
                )
            return None
        if self.cost is None:
            raise OptionError("cost", "missing required key (objective is guaranteed_cost)")
        try:
            Q, R = self.cost
        except (TypeError, ValueError):
            raise OptionError("cost", "expected the pair (Q, R)") from None
        return v.spd(Q, "cost.Q", system.nstates), v.spd(R, "cost.R", system.ninputs)

    def _rate(self, v: _Values) -> tuple[float, LambdaSearch | None]:
        if self.lam_search is None:
            return v.positive(self.lam, "lambda"), None
        s = self.lam_search
        upper = v.positive(s.upper, "lambda.upper")
        tol = v.positive(s.tol, "lambda.tol")
        lower = v.number(s.lower, "lambda.lower")
        if tol >= upper:
            raise OptionError("lambda.tol", f"must be below upper ({upper!r}), got {tol!r}")
        if not 0 <= lower < upper:
            raise OptionError(
                "lambda.lower", f"must satisfy 0 <= lower < upper ({upper!r}), got {lower!r}"
            )
        return upper, LambdaSearch(upper, tol, lower)

    def _extensions(self, system: System, resolved: CCMOptions, v: _Values) -> dict:
        if not isinstance(self.extensions, Mapping):
            raise OptionError("extensions", "expected a mapping of extension names to settings")
        out = {}
        wanted = dict(self.extensions)
        for name, ext in synthesis_extensions().items():
            # An extension the system needs (the remainder of fitted dynamics)
            # is always on: without it the claim would not be about the system.
            if name not in wanted and ext.required(system):
                wanted[name] = {}
        for name, settings in wanted.items():
            key = f"extensions.{name}"
            v.choice(name, "extensions", tuple(synthesis_extensions()))
            ext = synthesis_extension(name)
            if ext.forms and resolved.form not in ext.forms:
                raise OptionError(key, f"extends forms {', '.join(ext.forms)}, not {resolved.form}")
            if not isinstance(settings, Mapping):
                raise OptionError(key, f"expected a mapping of settings, got {_kind(settings)}")
            out[name] = ext.settings(settings, system, resolved)
        return out

    def _multiplier_degree(self, system: System, v: _Values) -> int | str:
        if self.multiplier_degree == "auto":
            return "auto"
        if system.domain is None:
            raise OptionError(
                "multiplier_degree",
                "only used with a domain (the global problem has no S-procedure multipliers)",
            )
        degree = v.integer(self.multiplier_degree, "multiplier_degree", 0, MAX_MULTIPLIER_DEGREE)
        if degree % 2:
            raise OptionError(
                "multiplier_degree",
                f"must be even (SOS multipliers have even degree), got {degree}",
            )
        return degree


class _Values:
    """Type and range checks with the messages of the system file."""

    def integer(self, value: Any, key: str, minimum: int, maximum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise OptionError(key, f"expected an integer, got {_kind(value)}")
        value = int(value)
        if not minimum <= value <= maximum:
            shown = value if abs(value) < 10**30 else f"an integer of {value.bit_length()} bits"
            raise OptionError(key, f"must be an integer in [{minimum}, {maximum}], got {shown}")
        return value

    def number(self, value: Any, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
            raise OptionError(key, f"expected a number, got {_kind(value)}")
        try:
            number = float(value)
        except OverflowError:
            raise OptionError(key, "number is too large") from None
        if not math.isfinite(number):
            raise OptionError(key, f"must be finite, got {value!r}")
        maximum = option_maximum(key)  # sosccm.limits: far beyond any meaningful value
        if abs(number) > maximum:
            raise OptionError(
                key, f"{number:g} is out of range: the limit is {maximum:g} (see docs/security.md)"
            )
        return number

    def positive(self, value: Any, key: str) -> float:
        number = self.number(value, key)
        if number <= 0:
            raise OptionError(key, f"{key.split('.')[-1]} must be positive, got {value!r}")
        return number

    def choice(self, value: Any, key: str, options: Sequence[str]) -> str:
        if not isinstance(value, str) or value not in options:
            close = difflib.get_close_matches(str(value), list(options), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise OptionError(key, f"must be one of {', '.join(options)}, got {_kind(value)}{hint}")
        return value

    def states(self, names: Any, key: str, system: System) -> tuple[str, ...]:
        if isinstance(names, str) or not isinstance(names, Sequence | tuple):
            raise OptionError(key, f"expected a list of state names, got {_kind(names)}")
        out = []
        for i, name in enumerate(names):
            name = str(name)
            if name not in system.states:
                close = difflib.get_close_matches(name, list(system.states), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise OptionError(
                    f"{key}[{i}]",
                    f"{name!r} is not a state{hint}; states: {', '.join(system.states)}",
                )
            out.append(name)
        if len(set(out)) != len(out):
            raise OptionError(key, "names are not unique")
        return tuple(out)

    def spd(self, value: Any, key: str, size: int) -> np.ndarray:
        try:
            M = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise OptionError(key, "expected a matrix of numbers") from None
        if M.shape != (size, size):
            raise OptionError(key, f"has shape {M.shape} but should be {(size, size)}")
        if not np.all(np.isfinite(M)):
            raise OptionError(key, "entries must be finite")
        if np.abs(M).max(initial=0.0) > MAX_MAGNITUDE:
            raise OptionError(key, f"entries must be at most {MAX_MAGNITUDE:g} in absolute value")
        if not np.allclose(
            M, M.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.abs(M).max(initial=0)))
        ):
            raise OptionError(key, "matrix is not symmetric")
        smallest = float(np.linalg.eigvalsh(M).min()) if size else 1.0
        if smallest <= 0:
            raise OptionError(
                key, f"matrix is not positive definite (smallest eigenvalue {smallest:.3g})"
            )
        return M


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"boolean {value}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, Sequence):
        return "a list"
    return f"{type(value).__name__} {value!r}"
