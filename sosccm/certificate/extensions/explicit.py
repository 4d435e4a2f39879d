"""Extension ``explicit``: a proved explicit feedback law ``u = u_ref + k(x) - k(x_ref)``.

The seed paper's two-stage computation (Sec. "Two-stage Computation of
Explicit Feedback"). Stage 1 is the certificate's own metric ``W(x)``; stage 2
fixes it and finds polynomials ``k(x)`` (one per input) with ``K = dk/dx``
such that, for the closed loop ``x' = F(x) = f(x) + B k(x)`` with constant
``B``,

    -d_F W + (A + B K) W + W (A + B K)' + 2 lambda_k W <= -eps_k I

on the domain, ``d_F W = sum_i F_i dW/dx_i`` and ``A = df/dx``. This is the
contraction condition of the closed loop's differential dynamics
``d(dx)/dt = (A + B K) dx``: with ``M = W^-1`` it gives ``dV/dt <= -2
lambda_k V`` for ``V = dx' M dx``. Because ``K`` is the Jacobian of ``k``, the
seed's Poincare (curl-free) condition holds by construction: the differential
feedback ``delta_u = K delta_x`` integrates to ``u = u_ref + k(x) - k(x_ref)``
exactly, with no geodesic and no online optimisation.

Fields (``extensions.explicit``): ``k`` (m polynomials in the states),
``lambda`` (``lambda_k > 0``), ``eps`` (``eps_k > 0``) and ``equilibrium``
(null, or a point ``x_eq`` with ``f(x_eq) + B k(x_eq) = 0`` exactly). The
condition is ``explicit_contraction`` (n rows, margin ``eps_k``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from sosccm.certificate.extensions.base import Extension, register
from sosccm.certificate.jsonpath import as_list, join, number_list, only_keys, require
from sosccm.certificate.numbers import format_number, parse_number
from sosccm.certificate.polynomial import ExactPolynomial
from sosccm.errors import CertificateError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from sosccm.certificate.model import Certificate

__all__ = ["ExplicitFeedback", "CONDITION"]

CONDITION = "explicit_contraction"
_KEYS = ("k", "lambda", "eps", "equilibrium")


class ExplicitFeedback(Extension):
    """The certificate side of extension ``explicit`` (see the module docstring)."""

    name = "explicit"
    forms = ("rho", "bperp")

    def read(self, data: Mapping[str, Any], cert_shape: tuple[int, int], where: str) -> dict:
        n, m = cert_shape
        if not isinstance(data, Mapping):
            raise CertificateError(f"{where}: expected an object")
        only_keys(data, _KEYS, where)
        if m == 0:
            raise CertificateError(f"{where}: an explicit feedback law needs inputs")
        wk = join(where, "k")
        k = tuple(
            ExactPolynomial.from_json(p, n, join(wk, i))
            for i, p in enumerate(as_list(require(data, "k", where), wk, m))
        )
        lam = parse_number(require(data, "lambda", where), join(where, "lambda"))
        eps = parse_number(require(data, "eps", where), join(where, "eps"))
        if lam <= 0:
            raise CertificateError(f"{where}.lambda: must be > 0, found {lam}")
        if eps <= 0:
            raise CertificateError(f"{where}.eps: must be > 0, found {eps}")
        eq = data.get("equilibrium")
        point = None if eq is None else number_list(eq, join(where, "equilibrium"), n)
        return {"k": k, "lambda": lam, "eps": eps, "equilibrium": point}

    def write(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        eq = fields.get("equilibrium")
        return {
            "k": [p.to_json() for p in fields["k"]],
            "lambda": format_number(Fraction(fields["lambda"])),
            "eps": format_number(Fraction(fields["eps"])),
            "equilibrium": None if eq is None else [format_number(Fraction(v)) for v in eq],
        }

    def conditions(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        return (CONDITION,)

    def margin(self, condition: str, cert: Certificate) -> Fraction:
        if condition != CONDITION:
            return super().margin(condition, cert)
        return Fraction(cert.extensions[self.name]["eps"])

    def controller_modes(self, cert: Certificate) -> tuple[str, ...]:
        return ("explicit",)

    def module_constants(self, cert: Certificate) -> dict[str, Any]:
        fields = cert.extensions[self.name]
        eq = fields["equilibrium"]
        return {
            "EXPLICIT_LAMBDA": _float(fields["lambda"], "lambda"),
            "EXPLICIT_EPS": _float(fields["eps"], "eps"),
            "EXPLICIT_EQUILIBRIUM": None if eq is None else [_float(v, "equilibrium") for v in eq],
        }

    def module_names(self, cert: Certificate) -> tuple[str, ...]:
        return ("K", "explicit_input", "k", "k_difference")

    def module_source(self, cert: Certificate) -> list[str]:
        return explicit_source(cert.extensions[self.name]["k"], len(cert.states))

    def claim_lines(self, cert: Certificate) -> list[str]:
        lam = _float(cert.extensions[self.name]["lambda"], "lambda")
        return [
            "Explicit feedback (extension 'explicit', K = dk/dx, F = f + B k):",
            "    d_F W - (A + B K) W - W (A + B K)' - 2 EXPLICIT_LAMBDA W >= EXPLICIT_EPS I",
            f"so u = u_ref + k(x) - k(x_ref) contracts at rate {lam:g} (no geodesic needed).",
        ]


def _float(value: Any, what: str) -> float:
    out = float(Fraction(value))
    if not math.isfinite(out):
        raise CertificateError(f"extensions.explicit.{what}: does not fit in a float")
    return out


def _terms(p: ExactPolynomial) -> dict[tuple[int, ...], Fraction]:
    return {tuple(e): Fraction(c) for e, c in zip(p.exponents, p.coefficients, strict=True) if c}


def _derivative(terms: Mapping[tuple[int, ...], Fraction], j: int) -> dict:
    out: dict[tuple[int, ...], Fraction] = {}
    for e, c in terms.items():
        if e[j]:
            d = list(e)
            d[j] -= 1
            out[tuple(d)] = out.get(tuple(d), Fraction(0)) + c * e[j]
    return out


def _monomial_code(e: tuple[int, ...]) -> str:
    factors = [f"x{i}" for i, p in enumerate(e) for _ in range(p)]
    return "*".join(factors) if factors else "1.0"


def explicit_source(k: tuple[ExactPolynomial, ...], n: int) -> list[str]:
    """Source of the module's functions of the explicit law.

    ``k(x)`` and ``K(x)`` (batched); ``k_difference(x, x_ref)`` (one pair of
    float states, an array) and ``explicit_input(x, x_ref, u_ref)``, which is
    ``u_ref + (k(x) - k(x_ref))`` from sequences of floats as a tuple of
    floats (the runtime's explicit step: no array made or read).

    One monomial table holds every monomial of ``k`` and of its exact
    derivatives; ``k = mono @ C_k`` and ``K = mono @ C_K`` (coefficients
    rounded to the nearest floats after exact differentiation).
    """
    m = len(k)
    columns = [_terms(p) for p in k]
    jac = [_derivative(columns[i], j) for i in range(m) for j in range(n)]
    table = sorted({e for col in columns + jac for e in col}, key=lambda e: (sum(e), e))
    if not table:
        table = [(0,) * n]
    row = {e: r for r, e in enumerate(table)}

    def coef(cols: list[dict]) -> list[list[float]]:
        out = [[0.0] * len(cols) for _ in table]
        for c, col in enumerate(cols):
            for e, v in col.items():
                out[row[e]][c] = _float(v, "k")
        return out

    lines = [
        "# explicit feedback k(x): one monomial table for k and K = dk/dx.",
        "# fmt: off",
        f"_K_EXPONENTS = np.array({[list(e) for e in table]!r}, dtype=float)",
        f"_K_COEF = np.array({coef(columns)!r})",
        f"_KJ_COEF = np.array({coef(jac)!r})",
        "# fmt: on",
        "",
        "",
        "def _k_monomials_1(xs):",
        '    """Monomials of the explicit law at one state (a list of floats)."""',
    ]
    used = sorted({i for e in table for i, p in enumerate(e) if p})
    lines += [f"    x{i} = xs[{i}]" for i in used]
    lines.append("    return np.array((" + ", ".join(_monomial_code(e) for e in table) + ",))")
    lines += [
        "",
        "",
        "def _k_monomials_n(x):",
        '    """Monomials of the explicit law at a batch of states, shape (N, T)."""',
        "    if x.ndim != 2 or x.shape[1] != NSTATES:",
        '        expected = f"({NSTATES},) or (N, {NSTATES})"',
        '        raise ValueError(f"x has shape {x.shape}, expected {expected}")',
        "    return np.prod(x[:, None, :] ** _K_EXPONENTS[None, :, :], axis=2)",
        "",
        "",
        "def k(x):",
        f'    """Explicit feedback k(x), shape ({m},) or (N, {m})."""',
        "    x = np.asarray(x, dtype=float)",
        "    if x.shape == _SHAPE:",
        "        return _k_monomials_1(x.tolist()).dot(_K_COEF)",
        "    return _k_monomials_n(x).dot(_K_COEF)",
        "",
        "",
        "def K(x):",
        f'    """Its Jacobian K(x) = dk/dx, shape ({m}, {n}) or (N, {m}, {n})."""',
        "    x = np.asarray(x, dtype=float)",
        "    if x.shape == _SHAPE:",
        f"        return _k_monomials_1(x.tolist()).dot(_KJ_COEF).reshape({m}, {n})",
        f"    return _k_monomials_n(x).dot(_KJ_COEF).reshape(-1, {m}, {n})",
        "",
        "",
        "def k_difference(x, x_ref):",
        f'    """k(x) - k(x_ref) for one pair of float states of shape ({n},), shape ({m},)."""',
    ]
    x_names = ", ".join(f"x{i}" for i in range(n))
    r_names = ", ".join(f"r{i}" for i in range(n))
    differences = []
    for col in columns:
        body = [(e, v) for e, v in sorted(col.items()) if any(e)]
        at_x = " + ".join(f"{_float(v, 'k')!r}*{_monomial_code(e)}" for e, v in body) or "0.0"
        at_r = at_x
        for j in range(n):
            at_r = at_r.replace(f"x{j}", f"r{j}")
        differences.append(f"({at_x}) - ({at_r})")
    lines += [
        f"    {x_names}, = x.tolist()",
        f"    {r_names}, = x_ref.tolist()",
        "    return np.array((" + ", ".join(differences) + ",))",
        "",
        "",
        "def explicit_input(x, x_ref, u_ref):",
        '    """u_ref + (k(x) - k(x_ref)) as a tuple of floats, from sequences of floats.',
        "",
        "    The runtime's explicit step (x and x_ref of length NSTATES, u_ref of",
        "    length NINPUTS): straight-line float arithmetic, no array made or read.",
        '    """',
        f"    {x_names}, = x",
        f"    {r_names}, = x_ref",
        f"    {', '.join(f'u{i}' for i in range(m))}, = u_ref",
        "    return (" + ", ".join(f"u{i} + ({d})" for i, d in enumerate(differences)) + ",)",
    ]
    return lines


register(ExplicitFeedback())
