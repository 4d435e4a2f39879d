"""Form ``bperp``: ``Bperp' (-d_f W + A W + W A' + 2 lambda W) Bperp <= -eps I``.

The condition projected onto the null space of ``B'`` (Manchester and
Slotine, IEEE TAC 2017): no multiplier is searched and B is constant. Along
the input directions only the projected block must not change (their strong
CCM condition (C2)):

    Bperp' (d_{b_j} W - (db_j/dx) W - W (db_j/dx)') Bperp = 0,  j = 1..m,

so W's other blocks may depend on actuated states. Then every ``dx`` with
``B' M dx = 0`` sees a contraction condition that does not depend on the
input, so along the geodesic of ``M = W^-1`` some input gives ``dE/dt <= -2
lambda E``, and the min-norm controller (the smallest such input at the
endpoint) applies. The path integral ``-1/2 int rho B' M gamma_s`` needs a
``rho(x)`` that works for every input, i.e. ``dW/dx B = 0`` on all of W
(form rho), so this form supports "min_norm" only (docs/system-file.md,
"W and the actuated states").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sosccm.certificate.forms.base import Form, register
from sosccm.errors import CertificateError

__all__ = ["Bperp"]


class Bperp(Form):
    """The B-perp form (see the module docstring)."""

    name = "bperp"
    condition = "contraction"
    # No rho, and W may vary along the inputs outside Bperp' W Bperp: no path integral.
    controller_modes = ("min_norm",)

    def read_fields(self, metric: Mapping[str, Any], n: int, m: int, where: str) -> dict:
        if m == 0:
            raise CertificateError(
                f"{where}.form: form 'bperp' needs inputs; without inputs the form is 'analysis'"
            )
        return {}

    def condition_source(self) -> list[str]:
        return [
            "    w, dw, a = W(x), dW_dx(x), A(x)",
            "    aw = a @ w",
            '    C = aw + np.swapaxes(aw, 1, 2) - np.einsum("nkij,nk->nij", dw, f(x))',
            "    C = C + 2 * LAMBDA * w",
            "    # B is constant for this form: one null-space basis of B' serves every x.",
            "    u, s, _ = np.linalg.svd(B(x[0]))",
            "    perp = u[:, int(np.sum(s > 1e-12)) :]",
            "    C = perp.T[None] @ C @ perp[None]",
        ]

    def claim_lines(self) -> list[str]:
        return [
            "    d' (d_f W - A W - W A' - 2 LAMBDA W) d >= EPS |d|^2  for all d with B' d = 0",
            "    Bperp' (d_b W) Bperp = 0 for every input column b (B constant): the block of W"
            " seen by the claim does not change along the input directions",
        ]

    def conclusion(self) -> str:
        return (
            "Hence the differential Lyapunov function V = dx' M(x) dx satisfies dV/dt <= "
            "-2 LAMBDA V along the closed loop while x stays in the domain, so the Riemannian "
            "distance to the reference decays like exp(-LAMBDA t). Form 'bperp': only the "
            "min-norm controller applies (rho is None; its geodesic uses the full W, and "
            "W's blocks outside Bperp' W Bperp may depend on actuated states)."
        )


register(Bperp())
