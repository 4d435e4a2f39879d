"""Extension ``invariant``: the domain is a compact, forward-invariant annulus free of equilibria.

For ``x' = f(x)`` and polynomials ``V`` (outer) and ``U`` (``V_inner``;
the same ``V`` for an annulus between two level sets of one polynomial), the
domain must be exactly ``R = {U(x) >= inner, V(x) <= outer}`` (a
semialgebraic domain whose inequalities are ``U - inner`` and ``outer - V``,
no equalities). With ``dV/dt = grad V . f`` and polynomials ``t_o``, ``t_i``
of any sign, four 1 x 1 conditions are claimed:

* ``invariant_outer``: ``-dV/dt + t_o (outer - V) >= margin`` on ``R``, so
  ``dV/dt <= -margin < 0`` on the outer boundary ``V = outer``;
* ``invariant_inner``: ``dU/dt + t_i (U - inner) >= margin`` on ``R``, so
  ``dU/dt >= margin > 0`` on the inner boundary ``U = inner``;
* ``flow_nonzero``: ``f' f >= flow_margin > 0`` on ``R``: no equilibrium in it;
* ``sublevel_bounded``: ``V - sigma x' x >= offset`` for **every** x (the
  constraint must carry no multiplier, which the verifier checks), so
  ``R`` lies in the ball ``x' x <= (outer - offset) / sigma``: compact.

The boundary of ``R`` lies in the two level sets, where the flow points into
``R``: ``R`` is forward invariant. With form ``transverse`` (transverse
contraction on ``R``) every solution starting in ``R`` converges to a unique,
orbitally stable limit cycle in ``R`` (Manchester and Slotine, 2014).
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from sosccm.certificate.extensions.base import Extension, register
from sosccm.certificate.jsonpath import join, only_keys, require
from sosccm.certificate.numbers import format_number, parse_number
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import CertificateError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from sosccm.certificate.model import Certificate

__all__ = ["Invariant", "CONDITIONS", "GLOBAL_CONDITION"]

CONDITIONS = ("invariant_outer", "invariant_inner", "flow_nonzero", "sublevel_bounded")
GLOBAL_CONDITION = "sublevel_bounded"
_POLYS = ("V", "V_inner", "t_outer", "t_inner")
_NUMBERS = ("inner", "outer", "margin", "flow_margin", "sigma", "offset")


class Invariant(Extension):
    """The certificate side of extension ``invariant`` (see the module docstring)."""

    name = "invariant"
    forms = ("transverse", "analysis")

    def read(self, data: Mapping[str, Any], cert_shape: tuple[int, int], where: str) -> dict:
        n, m = cert_shape
        if not isinstance(data, Mapping):
            raise CertificateError(f"{where}: expected an object")
        only_keys(data, _POLYS + _NUMBERS, where)
        if m:
            raise CertificateError(f"{where}: an invariant region is for x' = f(x) (no inputs)")
        out: dict[str, Any] = {
            k: ExactPolynomial.from_json(require(data, k, where), n, join(where, k)) for k in _POLYS
        }
        for k in _NUMBERS:
            out[k] = parse_number(require(data, k, where), join(where, k))
        if out["V_inner"] == out["V"] and not out["inner"] < out["outer"]:
            raise CertificateError(f"{where}: inner must be below outer")
        for k in ("margin", "flow_margin", "sigma"):
            if out[k] <= 0:
                raise CertificateError(f"{where}.{k}: must be > 0, found {out[k]}")
        return out

    def write(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {k: fields[k].to_json() for k in _POLYS}
        out.update({k: format_number(Fraction(fields[k])) for k in _NUMBERS})
        return out

    def conditions(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        return CONDITIONS

    def rows(self, condition: str, n: int, m: int) -> int:
        return 1

    def margin(self, condition: str, cert: Certificate) -> Fraction:
        fields = cert.extensions[self.name]
        key = {
            "invariant_outer": "margin",
            "invariant_inner": "margin",
            "flow_nonzero": "flow_margin",
            "sublevel_bounded": "offset",
        }.get(condition)
        if key is None:
            return super().margin(condition, cert)
        return Fraction(fields[key])

    def module_constants(self, cert: Certificate) -> dict[str, Any]:
        fields = cert.extensions[self.name]

        def data(p: ExactPolynomial) -> dict[str, list]:
            return {
                "exponents": [list(e) for e in p.exponents],
                "coefficients": [float(c) for c in p.coefficients],
            }

        return {
            "INVARIANT_V": data(fields["V"]),
            "INVARIANT_U": data(fields["V_inner"]),
            "INVARIANT_LEVELS": [float(fields["inner"]), float(fields["outer"])],
        }

    def claim_lines(self, cert: Certificate) -> list[str]:
        f = cert.extensions[self.name]
        return [
            f"Invariant region (extension 'invariant'): U(x) >= {float(f['inner']):g}, V(x) <= "
            f"{float(f['outer']):g} (U, V: INVARIANT_U, INVARIANT_V) is the domain;",
            "    dV/dt < 0 on V = outer, dU/dt > 0 on U = inner, |f| > 0 on it, and it is bounded,",
            "so it is compact, forward invariant and free of equilibria.",
        ]


register(Invariant())
