"""Extension ``tube``: a certified disturbance gain and control bound (``docs/tubes.md``).

With ``x' = f(x) + B(x) u + Bw(x) w``, ``|w(t)| <= w_max`` and a CCM of rate
``lambda`` with ``M = W^-1``, the certificate claims on the domain

* ``tube_disturbance``: ``[[W, Bw], [Bw', beta I_p]] >= 0``, i.e.
  ``Bw' M Bw <= beta I`` (Schur complement, W > 0 by ``metric_lower``);
* ``tube_control``: ``[[W, rho B], [rho B', kappa I_m]] >= 0``, i.e.
  ``rho^2 B' M B <= kappa I``, only when ``kappa`` is given (form ``rho``; a
  ``bperp`` metric has no rho, so its certificate claims no control bound,
  and the generated module then exports no ``CONTROL_GAIN`` and no
  ``control_bound``);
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

A non-polynomial ``Bw`` (``cos phi`` for PVTOL) adds ``disturbance_fit``: the
certificate's ``system.Bw`` is then a polynomial fit ``Bw_p`` of the true
``Bw_t`` (trees ``true_Bw``, row-major) on the box, with entrywise bounds
``|Bw_t - Bw_p| <= e`` and ``norm >= ||e||_F``; ``tube_disturbance`` is claimed
for ``Bw_p`` with corner ``beta_fit``, and the true gain follows from
``||M^(1/2) Bw_t|| <= ||M^(1/2) Bw_p|| + ||M^(1/2)|| ||Bw_t - Bw_p|| <=
sqrt(beta_fit) + norm / sqrt(alpha1)`` (``W >= alpha1 I``, and ``||E||_2 <=
|| |E| ||_2 <= ||e||_F``): ``beta >= (sqrt(beta_fit) + norm / sqrt(alpha1))^2``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from sosccm.certificate.expression import trees_from_json
from sosccm.certificate.extensions.base import Extension, register
from sosccm.certificate.extensions.remainder import tree_source
from sosccm.certificate.jsonpath import join, number_list, number_matrix, only_keys, require
from sosccm.certificate.numbers import format_number, parse_number
from sosccm.errors import CertificateError

__all__ = ["Tube", "DISTURBANCE", "CONTROL", "STATE_PREFIX", "disturbance_corner", "upper_float"]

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


def disturbance_corner(fields: Mapping[str, Any]) -> Fraction:
    """The corner of ``tube_disturbance``: ``beta``, or ``beta_fit`` for a fitted Bw."""
    fit = fields.get("disturbance_fit")
    return fields["beta"] if fit is None else fit["beta_fit"]


def _read_fit(data: Any, n: int, p: int, where: str) -> dict[str, Any]:
    """``disturbance_fit``: the true Bw's trees, the fit's bounds and the fit's gain."""
    if not isinstance(data, Mapping):
        raise CertificateError(f"{where}: expected an object")
    only_keys(data, ("beta_fit", "fit_degree", "true_Bw", "bounds", "norm"), where)
    trees = trees_from_json(require(data, "true_Bw", where), n, join(where, "true_Bw"), n * p)
    degree = require(data, "fit_degree", where)
    if isinstance(degree, bool) or not isinstance(degree, int) or not 0 <= degree <= 100:
        raise CertificateError(f"{join(where, 'fit_degree')}: expected an integer in 0..100")
    bounds = number_matrix(require(data, "bounds", where), join(where, "bounds"), n, p)
    if any(v < 0 for row in bounds for v in row):
        raise CertificateError(f"{join(where, 'bounds')}: bounds must be >= 0")
    out: dict[str, Any] = {"fit_degree": degree, "bounds": bounds}
    out["true_Bw"] = tuple(tuple(trees[i * p : (i + 1) * p]) for i in range(n))
    for key in ("beta_fit", "norm"):
        value = parse_number(require(data, key, where), join(where, key))
        if value < 0 or (key == "beta_fit" and value == 0):
            raise CertificateError(
                f"{join(where, key)}: must be {'> 0' if key == 'beta_fit' else '>= 0'}"
            )
        out[key] = value
    return out


class Tube(Extension):
    """The disturbance tube (forms rho and bperp) and control bound (rho only; module docstring)."""

    name = "tube"
    forms = ("rho", "bperp")

    def read(self, data: Mapping[str, Any], cert_shape: tuple[int, int], where: str) -> dict:
        n, m = cert_shape
        only_keys(data, ("beta", "kappa", "state_bounds", "disturbances", "disturbance_fit"), where)
        out: dict[str, Any] = {}
        for key in ("beta", "kappa"):
            if key == "kappa" and data.get(key) is None:
                continue  # no control bound claimed (a form without rho)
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
        if data.get("disturbance_fit") is not None:
            out["disturbance_fit"] = _read_fit(
                data["disturbance_fit"], n, p, join(where, "disturbance_fit")
            )
        if m == 0 and "kappa" in out:
            raise CertificateError(f"{where}: the control bound needs inputs")
        return out

    def write(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        out: dict[str, Any] = {"beta": format_number(fields["beta"])}
        if fields.get("kappa") is not None:
            out["kappa"] = format_number(fields["kappa"])
        out["state_bounds"] = [format_number(b) for b in fields["state_bounds"]]
        out["disturbances"] = int(fields["disturbances"])
        fit = fields.get("disturbance_fit")
        if fit is not None:
            out["disturbance_fit"] = {
                "beta_fit": format_number(fit["beta_fit"]),
                "fit_degree": int(fit["fit_degree"]),
                "true_Bw": [t.to_json() for row in fit["true_Bw"] for t in row],
                "bounds": [[format_number(v) for v in row] for row in fit["bounds"]],
                "norm": format_number(fit["norm"]),
            }
        return out

    def conditions(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        n = len(fields["state_bounds"])
        control = (CONTROL,) if fields.get("kappa") is not None else ()
        return (DISTURBANCE, *control, *(f"{STATE_PREFIX}{i}" for i in range(n)))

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
        out = {"W_BW_GAIN": upper_float(fields["beta"])}
        if fields.get("kappa") is not None:
            out["CONTROL_GAIN"] = upper_float(fields["kappa"])
        out["W_DIAGONAL_BOUNDS"] = tuple(upper_float(b) for b in fields["state_bounds"])
        return out

    def module_names(self, cert: Any) -> tuple[str, ...]:
        control = ("control_bound",) if _has_kappa(cert) else ()
        return (*control, "riemannian_bound", "state_tube_radii", "tube_radius")

    def module_source(self, cert: Any) -> list[str]:
        fit = cert.extensions[self.name].get("disturbance_fit")
        lines = self._tube_source() + (self._control_source() if _has_kappa(cert) else [])
        return lines + ([] if fit is None else _true_bw_source(fit, cert.nstates))

    def _tube_source(self) -> list[str]:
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
        ]

    def _control_source(self) -> list[str]:
        w = f"(1.0 + {FLOAT_WIDENING!r})"
        return [
            "",
            "",
            "def control_bound(w_max, d0=0.0):",
            '    """Certified |u - u_ref| <= 1/2 sqrt(CONTROL_GAIN) max(d0, sqrt(W_BW_GAIN) w_max / LAMBDA)."""',
            "    d = max(float(d0), np.sqrt(W_BW_GAIN) * float(w_max) / LAMBDA)",
            f"    return float({w} * 0.5 * np.sqrt(CONTROL_GAIN) * d)",
        ]

    def claim_lines(self, cert: Any) -> list[str]:
        fit = cert.extensions[self.name].get("disturbance_fit")
        extra = (
            []
            if fit is None
            else [
                "Bw is the TRUE (non-polynomial) disturbance matrix: the SOS proof used a fit",
                f"Bw_p of degree {fit['fit_degree']} with |Bw - Bw_p| <= e proved on the box and",
                f"gain {float(fit['beta_fit']):.6g}; W_BW_GAIN >= (sqrt(that) + ||e||_F / sqrt(ALPHA1))^2.",
            ]
        )
        if _has_kappa(cert):
            control = [
                "    [[W, Bw], [Bw', W_BW_GAIN I]] >= 0,  [[W, rho B], [rho B', CONTROL_GAIN I]] >= 0,",
            ]
            last = [
                "|x - x_ref| <= sqrt(ALPHA2) d, |x_i - x_ref,i| <= sqrt(W_DIAGONAL_BOUNDS[i]) d",
                "and |u - u_ref| <= 1/2 sqrt(CONTROL_GAIN) d.",
            ]
        else:
            control = ["    [[W, Bw], [Bw', W_BW_GAIN I]] >= 0,"]
            last = [
                "|x - x_ref| <= sqrt(ALPHA2) d and |x_i - x_ref,i| <= sqrt(W_DIAGONAL_BOUNDS[i]) d",
                "(no control bound: the form has no rho, so none is claimed).",
            ]
        return (
            extra
            + ["Extension tube, on the domain:", *control, "    W_ii <= W_DIAGONAL_BOUNDS[i];"]
            + [
                "so for |w| <= w_max, while x stays in the domain, with a continuous-time",
                "feedback that enforces dE/dt <= -2 LAMBDA E along the geodesic (the geodesic",
                "path integral, or min_norm at rate LAMBDA): d(t) <= riemannian_bound(t, d(0), w_max), i.e.",
                "d0 e^(-LAMBDA t) + sqrt(W_BW_GAIN) w_max / LAMBDA (1 - e^(-LAMBDA t)),",
            ]
            + last
        )


def _has_kappa(cert: Any) -> bool:
    """Whether the certificate claims a control bound (kappa)."""
    return cert.extensions["tube"].get("kappa") is not None


def _true_bw_source(fit: Mapping[str, Any], n: int) -> list[str]:
    """``Bw`` of the TRUE trees in numpy (it replaces the fit's)."""
    rows = [", ".join(f"z + {tree_source(t)}" for t in row) for row in fit["true_Bw"]]
    return [
        "",
        "",
        "def Bw(x):",
        f'    """TRUE disturbance matrix Bw(x) (sin, cos, exp by numpy), shape ({n}, p) or (N, {n}, p).',
        "",
        "    The SOS proof used a polynomial fit; W_BW_GAIN covers the difference.",
        '    """',
        "    x = _states(x)",
        "    z = np.zeros(x.shape[:-1])",
        "    return np.stack([",
        *[f"        np.stack([{row}], axis=-1)," for row in rows],
        "    ], axis=-2)",
        "",
        "",
        "# Bw is the true model's: no polynomial plan evaluates it.",
        '_PLANS.pop("Bw", None)',
    ]


register(Tube())
