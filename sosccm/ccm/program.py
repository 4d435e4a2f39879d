"""Build the SOS program of a CCM search in scaled coordinates.

The domain is mapped to the unit box, ``x = c + H z`` with ``H = diag(h)``.
In ``z`` the system is ``f_z = H^-1 f(c + H z)``, ``B_z = H^-1 B(c + H z)``,
and the decision metric is ``W_z = H^-1 W_x H^-1``; the user's metric is
recovered as ``W_x(x) = H W_z(H^-1 (x - c)) H``. Every condition
``P_x(x) - margin I >= 0`` of the certificate schema is imposed in the
congruent form ``T' (P_x - margin I) T`` (``T = H^-1``, or ``Bperp`` for the
B-perp form), which is what keeps the solver's data of order one.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..errors import ArgumentError
from ..poly import PolyMatrix, Polynomial, jacobian
from ..sos import SOSProgram
from ..sos.chordal import chordal_cliques, sparsity_graph
from ..sos.program import SOSConstraint, multiplier_support, quadratic_form
from ..sos.sets import GeneratorSet
from .exact_basis import (
    ExactRows,
    Layout,
    MetricBasis,
    fixpoint,
    rational_null_space,
    structural_rows,
    with_rho_corner,
)
from .extensions import synthesis_extension
from .forms import synthesis_form
from .objectives import objective_kind
from .options import CCMOptions
from .sparsity import zero_pairs
from .system import System

__all__ = ["CCMProgram"]

RHO_WEIGHT = 1e-6
FACIAL_TOL = 1e-6


class CCMProgram:
    """The SOS program of one CCM search, with the rate as a parameter.

    Parameters
    ----------
    system : System
    options : CCMOptions
        Resolved here for the system (see :meth:`CCMOptions.resolve`). A
        multiplier degree of "auto" is taken as 2; the search in
        :func:`~sosccm.ccm.synthesize` tries the degrees itself.
    restrict : dict of str to ndarray, optional
        Gram bases to intersect with (a facial reduction).

    Attributes
    ----------
    program : SOSProgram
    form : SynthesisForm
        The form's synthesis (:mod:`sosccm.ccm.forms`).
    objective : Objective
        (:mod:`sosccm.ccm.objectives`).
    center, halfwidth : ndarray, shape (n,)
        The scaling ``x = center + halfwidth * z``.
    W : PolyMatrix
        Decision metric ``W_z`` in scaled coordinates.
    rho : Polynomial or None
    congruence : ndarray
        The certificate's T of the main condition (user coordinates).
    constraints : dict of str to SOSConstraint
        The form's main condition, ``metric_lower`` and ``metric_upper``
        (when W is bounded).
    alpha1, alpha2 : float or Polynomial or None
        The metric bounds: fixed numbers or decision scalars (alpha2 None:
        unbounded).
    primary : (Polynomial, str) or None
        The optimised quantity and its sense, for :meth:`back_off`.
    """

    def __init__(
        self, system: System, options: CCMOptions, restrict: dict[str, np.ndarray] | None = None
    ):
        self.options = options = options.resolve(system)
        self.system, self.restrict = system, dict(restrict or {})
        self.form = synthesis_form(options.form)
        self.objective = objective_kind(options.objective)
        # Stage-2 extensions run after the proof, with the metric fixed (synthesize).
        self.extensions = [
            ext for ext in map(synthesis_extension, options.extensions) if ext.stage == 1
        ]
        self.extension_vars: dict[str, dict] = {}  # each extension's decision variables
        self._scale()
        self.program = SOSProgram(system.states)
        self.program.use_cone(options.cone)
        self.margin = options.eps  # of the form's condition; extensions may add to it
        # The form's polynomial condition is imposed at lam + rate_offset
        # (the remainder's rate shift); the certificate's lambda is lam.
        self.rate_offset = sum((ext.rate_shift(self) for ext in self.extensions), 0.0)
        self._decision_metric()
        self.constraints: dict[str, SOSConstraint] = {}
        self.backed_off = False
        self.primary: tuple[Polynomial, str] | None = None
        self._impose_conditions()
        self.objective.apply(self)

    # ------------------------------------------------------------------ steps
    def _scale(self) -> None:
        """Map the domain to the unit box: ``f_z``, ``A_z``, ``B_z`` and the generators."""
        system = self.system
        n, states = system.nstates, system.states
        if system.domain is not None:
            self.center, self.halfwidth = GeneratorSet.of(system.domain).scaling()
        else:
            self.center, self.halfwidth = np.zeros(n), np.ones(n)
        c, h = self.center, self.halfwidth
        sub = (states, np.diag(h), c)
        self.f = tuple(
            fi.substitute_affine(*sub).scale(1.0 / h[i]) for i, fi in enumerate(system.f)
        )
        self.A = jacobian(self.f, states)
        self.B = system.B
        if system.ninputs:
            rows = [
                [e.substitute_affine(*sub).scale(1.0 / h[i]) for e in row]
                for i, row in enumerate(system.B.entries)
            ]
            self.B = PolyMatrix(rows, states)
        self.domain = None
        self.multiplier_degree = None
        if system.domain is not None:
            generators = GeneratorSet.of(system.domain)
            self.domain = GeneratorSet(
                states,
                tuple(g.substitute_affine(*sub) for g in generators.inequalities),
                tuple(q.substitute_affine(*sub) for q in generators.equalities),
            )
            degree = self.options.multiplier_degree
            self.multiplier_degree = 2 if degree == "auto" else int(degree)
        self.I_h = PolyMatrix.from_numbers(np.diag(1.0 / h**2), states)

    def _decision_metric(self) -> None:
        """W and rho: free polynomials, or a span the exact analysis computed."""
        system, opts = self.system, self.options
        n, states = system.nstates, system.states
        actuated = system.actuated_states() if system.ninputs else ()
        self.depends_on = depends = tuple(opts.depends_on)
        # dW/dx B = 0 holds by construction when B is constant and W ignores
        # every actuated state; otherwise the form's condition along the
        # input directions (all of W, or Bperp' W Bperp for bperp) joins the
        # exact linear conditions.
        structural = not system.ninputs or (system.constant_B and not set(depends) & set(actuated))
        rho_on = tuple(opts.rho_depends_on) if self.form.has_rho else None
        self.congruence_user = self.form.user_congruence(system)
        self.bounded = self.domain is not None or opts.degree == 0 or not depends
        self._lam = opts.lam
        self.w_zeros = zero_pairs(opts.sparsity, states)
        layout = Layout.of(
            states, depends, opts.degree, rho_on, opts.rho_degree or 0, zeros=self.w_zeros
        )
        self.basis, self.bases, self.rate_fixed = self._exact_analysis(layout, structural)
        self.rho = None
        if self.basis is None:
            self.W = self.program.new_free_poly_matrix(
                depends, opts.degree, (n, n), symmetric=True, name="W", zeros=self.w_zeros
            )
            if rho_on is not None:
                self.rho = self.program.new_free_poly(rho_on, opts.rho_degree, name="rho")
            return
        if not self.basis.vectors:
            raise ArgumentError(
                f"no metric of degree {opts.degree} in {', '.join(depends) or 'no state'} "
                f"satisfies {self.form.invariance} and the exact cancellations its conditions "
                "force; try another degree"
            )
        # (W, rho) share the coefficients xi: blockdiag(W, rho) in z at c = N xi.
        # [scale hook] one sparse product, not one matrix per basis vector.
        generic = with_rho_corner(*self.to_scaled(*layout.symbolic()))
        span = self.program.new_matrix_in_image(generic, self.basis.matrix(), name="W_rho")
        self._basis_offset = self.program.variable_names[-1][1]
        self.W = span[:n, :n]
        if rho_on is not None:
            self.rho = span.entries[n, n]

    def _impose_conditions(self) -> None:
        """The metric bounds the objective asks for, the form's condition, the extensions'."""
        self.congruence, _ = self.form.congruence(self)
        self.alpha1 = self.objective.alpha1(self)
        self.alpha2 = self.objective.alpha2(self)
        # Extensions may add to the margin of the form's condition (before it is built).
        self.margin = self.options.eps
        for ext in self.extensions:
            self.margin = self.margin + ext.extra_margin(self)
        self.impose(self.form.matrix(self, self.W, self.rho), self.form.condition)
        self._rate_direction = self.form.rate_direction(self)
        self.impose(self.W - self.I_h * self.alpha1, "metric_lower")
        if self.alpha2 is not None:
            self.impose(self.I_h * self.alpha2 - self.W, "metric_upper")
        self.extension_conditions: dict[str, tuple[str, ...]] = {}
        for ext in self.extensions:
            before = set(self.constraints)
            ext.impose(self)
            self.extension_conditions[ext.name] = tuple(
                c for c in self.constraints if c not in before
            )

    def impose(self, G: PolyMatrix, name: str) -> SOSConstraint:
        """Constrain ``G`` PSD on the scaled domain (with multipliers), as condition `name`."""
        cliques = chordal_cliques(sparsity_graph(G)) if self.options.chordal else None
        if self.domain is None:
            c = self.program.add_sos_matrix(
                G, name=name, basis=self.bases.get(name), cliques=cliques
            )
        else:
            c = self.program.add_nonneg_on(
                G,
                self.domain,
                multiplier_degree=self.multiplier_degree,
                name=name,
                basis=self.bases.get(name),
                multiplier_bases=self._multiplier_bases(name),
                cliques=cliques,
            )
        self.constraints[name] = c
        return c

    def _multiplier_bases(self, name: str) -> dict[int, np.ndarray]:
        """[scale hook] Reduced multiplier bases of ``name`` from ``restrict``
        (keys ``name.s<i>``, see :func:`sosccm.sos.reduce.reduced_bases`)."""
        prefix = f"{name}.s"
        return {
            int(key[len(prefix) :]): basis
            for key, basis in self.restrict.items()
            if key.startswith(prefix) and key[len(prefix) :].isdigit()
        }

    def aux_names(self, k: int) -> tuple[str, ...]:
        """Names of the k auxiliary variables ``y`` of a matrix condition."""
        return self.program.aux_names(k)

    def to_scaled(
        self, W: PolyMatrix, rho: Polynomial | None
    ) -> tuple[PolyMatrix, Polynomial | None]:
        """``W_z = H^-1 W_x(c + H z) H^-1`` and ``rho_z = rho_x(c + H z)``."""
        states, h = self.system.states, self.halfwidth
        inv = (states, np.diag(h), self.center)
        D = PolyMatrix.from_numbers(np.diag(1.0 / h), states)
        Wz = D @ W.substitute_affine(*inv) @ D
        return Wz, None if rho is None else rho.substitute_affine(*inv)

    def condition_matrices(
        self, W: PolyMatrix, rho: Polynomial | None, alpha2=None
    ) -> dict[str, PolyMatrix]:
        """The matrices that must be PSD on the scaled domain, for given (W_z, rho_z).

        The form's main condition (``L' (-C) L - eps T' T`` for a contraction
        form), ``metric_lower``: ``W - alpha1 H^-2`` and, on bounded
        problems when ``alpha2`` is given, ``metric_upper``: ``alpha2 H^-2 - W``;
        and each extension's (:meth:`SynthesisExtension.analysis_matrices`).
        """
        out = {
            self.form.condition: self.form.matrix(self, W, rho),
            "metric_lower": W - self.I_h * self.options.alpha1,
        }
        if self.bounded and alpha2 is not None:
            out["metric_upper"] = self.I_h * alpha2 - W
        for ext in self.extensions:
            out.update(ext.analysis_matrices(self, W, rho))
        return out

    def _exact_analysis(self, layout: Layout, structural: bool):
        """Rows that must hold exactly, their null space and the Gram bases.

        Returns ``(MetricBasis or None, bases, rate_fixed)``: None when W and
        rho can stay free polynomials; ``rate_fixed`` when some row depends
        on lambda (then the program cannot be moved along lambda in place).
        """
        system = self.system
        Wx, rhox = layout.symbolic()
        # An extension whose claim needs dW/dx B = 0 on all of W gets it
        # (None: the full Killing rows), whatever the form needs.
        full = any(synthesis_extension(name).full_killing for name in self.options.extensions)
        killing = None if structural or full else self.form.killing_rows(system, layout)
        rows = structural_rows(system, Wx, rhox, self.congruence_user, structural, killing)
        if not self.form.exact_analysis:
            basis = MetricBasis(layout, rational_null_space(rows, layout.size)) if rows else None
            return basis, {}, False
        Wz, rhoz = self.to_scaled(Wx, rhox)
        conditions = {}
        for name, G in self.condition_matrices(Wz, rhoz, alpha2=1.0).items():
            aux = tuple(f"_y{a}" for a in range(G.shape[0]))
            form = quadratic_form(G, aux)
            extra = None
            if self.domain is not None:
                extra = multiplier_support(
                    G.degree,
                    self.domain,
                    self.multiplier_degree,
                    len(aux),
                    target=form,
                    bases=self._multiplier_bases(name),
                )
            conditions[name] = (form, len(aux), extra)
        rows, vectors, bases, added = fixpoint(
            conditions, rows, layout.size, self.restrict, self.exact_rows(layout)
        )
        basis = MetricBasis(layout, vectors) if rows else None
        return basis, bases, added or bool(self.restrict)

    def exact_rows(self, layout: Layout) -> dict[str, ExactRows] | None:
        """Exact rows of the form's condition for fitted dynamics (bperp, analysis).

        The fits' coefficients are binary floats times rationals such as
        981/100 and the halfwidths are not dyadic, so the float rows of the
        scaled condition are roundings of the rows the verifier's exact
        arithmetic sees; a stranded term must vanish for the exact ones.
        """
        model = self.system.model
        if model is None or self.form.name not in ("bperp", "analysis"):
            return None
        T = [[Fraction(v) for v in row] for row in self.form.certificate_congruence(self)]
        rate = Fraction(float(self._lam)) + Fraction(repr(float(self.rate_offset)))
        exact = ExactRows(layout, model.exact_fits(), T, rate, self.center, self.halfwidth)
        return {self.form.condition: exact}

    def mean_value(self, p: Polynomial) -> Polynomial:
        """Mean of ``p`` over the unit box in z (its value at 0 for a global
        problem), a linear functional of the decision variables."""
        if self.domain is None:
            weights = np.all(p.exponents == 0, axis=1).astype(float)
        else:
            e = p.exponents
            weights = np.prod(np.where(e % 2 == 0, 1.0 / (e + 1.0), 0.0), axis=1)
        row = (p.coeffs.T @ weights).reshape(1, -1)
        return Polynomial((), np.zeros((1, 0), dtype=np.int64), row)

    def regulariser(self) -> Polynomial | None:
        """``RHO_WEIGHT`` times the mean of rho.

        A larger rho only helps the LMI, so without a cost the multiplier of
        the controller is a free direction and interior-point iterates drift
        to gains of 1e5 to 1e7 that no sampled controller survives. The
        weight is tiny, and still it trades away a small margin: on ccm3 on
        its box with ``max_condition: 100`` the margin solves of slacks up to
        3e-3 end at a margin of about 0 (without the cost the 1e-5 one has
        a margin of 1e-5, at a mean rho of 5e5 against 6e3): near an optimum
        the gains a margin needs rise steeply (see :meth:`least_gains`).
        """
        if self.rho is None:
            return None
        return self.mean_value(self.rho).scale(RHO_WEIGHT)

    def facially_reduced(self, sol) -> dict[str, np.ndarray] | None:
        """Gram bases without the monomials a (near-)solution leaves at zero.

        Some problems have no strictly feasible Gram matrix at all: positivity
        forces whole rows to zero (a diagonal entry of the contraction matrix
        that must not grow along some direction, say). Interior-point methods
        then end with a margin of about 0 and no rigorous proof is possible.
        A monomial whose Gram diagonal is numerically zero is dropped; the
        terms only it could produce must then vanish, which the exact
        parametrisation of (W, rho) enforces when the program is rebuilt with
        ``restrict`` set to these bases. Returns None when nothing is to drop.
        """
        if sol.x is None:
            return None
        out, changed = {}, False
        for name, c in self.constraints.items():
            diag = np.diag(sol.gram(c).Q)
            keep = diag > FACIAL_TOL * max(float(diag.max(initial=0.0)), FACIAL_TOL)
            if not keep.any():
                # A Gram matrix left at zero whole cannot be rebuilt on an
                # empty basis (a constraint needs one); it stays as it is.
                continue
            out[name] = c.s0_basis[keep]
            changed |= not keep.all()
        return out if changed else None

    def back_off(self, value: float, slack: float) -> None:
        """Second phase of an optimising search (condition number, guaranteed cost).

        An optimum lies on the boundary of the feasible set, where Gram
        matrices are singular and no rigorous proof is possible. Keep the
        objective within ``slack`` (relative) of the optimal ``value`` and
        maximise the Gram margin instead, so that the certificate gets a
        strict margin. Calling it again moves the bound.
        """
        objective, sense = self.primary
        if sense == "minimize":
            bound = (
                Polynomial.constant(self.system.states, value * (1.0 + slack) + 1e-12) - objective
            )
        else:
            bound = objective - Polynomial.constant(
                self.system.states, value * (1.0 - slack) - 1e-12
            )
        if self.backed_off:
            self._back_off.certified = bound.in_variables(self._back_off.certified.variables)
            return
        self.backed_off = True
        self._back_off = self.program.add_sos(bound, name="objective_back_off")
        self.program.maximize_gram_margin(1.0, penalty=self.regulariser())

    def least_gains(self, value: float, slack: float) -> None:
        """Minimise the mean of rho with the objective within `slack` of its optimum `value`.

        An optimum is not unique in rho, and the gains it needs rise steeply
        toward it: on ccm3 on its box with ``max_condition: 100`` the least
        mean rho is 3,200 at the optimal condition number, 1,100 at +0.1%
        and 206 at +1%. This is the point of least gains at a chosen price,
        on the boundary; synthesis blends it with a proved candidate.
        """
        self.back_off(value, slack)
        self.program.minimize(self.mean_value(self.rho))

    @property
    def lam(self) -> float:
        """Current rate lambda of the contraction condition."""
        return self._lam

    def set_rate(self, lam: float) -> None:
        """Change lambda in place; the Gram bases and multipliers are reused.

        The contraction identity is affine in lambda, so only its certified
        polynomial moves: ``G(lam) = G(lam0) + (lam - lam0) * (-2 T' W T)``.
        """
        if self._rate_direction is None:
            raise ArgumentError(f"form {self.form.name!r} has no rate parameter")
        if self.rate_fixed:
            raise ArgumentError(
                "this program's exact cancellations depend on lambda; build a new one"
            )
        c = self.constraints[self.form.condition]
        c.certified = c.certified + self._rate_direction * (lam - self._lam)
        self._lam = lam

    # ------------------------------------------------------------------ results
    def exact_metric(self, x: np.ndarray):
        """Exact user-coordinate (W, rho) coefficients for the exact parametrisation.

        Returns ``(basis, W coefficients per upper entry, rho coefficients)``
        as Fractions, or None when W and rho are free polynomials (then the
        float metric is the certified one).
        """
        if self.basis is None:
            return None
        xi = x[self._basis_offset : self._basis_offset + len(self.basis.vectors)]
        w, rho = self.basis.split(self.basis.combine(xi))
        return self.basis, w, rho

    def metric_in_user_coordinates(self, x: np.ndarray) -> tuple[PolyMatrix, Polynomial | None]:
        """``W_x(x) = H W_z(H^-1 (x - c)) H`` and ``rho_x`` at a solution vector."""
        states = self.system.states
        h, c = self.halfwidth, self.center
        inv = (states, np.diag(1.0 / h), -c / h)
        rho = (
            None
            if self.rho is None
            else self.rho.assign(x).in_variables(states).substitute_affine(*inv)
        )
        if self.basis is not None:
            xi = x[self._basis_offset : self._basis_offset + len(self.basis.vectors)]
            coeffs = np.array([float(v) for v in self.basis.combine(xi)])
            return self.basis.assemble(coeffs)
        Wz = self.W.assign(x)
        entries = [
            [
                Wz.entries[i, j].substitute_affine(*inv).scale(h[i] * h[j])
                for j in range(len(states))
            ]
            for i in range(len(states))
        ]
        return PolyMatrix(entries, states), rho
