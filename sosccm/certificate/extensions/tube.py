"""Extension ``tube``: a certified disturbance gain and control bound (``docs/tubes.md``).

With ``x' = f(x) + B(x) u + Bw(x) w``, ``|w(t)| <= w_max`` and a CCM of rate
``lambda`` with ``M = W^-1``, the certificate claims on the domain

* ``tube_disturbance``: ``[[W, Bw], [Bw', beta I_p]] >= 0``, i.e.
  ``Bw' M Bw <= beta I`` (Schur complement, W > 0 by ``metric_lower``);
* ``tube_control``: ``[[W, rho B], [rho B', kappa I_m]] >= 0``, i.e.
  ``rho^2 B' M B <= kappa I``;
* ``tube_state_<i>``: ``s_i - W_ii >= 0`` (per-state bounds of W).

All with margin 0 and congruence ``blockdiag(H^-1, I)`` (``H^-1`` restricted
to the state for ``tube_state_<i>``). Hence, while the state stays in the
domain, the Riemannian distance to the reference obeys

``d(t) <= d(0) exp(-lambda t) + sqrt(beta) w_max / lambda (1 - exp(-lambda t))``,

``|x - x_ref| <= sqrt(alpha2) d``, ``|x_i - x_ref,i| <= sqrt(s_i) d`` and the
path-integral feedback ``|u - u_ref| <= 1/2 sqrt(kappa) d``. The bounds on
``d`` need only ``dE/dt <= -2 lambda E`` along the geodesic for the nominal
plant, so they hold for the min-norm law at rate lambda too, whose
correction is at most the path integral's (a feasible point of its QP), so
the control bound does as well.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from sosccm.certificate.extensions.base import Extension, register
from sosccm.certificate.jsonpath import join, number_list, only_keys, require
from sosccm.certificate.numbers import format_number, parse_number
from sosccm.errors import CertificateError

__all__ = ["Tube", "DISTURBANCE", "CONTROL", "STATE_PREFIX", "upper_float"]

DISTURBANCE = "tube_disturbance"
CONTROL = "tube_control"
STATE_PREFIX = "tube_state_"
#: Maximum disturbance columns (the matrix has n + p rows).
MAX_DISTURBANCES = 64
#: Relative widening of the module's floating-point tube formulas (sqrt, products).
FLOAT_WIDENING = 1e-12


def upper_float(x: Fraction) -> float:
    """The smallest float ``>= x`` (an exact bound rounded outwards)."""
    f = float(x)
    return f if Fraction(f) >= x else math.nextafter(f, math.inf)


class Tube(Extension):
    """The disturbance tube and control bound of the rho form (module docstring)."""

    name = "tube"
    forms = ("rho",)

    def read(self, data: Mapping[str, Any], cert_shape: tuple[int, int], where: str) -> dict:
        n, m = cert_shape
        only_keys(data, ("beta", "kappa", "state_bounds", "disturbances"), where)
        out: dict[str, Any] = {}
        for key in ("beta", "kappa"):
            value = parse_number(require(data, key, where), join(where, key))
            if value <= 0:
                raise CertificateError(f"{join(where, key)}: must be > 0, got {value}")
            out[key] = value
        bounds = number_list(require(data, "state_bounds", where), join(where, "state_bounds"), n)
        if any(b <= 0 for b in bounds):
            raise CertificateError(f"{join(where, 'state_bounds')}: every bound must be > 0")
        out["state_bounds"] = bounds
        p = require(data, "disturbances", where)
        if isinstance(p, bool) or not isinstance(p, int) or not 1 <= p <= MAX_DISTURBANCES:
            raise CertificateError(
                f"{join(where, 'disturbances')}: expected an integer in 1..{MAX_DISTURBANCES}"
            )
        out["disturbances"] = p
        if m == 0:
            raise CertificateError(f"{where}: the control bound needs inputs")
        return out

    def write(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        return {
            "beta": format_number(fields["beta"]),
            "kappa": format_number(fields["kappa"]),
            "state_bounds": [format_number(b) for b in fields["state_bounds"]],
            "disturbances": int(fields["disturbances"]),
        }

    def conditions(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        n = len(fields["state_bounds"])
        return (DISTURBANCE, CONTROL, *(f"{STATE_PREFIX}{i}" for i in range(n)))

    def rows_of(self, condition: str, n: int, m: int, fields: Mapping[str, Any]) -> int:
        if condition == DISTURBANCE:
            return n + int(fields["disturbances"])
        if condition == CONTROL:
            return n + m
        return 1

    def margin(self, condition: str, cert: Any) -> Fraction:
        return Fraction(0)

    # -- generated module -------------------------------------------------

    def module_constants(self, cert: Any) -> dict[str, Any]:
        fields = cert.extensions[self.name]
        return {
            "W_BW_GAIN": upper_float(fields["beta"]),
            "CONTROL_GAIN": upper_float(fields["kappa"]),
            "W_DIAGONAL_BOUNDS": tuple(upper_float(b) for b in fields["state_bounds"]),
        }

    def module_names(self, cert: Any) -> tuple[str, ...]:
        return ("control_bound", "riemannian_bound", "state_tube_radii", "tube_radius")

    def module_source(self, cert: Any) -> list[str]:
        w = f"(1.0 + {FLOAT_WIDENING!r})"
        return [
            "def riemannian_bound(t, d0, w_max):",
            '    """Certified d(t) <= d0 e^(-LAMBDA t) + sqrt(W_BW_GAIN) w_max / LAMBDA (1 - e^(-LAMBDA t))."""',
            "    t = np.asarray(t, dtype=float)",
            "    decay = np.exp(-LAMBDA * t)",
            f"    return {w} * (d0 * decay + np.sqrt(W_BW_GAIN) * w_max / LAMBDA * (1.0 - decay))",
            "",
            "",
            "def tube_radius(w_max, d0=0.0):",
            '    """Certified Euclidean tube radius sqrt(ALPHA2) max(d0, sqrt(W_BW_GAIN) w_max / LAMBDA)."""',
            "    d = max(float(d0), np.sqrt(W_BW_GAIN) * float(w_max) / LAMBDA)",
            f"    return float({w} * np.sqrt(ALPHA2) * d)",
            "",
            "",
            "def state_tube_radii(w_max, d0=0.0):",
            '    """Certified per-state radii sqrt(W_DIAGONAL_BOUNDS[i]) max(d0, sqrt(W_BW_GAIN) w_max / LAMBDA)."""',
            "    d = max(float(d0), np.sqrt(W_BW_GAIN) * float(w_max) / LAMBDA)",
            f"    return {w} * np.sqrt(np.asarray(W_DIAGONAL_BOUNDS)) * d",
            "",
            "",
            "def control_bound(w_max, d0=0.0):",
            '    """Certified |u - u_ref| <= 1/2 sqrt(CONTROL_GAIN) max(d0, sqrt(W_BW_GAIN) w_max / LAMBDA)."""',
            "    d = max(float(d0), np.sqrt(W_BW_GAIN) * float(w_max) / LAMBDA)",
            f"    return float({w} * 0.5 * np.sqrt(CONTROL_GAIN) * d)",
        ]

    def claim_lines(self, cert: Any) -> list[str]:
        return [
            "Extension tube, on the domain:",
            "    [[W, Bw], [Bw', W_BW_GAIN I]] >= 0,  [[W, rho B], [rho B', CONTROL_GAIN I]] >= 0,",
            "    W_ii <= W_DIAGONAL_BOUNDS[i];",
            "so for |w| <= w_max, while x stays in the domain, with a continuous-time",
            "feedback that enforces dE/dt <= -2 LAMBDA E along the geodesic (the geodesic",
            "path integral, or min_norm at rate LAMBDA): d(t) <= riemannian_bound(t, d(0), w_max), i.e.",
            "d0 e^(-LAMBDA t) + sqrt(W_BW_GAIN) w_max / LAMBDA (1 - e^(-LAMBDA t)),",
            "|x - x_ref| <= sqrt(ALPHA2) d, |x_i - x_ref,i| <= sqrt(W_DIAGONAL_BOUNDS[i]) d",
            "and |u - u_ref| <= 1/2 sqrt(CONTROL_GAIN) d.",
        ]


register(Tube())
