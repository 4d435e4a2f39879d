"""What to tell a user whose search failed, or succeeded with numbers to worry about.

Advice is computed from the system and the options, never guessed: an
uncontrollable mode of the linearisation at an equilibrium that is not
stable at the rate rules out every CCM of that rate (the linearisation of a
CCM at an equilibrium is a rate-``lambda`` stabilising metric for the
linear system), so the user is told that instead of "try a higher degree".
"""

from __future__ import annotations

import numpy as np

from .options import CCMOptions
from .system import System

__all__ = ["infeasible_advice", "uncontrollable_modes", "gain_warnings"]

GENERIC = (
    "try a higher metric degree, a higher rho or multiplier degree, a smaller lambda, "
    "a larger max_condition or a smaller domain"
)
# Numbers that make a proved metric useless in practice.
LARGE_CONDITION = 1e3
LARGE_RHO = 1e4


def uncontrollable_modes(system: System, lam: float) -> list[str]:
    """Modes of the linearisation at ``x = 0`` that no input can move and that decay slower than `lam`.

    Checked only where ``f(0) = 0`` (an equilibrium): the PBH test ``rank [A
    - mu I, B] < n`` for each eigenvalue ``mu`` of ``A = df/dx(0)`` with
    ``Re mu > -lam``. Each such mode rules out a CCM of rate `lam`.
    """
    n = system.nstates
    origin = np.zeros(n)
    if np.any(np.abs([float(fi.evaluate(origin)) for fi in system.f]) > 1e-12):
        return []
    A = np.asarray(system.jacobian().evaluate(origin), dtype=float).reshape(n, n)
    B = np.asarray(system.B.evaluate(origin), dtype=float).reshape(n, system.ninputs)
    out = []
    for mu in np.linalg.eigvals(A):
        if mu.real <= -lam:
            continue
        pbh = np.hstack([A - mu * np.eye(n), B.astype(complex)])
        if np.linalg.matrix_rank(pbh, tol=1e-9 * max(1.0, np.abs(pbh).max())) < n:
            out.append(f"{mu.real:.4g}" + (f"{mu.imag:+.4g}j" if abs(mu.imag) > 1e-12 else ""))
    return out


def infeasible_advice(system: System, options: CCMOptions) -> str:
    """The advice for an infeasible search, most specific first."""
    modes = uncontrollable_modes(system, options.lam)
    if modes:
        return (
            f"the linearisation at the equilibrium x = 0 has uncontrollable mode(s) with "
            f"eigenvalue {', '.join(modes)}, which decay slower than exp(-lambda t) "
            f"(lambda = {options.lam:g}): no metric of this rate exists; lower lambda below "
            "minus their real part, or add an input that reaches them"
        )
    if system.ninputs and not system.constant_B and set(options.depends_on) == set(system.states):
        unactuated = [s for s in system.states if s not in system.actuated_states()]
        hint = f"depends_on: [{', '.join(unactuated)}]" if unactuated else "a lower degree"
        return (
            "B depends on the state, so dW/dx B = 0 must hold exactly for a W in every state; "
            f"try {hint} (W independent of the actuated states), or {GENERIC}"
        )
    missing = [s for s in system.actuated_states() if s not in options.depends_on]
    if (
        options.form == "bperp"
        and missing
        and options.degree > 0
        and "explicit" not in options.extensions
    ):
        listed = ", ".join((*options.depends_on, *missing))
        return (
            f"W ignores the actuated state(s) {', '.join(missing)}; form bperp needs only "
            "Bperp' (d_b W) Bperp = 0, so W's other blocks may depend on them: try "
            f"depends_on: [{listed}], or {GENERIC}"
        )
    return GENERIC


def gain_warnings(
    alpha1: float, alpha2: float | None, rho_max: float | None, *, controlled: bool = True
) -> list[str]:
    """Warnings for a proved metric whose condition number or multiplier is huge.

    ``controlled`` is False for a system without inputs (analysis, transverse
    contraction): there are no gains, only the convergence bound's factor.
    """
    out = []
    if alpha2 is not None and alpha2 / alpha1 > LARGE_CONDITION:
        what = (
            "the tracking bound sqrt(alpha2/alpha1)|e0| is loose and the gains are large"
            if controlled
            else "Euclidean distances in the convergence bound grow by up to sqrt(alpha2/alpha1)"
        )
        out.append(
            f"condition number alpha2/alpha1 = {alpha2 / alpha1:.3g}: {what}; set max_condition"
        )
    if rho_max is not None and rho_max > LARGE_RHO:
        out.append(
            f"rho reaches {rho_max:.3g} on the domain: the path-integral gain -rho/2 B'M is huge; "
            "set max_condition or lower lambda"
        )
    return out
