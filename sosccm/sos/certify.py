"""Certified answers for any SOS program: exact rounding and rigorous PSD proofs.

:func:`certify_solution` turns a float solution of an :class:`SOSProgram`
into a proof, with the kernel of :mod:`sosccm.exact` (the same one the CCM
verifier uses). The decision variables split in two:

* *local* ones belong to one SOS constraint: the Gram matrix of its
  ``s_0``, its multipliers' Gram matrices and its equality multipliers
  ``t_j``. The kernel may correct them freely;
* *global* ones are everything else: scalars, free polynomials, the Gram
  entries of :meth:`SOSProgram.new_sos_poly` blocks. They are fixed at
  exact rational values: the solver's floats, projected exactly (least
  Euclidean change) onto the program's equality constraints and, for an
  optimisation, onto ``objective = backed-off value``.

With the global values substituted, every SOS constraint is an identity
``p = sum_i g_i s_i + sum_j h_j t_j + s_0`` with exact ``p``, ``g_i``, ``h_j``.
Each is proved in two passes: :func:`~sosccm.exact.rounding.project_identity`
computes exact corrections of the local data that make it hold exactly
(Peyrl and Parrilo 2008), the corrected Gram matrices are rounded back to
floats, and :func:`~sosccm.exact.identity.prove_identity` proves the
rounded data (its rounding residual is projected again, exactly, and every
Gram matrix is proved PSD by ``lambda_min(Q + R) >= L - ||R||_F`` or exact
elimination). Every :meth:`SOSProgram.new_sos_poly` Gram matrix is proved
PSD the same way. Polynomial coefficients are the program's floats, read as
the exact binary numbers they are; a set's generators are its exact ones
(:mod:`sosccm.certificate.domains`: a bound 0.3 is 3/10), and the map to the
unit box is applied exactly (any invertible affine map gives a valid proof).

The back-off: at the optimum the Gram matrices are singular, so rounding
errors can make them indefinite. The objective is fixed at
``f - s max(1, |f|)`` (maximisation; ``+`` for minimisation) for relative
slacks ``s`` from small to large, and the first one whose proof succeeds is
kept. Moving the objective into the interior of the feasible set is what
gives the Gram matrices a margin to absorb the rounding.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ..errors import ArgumentError
from ..exact.gram import FloatGram, corrected_float
from ..exact.identity import IdentityResult, prove_identity
from ..exact.linalg import least_norm_solve
from ..exact.poly import Poly, add, add_into, extend, from_exact, substitute_scaled
from ..exact.psd import exact_psd, float_down, float_up, rational_lower_bound
from ..exact.rounding import project_identity
from ..poly import PolyMatrix, Polynomial
from .svec import triangle_indices

__all__ = ["DEFAULT_SLACKS", "ConstraintProof", "CertifiedResult", "certify_solution"]

DEFAULT_SLACKS = (0.0, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2)


@dataclass
class ConstraintProof:
    """The proof of one SOS constraint (or of one SOS polynomial's Gram matrix).

    Attributes
    ----------
    name : str
    proved : bool
    margin : float or None
        Rigorous lower bound on the smallest eigenvalue of the corrected
        Gram matrix of ``s_0`` (0.0 when proved by exact elimination).
    multiplier_margins : list of float or None
        The same for each corrected multiplier Gram matrix.
    method : str
        ``"cholesky"`` or ``"exact"`` (how ``s_0`` was proved).
    message : str
        How it was proved, or what broke.
    """

    name: str
    proved: bool
    margin: float | None = None
    multiplier_margins: list[float | None] = field(default_factory=list)
    method: str = ""
    message: str = ""


@dataclass
class CertifiedResult:
    """Outcome of :meth:`SOSSolution.certify`.

    Attributes
    ----------
    proved : bool
        Every SOS constraint and every SOS polynomial is proved, exactly,
        at the global decision values ``values`` (and the equality
        constraints hold exactly there).
    certified_value : float or None
        The objective at ``values``, rounded in the safe direction: down for
        a maximisation, up for a minimisation. For a maximisation it is a
        proved lower bound on the program's optimum (``max g`` s.t.
        ``p - g >= 0`` gives a proved lower bound on ``p``); for a
        minimisation a proved upper bound. None when not proved, for a
        feasibility problem and for the Gram-margin objective.
    certified_exact : Fraction or None
        The same value exactly.
    float_value : float or None
        The solver's objective value.
    sense : str or None
        ``"maximize"``, ``"minimize"`` or None (no certified objective).
    slack : float or None
        The relative back-off that was proved.
    constraints : list of ConstraintProof
        Per SOS constraint, then per SOS polynomial block, of the proved
        attempt (of the last one when nothing was proved).
    attempts : list of (float, str)
        ``(slack, outcome)`` per back-off tried.
    values : dict
        Decision variable index -> exact value, for the global variables.
    message : str
    seconds : float
    """

    proved: bool
    certified_value: float | None = None
    certified_exact: Fraction | None = None
    float_value: float | None = None
    sense: str | None = None
    slack: float | None = None
    constraints: list[ConstraintProof] = field(default_factory=list)
    attempts: list[tuple[float, str]] = field(default_factory=list)
    values: dict[int, Fraction] = field(default_factory=dict)
    message: str = ""
    seconds: float = 0.0


# ----------------------------------------------------------------------------- exact data


Affine = dict[int, Poly]  # column (0: constant, k >= 1: decision variable k - 1) -> Poly
AffineRow = tuple[dict[int, Fraction], Fraction]  # (a, a_0): sum_k a_k d_k + a_0


def _affine(poly: Polynomial, variables: Sequence[str]) -> Affine:
    """``poly`` as exact polynomials per decision column, over ``variables``."""
    poly = poly.in_variables(tuple(variables))
    rows, cols, vals = poly.triplets()
    exps = [tuple(e) for e in poly.exponents.tolist()]
    out: Affine = {}
    for r, c, v in zip(rows.tolist(), cols.tolist(), vals.tolist(), strict=True):
        add_into(out.setdefault(c, {}), {exps[r]: Fraction(v)})
    return out


def _row(affine: Affine, m: tuple[int, ...]) -> AffineRow:
    """The coefficient of monomial ``m`` as an affine function of the decision variables."""
    coefs = {k - 1: p[m] for k, p in affine.items() if k and m in p}
    return coefs, affine.get(0, {}).get(m, Fraction(0))


def _rows_of(poly: Polynomial) -> list[AffineRow]:
    """One affine row per monomial of a polynomial affine in the decision variables."""
    affine = _affine(poly, poly.variables)
    return [_row(affine, m) for m in sorted({m for p in affine.values() for m in p})]


def _at(affine: Affine, values: Sequence[Fraction]) -> Poly:
    """An affine polynomial at exact decision values."""
    out: Poly = {}
    for c, p in affine.items():
        add_into(out, p, 1 if c == 0 else values[c - 1])
    return out


def _exact_poly(poly: Polynomial, variables: Sequence[str], values: Sequence[Fraction]) -> Poly:
    """``poly`` at exact decision values, over ``variables`` (a superset of its own)."""
    return _at(_affine(poly, variables), values)


def _quadratic_form(entries: list[list[Poly]]) -> Poly:
    """``y' G y`` over ``(x, y)``, with ``len(entries)`` new variables ``y``."""
    q = len(entries)
    out: Poly = {}
    for a in range(q):
        for b in range(q):
            ey = tuple(int(a == k) + int(b == k) for k in range(q))
            add_into(out, {e + ey: c for e, c in entries[a][b].items()})
    return out


def _scaling(domain, indeterminates: tuple[str, ...]) -> tuple[list[Fraction], list[Fraction]]:
    center = [Fraction(0)] * len(indeterminates)
    halfwidth = [Fraction(1)] * len(indeterminates)
    c, h = domain.scaling()
    for i, v in enumerate(domain.variables):
        k = indeterminates.index(v)
        center[k], halfwidth[k] = Fraction(float(c[i])), Fraction(float(h[i]))
    return center, halfwidth


def _generators(domain, indeterminates: tuple[str, ...]) -> tuple[list[Poly], list[Poly]]:
    """The set's inequalities and equalities, exact, in the program's variables.

    From the exact domain the program's float generators were rounded from
    when it is known, else the float generators themselves, read exactly.
    """
    source = domain.source
    if source is None:
        return (
            [_exact_poly(p, indeterminates, ()) for p in domain.inequalities],
            [_exact_poly(p, indeterminates, ()) for p in domain.equalities],
        )
    cols = [indeterminates.index(v) for v in source.variables]

    def embed(p) -> Poly:
        out: Poly = {}
        for e, c in from_exact(p).items():
            full = [0] * len(indeterminates)
            for k, d in zip(cols, e, strict=True):
                full[k] = d
            out[tuple(full)] = c
        return out

    return [embed(g) for g in source.inequalities()], [embed(h) for h in source.equalities()]


def _embed(basis: np.ndarray, variables: Sequence[str], full: Sequence[str]) -> np.ndarray:
    out = np.zeros((basis.shape[0], len(full)), dtype=np.int64)
    for j, v in enumerate(variables):
        out[:, list(full).index(v)] = basis[:, j]
    return out


# ----------------------------------------------------------------------------- identities


def _products(basis: np.ndarray) -> set[tuple[int, ...]]:
    i, j = np.triu_indices(basis.shape[0])
    return {tuple(r) for r in (basis[i] + basis[j]).tolist()}


class _Identity:
    """One SOS constraint as exact data, built once.

    The target (the expression, mapped exactly to the unit box, in quadratic
    form ``y' G y`` for a matrix) is kept affine in the decision variables;
    only global ones occur in it. ``fixed_rows`` are its coefficients on the
    monomials no local datum reaches (no product of ``s_0``'s basis, no
    multiplier term, no equality term): they must vanish, and only the global
    values can make them.
    """

    def __init__(self, c, program):
        ind = program.indeterminates
        self.constraint = c
        self.names = ind + tuple(c.aux_variables)
        expr = c.expression
        rows = expr.entries.tolist() if isinstance(expr, PolyMatrix) else [[expr]]
        entries = [[_affine(e, ind) for e in row] for row in rows]
        self.gens: list[Poly] = []
        self.hs: list[Poly] = []
        if c.domain is not None:
            center, halfwidth = _scaling(c.domain, ind)
            entries = [
                [{k: substitute_scaled(p, center, halfwidth) for k, p in e.items()} for e in row]
                for row in entries
            ]
            ineq, eq = _generators(c.domain, ind)
            naux = len(c.aux_variables)
            self.gens = [extend(substitute_scaled(g, center, halfwidth), naux) for g in ineq]
            self.hs = [extend(substitute_scaled(h, center, halfwidth), naux) for h in eq]
        if c.aux_variables:
            cols = {k for row in entries for e in row for k in e}
            self.target = {
                k: _quadratic_form([[e.get(k, {}) for e in row] for row in entries]) for k in cols
            }
        else:
            self.target = entries[0][0]
        self.sos_basis = _embed(c.s0_basis, c.gram.variables, self.names)
        self.mult_bases = [_embed(b.basis, b.variables, self.names) for _, b in c.multipliers]
        self.fixed_rows = self._fixed_rows()

    def _fixed_rows(self) -> list[AffineRow]:
        reached = _products(self.sos_basis)
        degs = [sum(m) for m in reached]
        for (i, _), basis in zip(self.constraint.multipliers, self.mult_bases, strict=True):
            prods = _products(basis)
            for e in self.gens[i]:
                reached |= {tuple(a + b for a, b in zip(m, e, strict=True)) for m in prods}
        monomials = {m for p in self.target.values() for m in p}
        maxdeg = max([sum(m) for m in reached | monomials] + degs, default=0)
        hs = [self.hs[j] for j, _ in self.constraint.equality_multipliers]
        return [
            _row(self.target, m)
            for m in sorted(monomials - reached)
            if not any(self._equality_reaches(m, h, maxdeg) for h in hs)
        ]

    @staticmethod
    def _equality_reaches(m, h: Poly, maxdeg: int) -> bool:
        # The kernel may add any monomial nu to t_j with deg(nu) + deg(h) <= maxdeg.
        dh = max((sum(e) for e in h), default=0)
        return any(
            min(a - b for a, b in zip(m, e, strict=True)) >= 0 and sum(m) - sum(e) + dh <= maxdeg
            for e in h
        )

    def data(self, values: Sequence[Fraction], x: np.ndarray):
        """Exact target, ``s_0`` Gram, multipliers and equality terms at a point."""
        c = self.constraint
        sos = FloatGram(self.sos_basis, c.s0_value(x).Q)
        mults = [
            (self.gens[i], FloatGram(basis, b.value(x).Q))
            for (i, b), basis in zip(c.multipliers, self.mult_bases, strict=True)
        ]
        eqs = [(self.hs[j], _exact_poly(t, self.names, values)) for j, t in c.equality_multipliers]
        return _at(self.target, values), sos, mults, eqs


# ----------------------------------------------------------------------------- layout


class _Layout:
    """Local and global decision variables, and the exact rows on the global ones."""

    def __init__(self, program, identities: Sequence[_Identity]):
        self.program = program
        local = np.zeros(program.nvars, dtype=bool)
        for c in program.constraints:
            for blk in c.s0_blocks + [b for _, b in c.multipliers]:
                local[blk.offset : blk.offset + blk.nvars] = True
            for _, t in c.equality_multipliers:
                local[t.decision_variables()] = True
        self.local = local
        self.rows = [row for e in program.equalities for p in e.polynomials for row in _rows_of(p)]
        if any(local[k] for coefs, _ in self.rows for k in coefs):
            raise ArgumentError(
                "certify: an equality constraint uses the Gram matrix or multiplier of an"
                " SOS constraint; only global decision variables are supported there"
            )
        self.rows += [row for ident in identities for row in ident.fixed_rows]
        self.objective: AffineRow | None = None
        if program.objective is not None and program.gram_margin_cap is None:
            coefs: dict[int, Fraction] = {}
            const = Fraction(0)
            for row_coefs, row_const in _rows_of(program.objective):
                const += row_const
                for k, v in row_coefs.items():
                    coefs[k] = coefs.get(k, Fraction(0)) + v
            if any(local[k] for k in coefs):
                raise ArgumentError(
                    "certify: the objective uses the Gram matrix or multiplier of an SOS"
                    " constraint; only global decision variables are supported"
                )
            self.objective = (coefs, const)

    def value(self, row: AffineRow, values: Sequence[Fraction]) -> Fraction:
        coefs, const = row
        return const + sum((a * values[k] for k, a in coefs.items()), Fraction(0))

    def project(
        self, values: list[Fraction], extra: Sequence[tuple[AffineRow, Fraction]] = ()
    ) -> list[Fraction] | None:
        """The least Euclidean change of the global values that satisfies every
        fixed row exactly (and ``row = target`` for each extra row); None if no
        global values do."""
        rows = [(row, Fraction(0)) for row in self.rows] + list(extra)
        rhs = {i: target - self.value(row, values) for i, (row, target) in enumerate(rows)}
        rhs = {i: v for i, v in rhs.items() if v}
        if not rhs:
            return values
        columns: dict[int, dict[int, Fraction]] = {}
        for i, ((coefs, _), _) in enumerate(rows):
            for k, a in coefs.items():
                if a:
                    columns.setdefault(k, {})[i] = a
        keys = sorted(columns)
        sol = least_norm_solve([columns[k] for k in keys], [Fraction(1)] * len(keys), rhs)
        if sol.values is None:
            return None
        out = list(values)
        for k, dv in zip(keys, sol.values, strict=True):
            out[k] += dv
        return out


# ----------------------------------------------------------------------------- proofs


def _prove_constraint(ident: _Identity, values, x, exact_limit: int) -> ConstraintProof:
    target, sos, mults, eqs = ident.data(values, x)
    names = ident.names
    proj = project_identity(target, sos, mults, eqs, names, exact_limit)
    if proj.exact:
        # The projected point, rounded to floats; its own rounding residual is
        # projected again by the proof.
        sos = FloatGram(sos.basis, corrected_float(sos.gram, proj.expansion, proj.sos))
        mults = [
            (g, FloatGram(m.basis, corrected_float(m.gram, exp, corr, d)))
            for (g, m), exp, corr, d in zip(
                mults, proj.expansions, proj.multipliers, proj.shifts, strict=True
            )
        ]
        eqs = [(h, add(t, dt)) for (h, t), dt in zip(eqs, proj.equalities, strict=True)]
    res: IdentityResult = prove_identity(target, sos, mults, eqs, names, exact_limit)
    return ConstraintProof(
        ident.constraint.name,
        res.proved,
        res.min_eigenvalue,
        res.multiplier_margins,
        res.method,
        res.message,
    )


def _prove_sos_block(name: str, block, values: Sequence[Fraction], exact_limit: int):
    """The Gram matrix of a ``new_sos_poly`` at exact values, proved PSD."""
    s = block.size
    M = [[Fraction(0)] * s for _ in range(s)]
    rows, cols = triangle_indices(s)
    exact = values[block.offset : block.offset + block.nvars]
    for a, b, v in zip(rows.tolist(), cols.tolist(), exact, strict=True):
        M[a][b] = M[b][a] = v
    bound = rational_lower_bound(M)
    if bound is not None and bound >= 0:
        margin = float_down(bound)
        return ConstraintProof(name, True, margin, [], "cholesky", f"Gram >= {margin:.3g} I")
    if s <= exact_limit and exact_psd(M):
        return ConstraintProof(name, True, 0.0, [], "exact", "Gram PSD (exact elimination)")
    lb = "none" if bound is None else f"{float_down(bound):.3g}"
    return ConstraintProof(name, False, None, [], "", f"Gram not proved PSD: bound {lb}")


def _attempt(program, identities, values, x, exact_limit: int) -> list[ConstraintProof]:
    proofs = [_prove_constraint(ident, values, x, exact_limit) for ident in identities]
    proofs += [
        _prove_sos_block(f"sos_poly{i}", blk, values, exact_limit)
        for i, blk in enumerate(program.free_blocks)
    ]
    return proofs


# ----------------------------------------------------------------------------- driver


def _recentred(program, goal: Fraction | None, solver: str, options) -> np.ndarray | None:
    """Re-solve a copy with the objective fixed at `goal`, maximising the Gram margin."""
    prog = copy.deepcopy(program)
    if goal is not None:
        prog.add_equal(prog.objective, float(goal), name="certify.objective")
    prog.maximize_gram_margin()
    sol = prog.solve(solver, **options)
    return None if sol.x is None else sol.x[: program.nvars]


def certify_solution(
    solution,
    *,
    slacks: Sequence[float] = DEFAULT_SLACKS,
    exact_limit: int = 60,
    recentre: bool = True,
    solver: str = "clarabel",
    **options,
) -> CertifiedResult:
    """Prove a solved SOS program exactly and certify its objective value.

    Parameters
    ----------
    solution : SOSSolution
        A solution with primal values (any status that has them, e.g.
        ``optimal_inaccurate``).
    slacks : sequence of float, default :data:`DEFAULT_SLACKS`
        Relative back-offs of the objective (relative to ``max(1, |f|)``),
        tried in order; the first one proved is kept (without an objective
        only the solution itself and one re-centred point are tried).
    exact_limit : int, default 60
        Largest Gram block handed to exact elimination.
    recentre : bool, default True
        When the solution itself does not prove at a slack, re-solve a copy
        of the program with the objective fixed at the backed-off value and
        the Gram margin maximised (:meth:`SOSProgram.maximize_gram_margin`),
        and prove that point.
    solver : str, default "clarabel"
        Solver of the re-centring solves, with ``**options`` passed to
        :meth:`SOSProgram.solve`.

    Returns
    -------
    CertifiedResult
        See the module docstring for what is proved and how.
    """
    start = time.perf_counter()
    program, x = solution.program, solution.x
    result = CertifiedResult(proved=False, float_value=solution.value)
    if not slacks or any(not s >= 0 for s in slacks):
        raise ArgumentError("certify: slacks must be a non-empty sequence of numbers >= 0")
    if x is None:
        result.message = f"no solution to certify: status {solution.status}"
        result.seconds = time.perf_counter() - start
        return result
    identities = [_Identity(c, program) for c in program.constraints]
    layout = _Layout(program, identities)
    base = layout.project(_rounded(x, program.nvars))
    if base is None:
        result.message = (
            "the exact linear conditions on the global variables (equality constraints and"
            " identity coefficients no Gram matrix reaches) have no solution"
        )
        result.seconds = time.perf_counter() - start
        return result
    if layout.objective is not None:
        result.sense = program.sense
    for slack, goal in _goals(layout, program, base, slacks):
        points = [("solution", x)]
        if recentre and (goal is None or slack > 0):
            points.append(("re-centred", None))
        for label, point in points:
            if point is None:
                point = _recentred(program, goal, solver, options)
                if point is None:
                    result.attempts.append((slack, f"{label}: the re-centring solve failed"))
                    continue
            extra = [] if goal is None else [(layout.objective, goal)]
            start_values = base if label == "solution" else _rounded(point, program.nvars)
            values = layout.project(start_values, extra)
            if values is None:
                result.attempts.append((slack, "the exact linear conditions fix the objective"))
                continue
            proofs = _attempt(program, identities, values, point, exact_limit)
            result.constraints = proofs
            failed = next((p for p in proofs if not p.proved), None)
            if failed is not None:
                result.attempts.append((slack, f"{label}: {failed.name}: {failed.message}"))
                continue
            result.attempts.append((slack, f"{label}: proved"))
            _accept(result, layout, program, values, slack)
            result.message = _summary(result)
            result.seconds = time.perf_counter() - start
            return result
    result.message = _summary(result)
    result.seconds = time.perf_counter() - start
    return result


def _rounded(x: np.ndarray, n: int) -> list[Fraction]:
    return [Fraction(float(v)) for v in x[:n]]


def _goals(layout: _Layout, program, base: list[Fraction], slacks: Sequence[float]):
    """``(slack, objective goal)`` pairs; one ``(0, None)`` without an objective."""
    if layout.objective is None:
        return [(0.0, None)]
    f0 = layout.value(layout.objective, base)
    sign = -1 if program.sense == "maximize" else 1
    scale = max(Fraction(1), abs(f0))
    return [(float(s), f0 + sign * Fraction(float(s)) * scale) for s in slacks]


def _accept(result: CertifiedResult, layout: _Layout, program, values, slack: float) -> None:
    result.proved, result.slack = True, slack
    result.values = {k: v for k, v in enumerate(values) if not layout.local[k]}
    if layout.objective is not None:
        value = layout.value(layout.objective, values)
        result.certified_exact = value
        down = program.sense == "maximize"
        result.certified_value = float_down(value) if down else float_up(value)


def _summary(result: CertifiedResult) -> str:
    if not result.proved:
        last = result.attempts[-1][1] if result.attempts else "nothing attempted"
        return f"not proved ({len(result.attempts)} attempts; last: {last})"
    if result.certified_value is None:
        return "every constraint proved exactly"
    bound = "lower" if result.sense == "maximize" else "upper"
    return (
        f"certified {result.certified_value:.10g} (a proved {bound} bound on the optimum;"
        f" solver {result.float_value:.10g}, back-off {result.slack:g})"
    )
