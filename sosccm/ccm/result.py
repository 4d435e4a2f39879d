"""The outcome of a CCM search: :class:`CCMResult` and its :class:`Outcome` vocabulary."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from ..poly import PolyMatrix, Polynomial
from .options import CCMOptions
from .system import System

__all__ = ["Outcome", "CCMResult"]


class Outcome(str, Enum):
    """What a CCM search ended with (compares equal to its value, e.g. ``"verified"``)."""

    #: Found, and proved by the independent verifier.
    VERIFIED = "verified"
    #: The solver returned a metric the verifier did not prove (or verification was off).
    UNVERIFIED = "unverified"
    #: No metric of this form exists at these settings.
    INFEASIBLE = "infeasible"
    #: The solver stopped without an accurate answer (iterations, time, precision).
    INACCURATE = "inaccurate"
    #: The solver failed.
    SOLVER_ERROR = "solver_error"
    #: [scale hook] Not solved: the estimated solver memory is above the budget.
    TOO_LARGE = "too_large"

    def __str__(self) -> str:
        return self.value


@dataclass
class CCMResult:
    """Outcome of a CCM search.

    Attributes
    ----------
    status : Outcome
        ``verified`` only when the independent verifier proved the certificate.
    message : str
        What happened and, for failures, what to try.
    system : System
    options : CCMOptions
        The resolved options of the search that produced this result.
    W : PolyMatrix or None
        Dual metric in the user's coordinates.
    rho : Polynomial or None
        Multiplier of the path-integral controller (None without one).
    lam, eps, alpha1 : float
    alpha2 : float or None
        None when unbounded (a global problem with non-constant W).
    solver : dict
        Solver status, iterations, time, residuals (``r_prim``, ``r_dual``,
        ``identity_residual``, ``min_gram_eigenvalue``, ``gram_margin``).
    certificate : sosccm.certificate.Certificate or None
    verification : sosccm.verify.VerificationReport or None
    sizes : dict
        Decision variables, Gram block sizes, equality rows.
    times : dict
        Seconds: ``build``, ``solve``, ``verify`` and ``total``.
    optimum : dict
        For an optimising objective: ``quantity`` (what was optimised),
        ``solver_value`` (the float optimum of the first solve),
        ``certified_value`` (of the proved metric), ``gap`` (relative),
        ``back_off`` (the slack of the proved back-off candidate) and
        ``blend_weight`` (w: the proved metric is ``(1 - w)`` times a
        boundary point within the 1% target plus ``w`` times that
        candidate; 1 when there was no blend).
    search : dict
        For a rate search: the bisection history; for a back-off: the
        candidates tried and why each failed.
    warnings : list of str
        Things a careful user should know (huge gains, a search bound that
        was itself feasible, ...).
    """

    status: Outcome
    message: str
    system: System
    options: CCMOptions
    W: PolyMatrix | None = None
    rho: Polynomial | None = None
    lam: float = 0.0
    eps: float = 0.0
    alpha1: float = 0.0
    alpha2: float | None = None
    solver: dict = field(default_factory=dict)
    certificate: Any | None = None
    verification: Any | None = None
    sizes: dict = field(default_factory=dict)
    times: dict = field(default_factory=dict)
    optimum: dict = field(default_factory=dict)
    search: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @property
    def verified(self) -> bool:
        """True only when the independent verifier proved the certificate."""
        return self.status == Outcome.VERIFIED

    @property
    def condition_number(self) -> float | None:
        """``alpha2 / alpha1`` (None when unbounded or no metric)."""
        return None if self.alpha2 is None or self.W is None else self.alpha2 / self.alpha1

    def price_of_proof(self) -> str:
        """E.g. ``"condition 10.52 certified (solver optimum 10.39, +1.3%)"`` ("" if none)."""
        o = self.optimum
        if not o or o.get("certified_value") is None:
            return ""
        gap = o.get("gap")
        sign = "+" if gap is not None and gap >= 0 else ""
        return (
            f"{o['quantity']} {o['certified_value']:.6g} certified (solver optimum "
            f"{o['solver_value']:.6g}, {sign}{100 * gap:.2g}%)"
        )

    def summary(self) -> str:
        """A few lines for people."""
        lines = [f"{self.system.name}: {self.status} - {self.message}"]
        if self.W is not None:
            a2 = "unbounded" if self.alpha2 is None else f"{self.alpha2:.6g}"
            lines.append(
                f"  lambda = {self.lam:.6g}, eps = {self.eps:.3g}, alpha1 = {self.alpha1:.6g}, "
                f"alpha2 = {a2}"
            )
        if self.price_of_proof():
            lines.append("  " + self.price_of_proof())
        if self.sizes:
            lines.append(
                f"  {self.sizes.get('variables')} variables, Gram blocks "
                f"{self.sizes.get('gram_blocks')}, {self.sizes.get('equality_rows')} equality rows"
            )
        if self.times:
            lines.append("  times: " + ", ".join(f"{k} {v:.3f} s" for k, v in self.times.items()))
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)
