"""Form ``transverse``: transverse contraction of ``x' = f(x)``, ``-d_f W + A W + W A' - rho f f' + 2 lambda W <= -eps I``.

Manchester and Slotine, "Transverse contraction criteria for existence,
stability, and robustness of a limit cycle" (Systems & Control Letters,
2014), and the seed paper's Sec. "On Transverse Contraction": for an
autonomous system, with ``Q = f f'`` and a multiplier ``rho(x)`` of any sign,
the condition says that ``V = dx' M dx`` decays at rate ``2 lambda`` for every
``dx`` with ``dx' M f = 0``, i.e. transversally to the flow (by Finsler's
lemma; the seed reads it as the stabilisability of ``x' = f(x) + f(x) u``:
an input along the flow changes the speed, not the phase portrait). It
cannot hold where ``f = 0`` with a contraction of the flow direction itself,
so the region should exclude the equilibria. With a compact, forward-invariant
region free of equilibria (extension ``invariant``) every solution in it
converges to a unique, orbitally stable limit cycle.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sosccm.certificate.forms.base import Form, register
from sosccm.certificate.jsonpath import require
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import CertificateError

__all__ = ["Transverse"]


class Transverse(Form):
    """The transverse-contraction form (see the module docstring)."""

    name = "transverse"
    condition = "contraction"
    fields = ("rho",)
    controller_modes = ()
    margin_label = "transverse contraction margin"

    def read_fields(self, metric: Mapping[str, Any], n: int, m: int, where: str) -> dict:
        if m:
            raise CertificateError(
                f"{where}.form: form 'transverse' is for autonomous systems (no inputs)"
            )
        rho = require(metric, "rho", where)
        return {"rho": ExactPolynomial.from_json(rho, n, f"{where}.rho")}

    def write_fields(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        return {"rho": fields["rho"].to_json()}

    def module_constants(self, cert: Any) -> dict[str, Any]:
        rho = cert.fields["rho"]
        return {
            "TRANSVERSE_RHO": {
                "exponents": [list(e) for e in rho.exponents],
                "coefficients": [float(c) for c in rho.coefficients],
            }
        }

    def condition_source(self) -> list[str]:
        return [
            "    w, dw, a, fx = W(x), dW_dx(x), A(x), f(x)",
            "    aw = a @ w",
            '    C = aw + np.swapaxes(aw, 1, 2) - np.einsum("nkij,nk->nij", dw, fx)',
            "    C = C + 2 * LAMBDA * w",
            '    e = np.asarray(TRANSVERSE_RHO["exponents"], dtype=float).reshape(-1, NSTATES)',
            '    c = np.asarray(TRANSVERSE_RHO["coefficients"], dtype=float)',
            "    r = np.prod(x[:, None, :] ** e[None], axis=2) @ c",
            "    C = C - r.reshape(-1, 1, 1) * (fx[:, :, None] * fx[:, None, :])",
        ]

    def claim_lines(self) -> list[str]:
        return [
            "    d_f W - A W - W A' + rho f f' - 2 LAMBDA W >= EPS I  "
            "(rho: TRANSVERSE_RHO, any sign)"
        ]

    def conclusion(self) -> str:
        return (
            "Hence V = dx' M(x) dx decays like exp(-2 LAMBDA t) for every dx with dx' M f = 0 "
            "while x stays in the domain: transverse contraction (Manchester and Slotine, 2014). "
            "With a compact, forward-invariant domain free of equilibria (extension "
            "'invariant', when present, proves it) every solution in the domain converges to a "
            "unique, orbitally stable limit cycle. There are no inputs, so there is no controller."
        )


register(Transverse())
