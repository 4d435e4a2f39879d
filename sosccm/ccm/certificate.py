"""Write a solved CCM program as a certificate (``docs/certificate.md``).

Only data leaves this module: the system, the metric in user coordinates
and every Gram matrix, exactly as the solver produced them. Whether they
prove anything is for :mod:`sosccm.verify` to decide.
"""

from __future__ import annotations

import time
from fractions import Fraction

import numpy as np

from ..certificate.domains import Everywhere
from ..certificate.extensions import extension as certificate_extension
from ..certificate.forms import form as certificate_form
from ..certificate.model import Certificate, ExactPolynomial, GramData, SOSConstraintData
from ..poly import PolyMatrix, to_exact

__all__ = ["build_certificate", "first_proof_extensions"]


def _matrix(M: PolyMatrix, variables) -> tuple[tuple[ExactPolynomial, ...], ...]:
    return tuple(tuple(to_exact(e, variables) for e in row) for row in M.entries)


def _exact(monomials, values, n: int) -> ExactPolynomial:
    keep = [t for t, v in enumerate(values) if v != 0]
    return ExactPolynomial(
        tuple(tuple(int(e) for e in monomials[t]) for t in keep), tuple(values[t] for t in keep), n
    )


def _gram(gram) -> GramData:
    Q = np.asarray(gram.Q, dtype=float)
    return GramData(basis=np.asarray(gram.basis), gram=0.5 * (Q + Q.T))


def first_proof_extensions(ccm) -> list:
    """The extensions whose fields the first, form-only proof needs (``shapes_form``)."""
    return [ext for ext in ccm.extensions if ext.shapes_form]


def build_certificate(ccm, sol, result, with_extensions: bool = True) -> Certificate:
    """Assemble the certificate of a solved :class:`~sosccm.ccm.program.CCMProgram`.

    Without `with_extensions` it holds the form, the metric bounds and the
    extensions that shape the form's condition (``shapes_form``) only: a
    cheap first proof before the other extensions compute their fields.
    """
    system = ccm.system
    states = system.states
    n = len(states)
    schema = certificate_form(ccm.options.form)
    claims = _Claims(result, ccm.options.form)
    # The extensions' fields first: they may re-solve their own conditions.
    extensions = {}
    for ext in ccm.extensions if with_extensions else first_proof_extensions(ccm):
        start = time.perf_counter()
        extensions[ext.name] = ext.fields(ccm, sol)
        key = f"extension_{ext.name}"
        result.times[key] = result.times.get(key, 0.0) + time.perf_counter() - start
    claims.extensions = extensions  # an extension's margins may be its own fields
    imposed = {c for ext in ccm.extensions for c in ccm.extension_conditions[ext.name]}
    owners = {
        c: ext
        for ext in ccm.extensions
        if ext.name in extensions
        for c in ext.certificate_conditions(ccm)
    }
    items = [(name, c, sol) for name, c in ccm.constraints.items() if name not in imposed]
    items += [(name, *ext.certificate_data(ccm, name, sol)) for name, ext in owners.items()]
    constraints = []
    for name, c, csol in items:
        variables = tuple(c.certified.variables)
        # The main condition's congruence comes from the form (for B-perp,
        # exact rationals); the metric bounds use H^-1; an extension's
        # conditions, the extension's.
        # The form's condition: its margin plus what extensions add to it.
        margin = Certificate.margin(claims, name)
        if name == ccm.form.condition:
            T = ccm.form.certificate_congruence(ccm)
        elif name in owners:
            T = owners[name].congruence(ccm, name)
            margin = certificate_extension(owners[name].name).margin(name, claims)
        else:
            T, margin = np.diag(1.0 / ccm.halfwidth).tolist(), schema.margin(name, claims)
        constraints.append(
            SOSConstraintData(
                name=name,
                condition=name,
                margin=margin,
                congruence=tuple(map(tuple, T)),
                variables=variables,
                sos=_gram(csol.gram(c)),
                multipliers=tuple((i, _gram(g)) for i, g in csol.multiplier_grams(c)),
                equality_multipliers=tuple(
                    (j, to_exact(t.assign(csol.x), variables)) for j, t in c.equality_multipliers
                ),
            )
        )
    W = _matrix(result.W, states)
    rho = None if result.rho is None else to_exact(result.rho, states)
    exact = ccm.exact_metric(sol.x)
    if exact is not None:
        # The exact parametrisation holds only in rationals: ship those.
        basis, w, rho_coeffs = exact
        rows = [[None] * n for _ in range(n)]
        for p, (i, j) in enumerate(basis.pairs):
            rows[i][j] = rows[j][i] = _exact(basis.w_monomials, w[p], n)
        for i, j in ccm.w_zeros:  # metric.sparsity's structural zeros
            rows[i][j] = rows[j][i] = _exact(basis.w_monomials, [], n)
        W = tuple(map(tuple, rows))
        if rho_coeffs is not None:
            rho = _exact(basis.rho_monomials, rho_coeffs, n)
    return Certificate(
        name=system.name,
        states=states,
        inputs=system.inputs,
        # Fitted dynamics: the exact fits the remainder bounds are about.
        f=system.model.exact_fits()
        if system.model is not None
        else tuple(to_exact(fi, states) for fi in system.f),
        B=_matrix(system.B, states) if system.ninputs else tuple(() for _ in range(n)),
        Bw=None if system.Bw is None else _matrix(system.Bw, states),
        domain=system.domain if system.domain is not None else Everywhere(states),
        scaling_center=tuple(float(v) for v in ccm.center),
        scaling_halfwidth=tuple(float(v) for v in ccm.halfwidth),
        form=ccm.options.form,
        W=W,
        fields=ccm.form.fields(ccm, rho),
        extensions=extensions,
        lam=result.lam,
        eps=result.eps,
        alpha1=result.alpha1,
        alpha2=result.alpha2,
        constraints=tuple(constraints),
        solver=dict(result.solver),
    )


class _Claims:
    """The claimed numbers of a result, read exactly as the certificate will hold them."""

    def __init__(self, result, form: str) -> None:
        self.form = form
        self.extensions: dict = {}
        self.eps = Fraction(result.eps)
        self.alpha1 = Fraction(result.alpha1)
        self.alpha2 = None if result.alpha2 is None else Fraction(result.alpha2)
        self.extensions: dict = {}  # the extensions' fields, once computed
