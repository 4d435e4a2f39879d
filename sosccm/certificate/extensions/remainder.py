"""Extension ``remainder``: the claim holds for the true (non-polynomial) dynamics.

The certificate's ``system.f`` is a polynomial model ``p`` of the true drift
``f`` (sin, cos, exp of polynomials, pi) on the box domain. This extension
stores the true ``f`` as expression trees and claimed bounds

    |f_i - p_i| <= d_i,    |d(f_i - p_i)/dx_j| <= D_ij    on the box,

a number ``D_norm >= ||D_S||_F``, where ``D_S`` keeps the rows of ``D`` in
``S``, the rows in which the congruence T of the form's condition has a
non-zero entry (all rows for T = H^-1; the unactuated rows for B-perp with
``T = [I; 0]``), and bounds
``g_k`` on the metric's derivatives, each proved by two SOS conditions

    remainder_dW<k>_upper:  g_k I - dW/dx_k >= 0,
    remainder_dW<k>_lower:  g_k I + dW/dx_k >= 0      on the box,

so ``||dW/dx_k||_2 <= g_k``; ``W <= alpha2 I`` is the metric's own bound.
With ``C`` the contraction matrix ``-d_f W + A W + W A' (- rho B B') + 2
lambda W``, the true and the polynomial ones differ by

    ||C_f - C_p||_2 <= sum_k d_k g_k + 2 D_norm alpha2 =: m,

in the directions ``v = T y`` that the claim sees: ``|v' (sum_k e_k dW/dx_k) v|
<= sum_k d_k g_k |v|^2`` and, since ``v`` lies in the span of the
coordinate vectors of ``S``, ``v' (E W + W E') v = 2 (E' P_S v)' W v <= 2
||P_S E||_2 alpha2 |v|^2 <= 2 ||D_S||_F alpha2 |v|^2`` (``E = A - A_p``,
``|E| <= D`` entrywise). So the form's condition is claimed with margin
``eps + m``, and ``T' (-C_f - eps I) T >= T' (-C_p - (eps + m) I) T >= 0``:
the claim holds for the true model with margin eps. A state whose ``d_k``
is positive needs its ``g_k`` unless W does not depend on it (the verifier
checks ``dW/dx_k = 0`` exactly then).

**Rate shift** (optional field ``rate_shift`` = s > 0). The bound ``2
||E|| ||W||`` charges the whole of ``alpha2`` in every direction. Young's
inequality keeps W as a matrix instead: for any t > 0,
``(sqrt(t) W^1/2 - E W^1/2 / sqrt(t)) (...)' >= 0`` gives

    E W + W E' <= t W + (1/t) E W E' <= t W + (1/t) alpha2 E E',

and ``v' E E' v = |E' P_S v|^2 <= D_norm^2 |v|^2`` in the claim's
directions. With t = 2 s the term ``2 s W`` is a rate: the polynomial
condition is claimed at rate ``lambda + s`` (the verifier builds its matrix
with ``-2 (lambda + s) W``) with margin ``eps + sum_k d_k g_k + D_norm^2
alpha2 / (2 s)``; then ``T' (-C_f(lambda) - eps I) T >= T' (-C_p(lambda +
s) - (eps + m_s) I) T >= 0``. The certificate's lambda stays the rate proved
for the true model. For small ``D_norm`` this margin is far below ``2
D_norm alpha2`` (PVTOL: 0.58 -> 0.03 at s = 0.01) for a small price in rate.
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from typing import TYPE_CHECKING, Any

from sosccm.certificate.expression import ExpressionTree, trees_from_json
from sosccm.certificate.extensions.base import Extension, register
from sosccm.certificate.forms import form
from sosccm.certificate.jsonpath import as_list, number_list, number_matrix, only_keys, require
from sosccm.certificate.numbers import format_number, parse_number
from sosccm.errors import CertificateError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from sosccm.certificate.model import Certificate

__all__ = [
    "Remainder",
    "congruence_rows",
    "derivative_source",
    "gradient_condition",
    "rate_shift",
    "remainder_margin",
    "tree_source",
]

_KEYS = ("true_f", "fit_degree", "d", "D", "D_norm", "dW_bounds", "rate_shift")


def gradient_condition(k: int, side: str) -> str:
    """Name of the condition ``g_k I -+ dW/dx_k >= 0`` (side ``"upper"`` or ``"lower"``)."""
    return f"remainder_dW{k}_{side}"


def congruence_rows(T) -> tuple[int, ...]:
    """The rows in which the congruence T has a non-zero entry (the set S above)."""
    return tuple(i for i, row in enumerate(T) if any(v != 0 for v in row))


def rate_shift(fields: Mapping[str, Any]) -> Fraction:
    """The rate shift s of the polynomial condition (0: none; see the module docstring)."""
    return fields.get("rate_shift", Fraction(0))


def remainder_margin(fields: Mapping[str, Any], alpha2: Fraction) -> Fraction:
    """What the remainders add to the form's margin.

    ``sum_k d_k g_k + 2 D_norm alpha2`` without a rate shift, ``sum_k d_k g_k
    + D_norm^2 alpha2 / (2 s)`` with the rate shift ``s > 0``.
    """
    total = Fraction(0)
    for dk, gk in zip(fields["d"], fields["dW_bounds"], strict=True):
        if gk is not None:
            total += dk * gk
    s = rate_shift(fields)
    if s > 0:
        return total + fields["D_norm"] ** 2 * alpha2 / (2 * s)
    return total + 2 * fields["D_norm"] * alpha2


class Remainder(Extension):
    """The true model's trees, the remainder bounds and the derivative bounds of W."""

    name = "remainder"
    forms = ("rho", "bperp", "analysis")

    def read(self, data: Mapping[str, Any], cert_shape: tuple[int, int], where: str) -> dict:
        n, _ = cert_shape
        if not isinstance(data, Mapping):
            raise CertificateError(f"{where}: expected an object")
        only_keys(data, _KEYS, where)
        trees = trees_from_json(require(data, "true_f", where), n, f"{where}.true_f", n)
        degree = require(data, "fit_degree", where)
        if isinstance(degree, bool) or not isinstance(degree, int) or not 0 <= degree <= 100:
            raise CertificateError(f"{where}.fit_degree: expected an integer in 0..100")
        d = number_list(require(data, "d", where), f"{where}.d", n)
        D = number_matrix(require(data, "D", where), f"{where}.D", n, n)
        D_norm = parse_number(require(data, "D_norm", where), f"{where}.D_norm")
        raw = as_list(require(data, "dW_bounds", where), f"{where}.dW_bounds", n)
        bounds = tuple(
            None if v is None else parse_number(v, f"{where}.dW_bounds[{k}]")
            for k, v in enumerate(raw)
        )
        for name, values in (("d", d), ("D", [v for row in D for v in row])):
            if any(v < 0 for v in values):
                raise CertificateError(f"{where}.{name}: bounds must be >= 0")
        if D_norm < 0:
            raise CertificateError(f"{where}.D_norm: must be >= 0")
        shift = Fraction(0)
        if "rate_shift" in data:
            shift = parse_number(data["rate_shift"], f"{where}.rate_shift")
            if shift <= 0:
                raise CertificateError(f"{where}.rate_shift: must be > 0 (omit it for none)")
        return {
            "true_f": trees,
            "fit_degree": degree,
            "d": d,
            "D": tuple(tuple(r) for r in D),
            "D_norm": D_norm,
            "dW_bounds": bounds,
            "rate_shift": shift,
        }

    def write(self, fields: Mapping[str, Any]) -> dict[str, Any]:
        trees: tuple[ExpressionTree, ...] = tuple(fields["true_f"])
        shift = rate_shift(fields)
        extra = {"rate_shift": format_number(shift)} if shift > 0 else {}
        return {
            "true_f": [t.to_json() for t in trees],
            "fit_degree": int(fields["fit_degree"]),
            "d": [format_number(v) for v in fields["d"]],
            "D": [[format_number(v) for v in row] for row in fields["D"]],
            "D_norm": format_number(fields["D_norm"]),
            "dW_bounds": [None if v is None else format_number(v) for v in fields["dW_bounds"]],
            **extra,
        }

    def conditions(self, fields: Mapping[str, Any]) -> tuple[str, ...]:
        return tuple(
            gradient_condition(k, side)
            for k, g in enumerate(fields["dW_bounds"])
            if g is not None
            for side in ("upper", "lower")
        )

    def margin(self, condition: str, cert: Certificate) -> Fraction:
        for k, g in enumerate(cert.extensions[self.name]["dW_bounds"]):
            if g is not None and condition in (
                gradient_condition(k, "upper"),
                gradient_condition(k, "lower"),
            ):
                return -g
        raise CertificateError(f"extensions.{self.name}: no condition {condition!r}")

    def extra_margin(self, condition: str, cert: Certificate) -> Fraction:
        if condition != form(cert.form).condition or cert.alpha2 is None:
            return Fraction(0)
        return remainder_margin(cert.extensions[self.name], cert.alpha2)

    def module_constants(self, cert: Certificate) -> dict[str, Any]:
        fields = cert.extensions[self.name]
        return {
            "REMAINDER_D": [float(v) for v in fields["d"]],
            "REMAINDER_MARGIN": float(remainder_margin(fields, cert.alpha2 or Fraction(0))),
        }

    def module_source(self, cert: Certificate) -> list[str]:
        """``f`` and ``A`` of the TRUE model in numpy (they replace the fit's)."""
        trees = cert.extensions[self.name]["true_f"]
        n = cert.nstates
        drift = [tree_source(t) for t in trees]
        jac = [[derivative_source(t, j) or "0.0" for j in range(n)] for t in trees]
        lines = [
            "def f(x):",
            f'    """TRUE drift f(x) (sin, cos, exp evaluated by numpy), shape ({n},) or (N, {n}).',
            "",
            "    The SOS proof used a polynomial fit; extension remainder covers the",
            "    difference, so the certified claims hold for this f.",
            '    """',
            "    x = _states(x)",
            "    z = np.zeros(x.shape[:-1])",
            "    return np.stack([",
            *[f"        z + {e}," for e in drift],
            "    ], axis=-1)",
            "",
            "",
            "def A(x):",
            f'    """Jacobian of the TRUE drift, shape ({n}, {n}) or (N, {n}, {n})."""',
            "    x = _states(x)",
            "    z = np.zeros(x.shape[:-1])",
            "    return np.stack([",
            *[
                "        np.stack([" + ", ".join(f"z + {e}" for e in row) + "], axis=-1),"
                for row in jac
            ],
            "    ], axis=-2)",
            "",
            "",
            "# f and A are the true model's: no polynomial plan evaluates them.",
            '_PLANS.pop("f", None)',
            '_PLANS.pop("A", None)',
        ]
        return lines

    def claim_lines(self, cert: Certificate) -> list[str]:
        fields = cert.extensions[self.name]
        m = remainder_margin(fields, cert.alpha2 or Fraction(0))
        s = rate_shift(fields)
        lines = [
            "The claims hold for the TRUE dynamics f (sin/cos/exp, see f_true): the SOS",
            f"conditions use a polynomial fit p of degree {fields['fit_degree']} with",
            "|f - p| <= d and |df/dx - dp/dx| <= D proved on the box, and the form's",
        ]
        if s > 0:
            return [
                *lines,
                f"condition is proved for p at rate lambda + {float(s):.4g} with the extra margin",
                f"sum_k d_k g_k + ||D||^2 alpha2 / (2 s) = {float(m):.4g}.",
            ]
        return [
            *lines,
            f"condition carries the extra margin sum_k d_k g_k + 2 ||D|| alpha2 = {float(m):.4g}.",
        ]


def tree_source(tree: ExpressionTree) -> str:
    """Numpy source of a tree, in ``x[..., i]`` (for generated modules)."""
    op = tree.op
    if op == "const":
        return repr(float(tree.value))
    if op == "pi":
        return "np.pi"
    if op == "var":
        return f"x[..., {tree.index}]"
    if op in ("add", "mul"):
        joiner = " + " if op == "add" else " * "
        return "(" + joiner.join(tree_source(a) for a in tree.args) + ")"
    if op == "pow":
        return f"({tree_source(tree.args[0])} ** {tree.exponent})"
    return f"np.{op}({tree_source(tree.args[0])})"


def derivative_source(tree: ExpressionTree, j: int) -> str | None:
    """Numpy source of ``d tree / d x_j`` (None: identically zero by structure)."""
    op = tree.op
    if op in ("const", "pi"):
        return None
    if op == "var":
        return "1.0" if tree.index == j else None
    if op == "add":
        terms = [t for t in (derivative_source(a, j) for a in tree.args) if t is not None]
        return "(" + " + ".join(terms) + ")" if terms else None
    if op == "mul":
        terms = []
        for k, a in enumerate(tree.args):
            da = derivative_source(a, j)
            if da is not None:
                others = [tree_source(b) for i, b in enumerate(tree.args) if i != k]
                terms.append(" * ".join([da, *others]))
        return "(" + " + ".join(terms) + ")" if terms else None
    inner = tree.args[0]
    da = derivative_source(inner, j)
    if da is None:
        return None
    a = tree_source(inner)
    if op == "pow":
        e = tree.exponent
        return f"({e} * {a} ** {e - 1} * {da})" if e > 0 else None
    outer = {"sin": f"np.cos({a})", "cos": f"(-np.sin({a}))", "exp": f"np.exp({a})"}[op]
    return f"({outer} * {da})"


register(Remainder())
