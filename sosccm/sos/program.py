"""SOSProgram: the user-facing model of a sum-of-squares program.

The program owns the decision variables (scalars, coefficients of free
polynomials and the entries of Gram matrices) and a list of constraints.
Every SOS constraint is reduced to two pieces that the compiler understands:
a positive semidefinite Gram block and a polynomial identity
``p - b' Q b = 0`` matched coefficient by coefficient. Multipliers for
semialgebraic sets (the S-procedure / Putinar's Positivstellensatz),

    p = s_0 + sum_i s_i g_i + sum_j t_j h_j,   s_i SOS, t_j free,

add further Gram blocks and free polynomials to the same identity.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import ArgumentError, DimensionError, PolynomialError
from ..poly import (
    PolyMatrix,
    Polynomial,
    as_polynomial,
    from_terms,
    monomials_up_to,
    polynomial_sum,
)
from .chordal import clique_rows
from .cones import SOLVER_CONES, check_cone
from .gram import GramBlock, GramMatrix
from .newton import gram_basis
from .sets import Domain, GeneratorSet

__all__ = [
    "SOSProgram",
    "SOSConstraint",
    "EqualityConstraint",
    "multiplier_support",
    "needed_generators",
    "quadratic_form",
    "scaled_generators",
]


@dataclass
class SOSConstraint:
    """A constraint ``expression`` is SOS (on ``domain``, if given).

    Attributes
    ----------
    name : str
    expression : Polynomial or PolyMatrix
        What the user asked to be nonnegative / positive semidefinite.
    certified : Polynomial
        The polynomial proved SOS: the (scaled) expression, in quadratic form
        ``y' G y`` for a matrix, minus the multiplier terms.
    gram : GramBlock
        Gram block of ``s_0`` (with cliques: of the first clique).
    aux_variables : tuple of str
        The auxiliary variables ``y`` of a matrix constraint (empty for a scalar).
    domain : Domain or None
    generators : list of Polynomial
        The domain's inequalities in scaled coordinates.
    multipliers : list of (int, GramBlock)
        ``(i, block)``: the SOS multiplier of generator ``i``.
    equality_generators : list of Polynomial
    equality_multipliers : list of (int, Polynomial)
    cliques : list of (ndarray of int, GramBlock)
        A chordal decomposition (:mod:`sosccm.sos.chordal`): ``s_0`` is the
        sum of these blocks, each over the rows ``r`` of ``union_basis``
        (``gram`` is the first); empty for one block over all of ``y``.
    union_basis : ndarray of int or None
        The basis the clique blocks are padded into.
    multiplier_cliques : dict of int to (ndarray of int, list of (ndarray of int, GramBlock))
        Generator ``i`` -> the basis of its multiplier and its clique blocks
        (each also in ``multipliers`` as ``(i, block)``: ``g_i s_i`` with
        ``s_i = sum_k s_ik``), for a multiplier split by ``cliques``.
    """

    name: str
    expression: Polynomial | PolyMatrix
    certified: Polynomial
    gram: GramBlock
    aux_variables: tuple[str, ...] = ()
    domain: Domain | None = None
    generators: list[Polynomial] = field(default_factory=list)
    multipliers: list[tuple[int, GramBlock]] = field(default_factory=list)
    equality_generators: list[Polynomial] = field(default_factory=list)
    equality_multipliers: list[tuple[int, Polynomial]] = field(default_factory=list)
    cliques: list[tuple[np.ndarray, GramBlock]] = field(default_factory=list)
    union_basis: np.ndarray | None = None
    multiplier_cliques: dict[int, tuple[np.ndarray, list[tuple[np.ndarray, GramBlock]]]] = field(
        default_factory=dict
    )

    @property
    def s0_blocks(self) -> list[GramBlock]:
        """The Gram blocks whose sum is ``s_0``: the clique blocks, or ``gram`` alone."""
        return [blk for _, blk in self.cliques] if self.cliques else [self.gram]

    @property
    def s0_basis(self) -> np.ndarray:
        """The basis of ``s_0`` as one Gram matrix (the union of the clique bases)."""
        return self.union_basis if self.cliques else self.gram.basis

    def s0_value(self, x: np.ndarray) -> GramMatrix:
        """``s_0`` at a solution as one Gram matrix: ``Q = sum_k E_k' Q_k E_k``.

        The clique blocks padded into place over :attr:`s0_basis`; PSD when
        every ``Q_k`` is, with ``lambda_min(Q) >= min_k lambda_min(Q_k)``
        since the cliques cover the basis.
        """
        if not self.cliques:
            return self.gram.value(x)
        s = self.union_basis.shape[0]
        Q = np.zeros((s, s))
        for rows, blk in self.cliques:
            Q[np.ix_(rows, rows)] += blk.value(x).Q
        return GramMatrix(self.gram.variables, self.union_basis, Q)


@dataclass
class EqualityConstraint:
    """Polynomial identities ``p == 0`` (every coefficient of every ``p``)."""

    name: str
    polynomials: list[Polynomial]


class SOSProgram:
    """A sum-of-squares program.

    Parameters
    ----------
    indeterminates : sequence of sympy.Symbol or str
        The variables ``x`` the polynomials are in.

    Examples
    --------
    >>> import sympy as sp
    >>> from sosccm import SOSProgram
    >>> x, = sp.symbols("x")
    >>> prog = SOSProgram(indeterminates=[x])
    >>> g = prog.new_scalar("g")
    >>> c = prog.add_sos(x**4 + x + 5 - g)
    >>> prog.maximize(g)
    >>> sol = prog.solve()
    >>> print(sol.status, round(sol[g], 3))
    optimal 4.528
    """

    def __init__(self, indeterminates: Sequence):
        names = tuple(str(v) for v in indeterminates)
        if len(set(names)) != len(names):
            raise ArgumentError(f"SOSProgram: repeated indeterminates in {names}")
        self.indeterminates = names
        self.nvars = 0
        self.variable_names: list[tuple[str, int, int]] = []
        self.free_blocks: list[GramBlock] = []
        self.constraints: list[SOSConstraint] = []
        self.equalities: list[EqualityConstraint] = []
        self.objective: Polynomial | None = None
        self.sense = "minimize"
        self.gram_margin_cap: float | None = None
        self.cone = "sos"

    # ------------------------------------------------------------------ variables
    def _allocate(self, count: int, name: str) -> int:
        start = self.nvars
        self.nvars += count
        self.variable_names.append((name, start, count))
        return start

    def _poly_in_basis(
        self, variables: tuple[str, ...], basis: np.ndarray, name: str
    ) -> Polynomial:
        start = self._allocate(basis.shape[0], name)
        k = np.arange(basis.shape[0])
        poly = from_terms(variables, basis, 1 + start + k, np.ones(k.shape[0]), 1 + self.nvars)
        return poly.in_variables(self._over(variables))

    def _over(self, variables: tuple[str, ...]) -> tuple[str, ...]:
        return self.indeterminates + tuple(v for v in variables if v not in self.indeterminates)

    def _check_variables(self, variables, where: str) -> tuple[str, ...]:
        names = tuple(str(v) for v in variables)
        unknown = [v for v in names if v not in self.indeterminates]
        if unknown:
            raise PolynomialError(
                f"{where}: {', '.join(unknown)} are not indeterminates of the program"
            )
        return names

    def new_scalar(self, name: str = "scalar") -> Polynomial:
        """A new real decision variable, as a constant polynomial."""
        zero = np.zeros((1, 0), dtype=np.int64)
        return self._poly_in_basis((), zero, name)

    def new_free_poly(
        self,
        variables: Sequence,
        degree: int,
        *,
        mindegree: int = 0,
        name: str = "poly",
    ) -> Polynomial:
        """A polynomial with free coefficients and every monomial of degree
        ``mindegree`` to ``degree`` in ``variables``."""
        names = self._check_variables(variables, name)
        if degree < mindegree or degree < 0:
            raise ArgumentError(
                f"{name}: degree {degree} is below mindegree {mindegree} or negative"
            )
        return self.new_poly_in_basis(
            names, monomials_up_to(len(names), degree, mindegree), name=name
        )

    def new_poly_in_basis(
        self, variables: Sequence, basis: np.ndarray, *, name: str = "poly"
    ) -> Polynomial:
        """A polynomial with free coefficients on the given monomials (exponent rows)."""
        names = self._check_variables(variables, name)
        basis = np.asarray(basis, dtype=np.int64)
        if basis.ndim != 2:  # (reshape(-1, 0) cannot size a basis in no variables)
            basis = basis.reshape(-1, len(names))
        return self._poly_in_basis(names, basis, name)

    def new_sos_poly(self, variables: Sequence, degree: int, *, name: str = "sos") -> Polynomial:
        """A polynomial constrained to be SOS: ``b' Q b``, Q PSD, ``deg b <= degree/2``."""
        names = self._check_variables(variables, name)
        basis = monomials_up_to(len(names), degree // 2)
        block = self._new_block(names, basis, name)
        self.free_blocks.append(block)
        return block.polynomial().in_variables(self._over(names))

    def new_free_poly_matrix(
        self,
        variables: Sequence,
        degree: int,
        shape: tuple[int, int],
        *,
        symmetric: bool = False,
        mindegree: int = 0,
        name: str = "matrix",
        zeros=(),
    ) -> PolyMatrix:
        """A matrix of free polynomials (symmetric: one polynomial per upper entry).

        ``zeros``: entries ``(i, j)`` fixed at zero (with ``(j, i)`` when symmetric).
        """
        rows, cols = shape
        if symmetric and rows != cols:
            raise DimensionError(f"{name}: a symmetric matrix must be square, got {shape}")
        fixed = {tuple(p) for p in zeros}
        if symmetric:
            fixed |= {(j, i) for i, j in fixed}
        entries = [[None] * cols for _ in range(rows)]
        for i in range(rows):
            for j in range(cols):
                if (i, j) in fixed:
                    continue
                if symmetric and j < i:
                    entries[i][j] = entries[j][i]
                else:
                    entries[i][j] = self.new_free_poly(
                        variables, degree, mindegree=mindegree, name=f"{name}[{i},{j}]"
                    )
        for i, j in fixed:
            entries[i][j] = Polynomial.zero(self.indeterminates, 1 + self.nvars)
        return PolyMatrix(entries, self.indeterminates)

    def new_matrix_in_span(
        self, matrices: Sequence[PolyMatrix], *, name: str = "span"
    ) -> PolyMatrix:
        """A matrix ``sum_k xi_k M_k`` with free scalars ``xi`` over numeric matrices.

        Used when the admissible matrices form a subspace known exactly (for
        example metrics satisfying a Killing condition), so that the
        constraint holds by construction instead of through equality rows.
        """
        if not matrices:
            raise ArgumentError(f"{name}: at least one matrix is needed")
        mats = [
            PolyMatrix(m, self.indeterminates) if not isinstance(m, PolyMatrix) else m
            for m in matrices
        ]
        shape = mats[0].shape
        if any(m.shape != shape for m in mats) or not all(m.is_numeric for m in mats):
            raise ArgumentError(f"{name}: matrices must be numeric and of one shape")
        start = self._allocate(len(mats), name)
        # One term bag over every entry of every matrix: entry (i, j) of M_k
        # contributes its coefficients to column 1 + start + k.
        exps, cols, vals, groups = [], [], [], []
        for k, m in enumerate(mats):
            for g, e in enumerate(m.entries.flat):
                e = e.in_variables(self.indeterminates)
                c = e.numeric_coefficients()
                exps.append(e.exponents)
                cols.append(np.full(c.shape[0], 1 + start + k))
                vals.append(c)
                groups.append(np.full(c.shape[0], g))
        merged = from_terms(
            self.indeterminates,
            np.vstack(exps),
            np.concatenate(cols),
            np.concatenate(vals),
            1 + self.nvars,
            groups=np.concatenate(groups),
            ngroups=shape[0] * shape[1],
        )
        entries = [merged[i * shape[1] : (i + 1) * shape[1]] for i in range(shape[0])]
        return PolyMatrix(entries, self.indeterminates)

    def new_matrix_in_image(self, generic: PolyMatrix, basis, *, name: str = "span") -> PolyMatrix:
        """The matrix ``M(N xi)`` with free ``xi``, for ``M`` linear in coordinates ``c``.

        ``generic`` is a matrix whose coefficient columns ``1..K`` belong to
        coordinates ``c`` (column 0, the constant part, must be zero) and
        ``basis`` is ``N`` (K x k): the result is the same matrix as
        :meth:`new_matrix_in_span` over the k matrices ``M(N e_j)``, built by
        one sparse product per entry instead of k polynomial matrices.
        """
        N = sp.csr_array(basis)
        if N.shape[1] == 0:
            raise ArgumentError(f"{name}: at least one matrix is needed")
        start = self._allocate(N.shape[1], name)
        rows = []
        for row in generic.entries:
            out = []
            for e in row:
                e = e.in_variables(self.indeterminates)
                if e.is_zero:  # (a structural zero keeps whatever columns it had)
                    out.append(Polynomial.zero(self.indeterminates, 1 + self.nvars))
                    continue
                C = sp.csr_array(e.coeffs)
                if C.shape[1] != 1 + N.shape[0] or C[:, [0]].count_nonzero():
                    raise ArgumentError(
                        f"{name}: entries must be linear in {N.shape[0]} coordinates"
                    )
                image = sp.coo_array(C[:, 1:] @ N)
                keep = image.data != 0
                out.append(
                    from_terms(
                        self.indeterminates,
                        e.exponents[image.row[keep]],
                        1 + start + image.col[keep],
                        image.data[keep],
                        1 + self.nvars,
                    )
                )
            rows.append(out)
        return PolyMatrix(rows, self.indeterminates)

    def _new_block(self, variables: tuple[str, ...], basis: np.ndarray, name: str) -> GramBlock:
        start = self._allocate(basis.shape[0] * (basis.shape[0] + 1) // 2, f"gram({name})")
        return GramBlock(variables, basis, start)

    # ------------------------------------------------------------------ constraints
    def _as_poly(self, expr, where: str) -> Polynomial:
        try:
            p = as_polynomial(expr, self.indeterminates)
        except PolynomialError as exc:
            raise PolynomialError(f"{where}: {exc}") from exc
        self._check_variables(p.variables, where)
        return p.in_variables(self.indeterminates)

    def _as_matrix(self, expr, where: str) -> PolyMatrix:
        try:
            G = expr if isinstance(expr, PolyMatrix) else PolyMatrix(expr, self.indeterminates)
        except PolynomialError as exc:
            raise PolynomialError(f"{where}: {exc}") from exc
        self._check_variables(G.variables, where)
        G = G.in_variables(self.indeterminates)
        r, c = G.shape
        if r != c or r == 0:
            raise DimensionError(
                f"{where}: matrix must be square and non-empty, got shape {G.shape}"
            )
        if not G.is_symmetric(atol=1e-12):
            raise PolynomialError(f"{where}: matrix is not symmetric")
        return G

    def _name(self, name: str | None, kind: str) -> str:
        return name if name is not None else f"{kind}{len(self.constraints) + len(self.equalities)}"

    def add_sos(self, expr, *, name: str | None = None, basis=None) -> SOSConstraint:
        """Constrain a polynomial to be a sum of squares.

        Parameters
        ----------
        expr : polynomial-like
            Polynomial (sympy expression, number or :class:`Polynomial`),
            affine in the decision variables.
        name : str, optional
            Used in messages and to look up the Gram matrix.
        basis : ndarray of int, shape (s, n), optional
            Gram basis (exponent rows over the indeterminates) to use instead
            of the Newton polytope one, for example after a facial reduction.

        Returns
        -------
        SOSConstraint
        """
        name = self._name(name, "sos")
        p = self._as_poly(expr, name)
        return self._add_certified(name, p, p, aux=(), basis=basis)

    def add_sos_matrix(
        self, G, *, name: str | None = None, basis=None, cliques=None
    ) -> SOSConstraint:
        """Constrain a symmetric polynomial matrix to be an SOS matrix.

        ``G(x)`` is SOS when ``y' G(x) y`` is SOS in ``(x, y)``; the Gram basis
        is built from ``y_a * m(x)`` per row, never the full product basis.

        Parameters
        ----------
        G : PolyMatrix or array_like
        name : str, optional
        basis : ndarray of int, shape (s, n + q), optional
            Exponent rows over ``(x, y)`` to use instead of the Newton
            polytope basis (for example after a facial reduction).
        cliques : sequence of sequence of int, optional
            A chordal decomposition: row sets covering ``G``'s rows (for
            example :func:`~sosccm.sos.chordal.chordal_cliques` of its
            sparsity graph). ``s_0`` is then a sum of one Gram block per
            clique, over the basis monomials ``y_a m(x)`` with ``a`` in it: a
            sufficient condition (see :mod:`sosccm.sos.chordal`).
        """
        name = self._name(name, "sos_matrix")
        G = self._as_matrix(G, name)
        aux = self.aux_names(G.shape[0])
        return self._add_certified(
            name, G, quadratic_form(G, aux), aux=aux, basis=basis, cliques=cliques
        )

    def add_nonneg_on(
        self,
        expr,
        domain: Domain,
        *,
        multiplier_degree: int | None = None,
        name: str | None = None,
        basis=None,
        multiplier_bases: dict[int, np.ndarray] | None = None,
        cliques=None,
    ) -> SOSConstraint:
        """Constrain ``expr >= 0`` (or ``expr`` PSD, for a matrix) on a set.

        Uses S-procedure (Putinar) multipliers: ``expr - sum_i s_i g_i -
        sum_j t_j h_j`` is SOS with ``s_i`` SOS and ``t_j`` free. For a matrix,
        the multipliers are SOS matrices, i.e. ``s_i = y' S_i(x) y``. The set
        is first mapped to the unit box (``x = center + halfwidth * z``),
        which is what keeps the solver's data of order one.

        Parameters
        ----------
        expr : polynomial-like or matrix
        domain : Domain
            A :class:`Box`, :class:`Ellipsoid`, ``Ball`` or :class:`SemialgebraicSet`.
        multiplier_degree : int, optional
            Degree of the multipliers (even). By default the degree that
            matches ``expr``: ``deg(expr)`` rounded up to even, minus ``deg(g_i)``.
        name : str, optional
        basis : ndarray of int, optional
            Gram basis of ``s_0`` to use instead of the Newton polytope one.
        multiplier_bases : dict of int to ndarray of int, optional
            Gram basis of the multiplier ``s_i`` of generator ``i`` (rows over
            the domain's variables, then ``y``), for example after a facial
            reduction; an empty basis leaves generator ``i`` without a
            multiplier.
        cliques : sequence of sequence of int, optional
            For a matrix: split ``s_0`` into one Gram block per clique of
            rows, as in :meth:`add_sos_matrix`, and each multiplier ``s_i``
            likewise into ``sum_k s_ik`` (several entries ``(i, block)`` in
            ``multipliers``).
        """
        is_matrix = isinstance(expr, PolyMatrix) or _looks_like_matrix(expr)
        name = self._name(name, "nonneg_on")
        if not isinstance(domain, Domain | GeneratorSet):
            raise ArgumentError(
                f"{name}: domain must be a Box, Ellipsoid, Ball or SemialgebraicSet"
            )
        domain = GeneratorSet.of(domain)
        self._check_variables(domain.variables, f"{name}: domain")
        if multiplier_degree is not None and (multiplier_degree < 0 or multiplier_degree % 2):
            raise ArgumentError(
                f"{name}: multiplier_degree must be even and >= 0, got {multiplier_degree}"
            )
        sub, gens, hs = scaled_generators(domain, self.indeterminates)
        dom_vars = tuple(domain.variables)
        if is_matrix:
            G = self._as_matrix(expr, name)
            aux = self.aux_names(G.shape[0])
            target = quadratic_form(G.substitute_affine(*sub), aux)
            degree = G.degree
        else:
            aux = ()
            p = self._as_poly(expr, name)
            target = p.substitute_affine(*sub)
            degree = p.degree
        terms = [target]
        multipliers, eq_multipliers = [], []
        multiplier_cliques = {}
        needed_g, needed_h, dropped = needed_generators(target, gens, hs)
        # Columns of the domain's variables that the multipliers do not depend on.
        off = [k for k, v in enumerate(dom_vars) if self.indeterminates.index(v) in dropped]
        for i, g in enumerate(gens):
            if i not in needed_g:
                continue
            d = _multiplier_degree(degree, g, multiplier_degree, even=True)
            mono = _without(monomials_up_to(len(dom_vars), d // 2), off)
            mbasis = _aux_kron(mono, dom_vars, aux)
            if multiplier_bases is not None and i in multiplier_bases:
                mbasis = np.asarray(multiplier_bases[i], dtype=np.int64).reshape(
                    -1, mbasis.shape[1]
                )
                if mbasis.shape[0] == 0:
                    continue
            rows = clique_rows(mbasis, len(aux), cliques) if cliques is not None and aux else []
            if len(rows) <= 1:
                block = self._new_block(dom_vars + aux, mbasis, f"{name}.s{i}")
                multipliers.append((i, block))
                terms.append(-(block.polynomial() * g))
                continue
            # One multiplier per clique: g_i * sum_k s_ik, each s_ik SOS in its clique's y.
            parts = []
            for k, r in enumerate(rows):
                block = self._new_block(dom_vars + aux, mbasis[r], f"{name}.s{i}[{k}]")
                parts.append((r, block))
                multipliers.append((i, block))
                terms.append(-(block.polynomial() * g))
            multiplier_cliques[i] = (mbasis, parts)
        for j, h in enumerate(hs):
            if j not in needed_h:
                continue
            d = _multiplier_degree(degree, h, multiplier_degree, even=False)
            t = self._free_multiplier(dom_vars, aux, d, f"{name}.t{j}", off)
            eq_multipliers.append((j, t))
            terms.append(-(t * h))
        certified = polynomial_sum(terms)
        expression = G if is_matrix else p
        c = self._add_certified(
            name, expression, certified, aux=aux, basis=basis, cliques=cliques if aux else None
        )
        c.domain, c.generators, c.multipliers = domain, gens, multipliers
        c.multiplier_cliques = multiplier_cliques
        c.equality_generators, c.equality_multipliers = hs, eq_multipliers
        return c

    def _free_multiplier(self, dom_vars, aux, degree: int, name: str, off=()) -> Polynomial:
        mono = _without(monomials_up_to(len(dom_vars), degree), off)
        if not aux:
            return self.new_poly_in_basis(dom_vars, mono, name=name)
        # t(x, y) = y' T(x) y with T symmetric and free.
        q = len(aux)
        pairs = [(a, b) for a in range(q) for b in range(a, q)]
        exps = []
        for a, b in pairs:
            ey = np.zeros((mono.shape[0], q), dtype=np.int64)
            ey[:, a] += 1
            ey[:, b] += 1
            exps.append(np.hstack([mono, ey]))
        return self._poly_in_basis(dom_vars + aux, np.vstack(exps), name)

    def add_equal(self, lhs, rhs=0, *, name: str | None = None) -> EqualityConstraint:
        """Constrain two polynomials (or two matrices, entry by entry) to be identical."""
        name = self._name(name, "equal")
        if isinstance(lhs, PolyMatrix) or _looks_like_matrix(lhs):
            left = PolyMatrix(lhs, self.indeterminates)
            right = rhs if isinstance(rhs, PolyMatrix) or _looks_like_matrix(rhs) else None
            diff = left - PolyMatrix(right, self.indeterminates) if right is not None else left
            if right is None and rhs != 0:
                raise DimensionError(f"{name}: a matrix can only equal a matrix or 0")
            polys = [self._as_poly(e, name) for e in diff.entries.flat]
        else:
            polys = [self._as_poly(lhs, name) - self._as_poly(rhs, name)]
        eq = EqualityConstraint(name, polys)
        self.equalities.append(eq)
        return eq

    def _add_certified(
        self,
        name: str,
        expression,
        certified: Polynomial,
        aux: tuple[str, ...],
        basis=None,
        cliques=None,
    ) -> SOSConstraint:
        if basis is None:
            basis = self._gram_basis(certified, aux, name)
        else:
            basis = np.asarray(basis, dtype=np.int64).reshape(-1, certified.nvars)
            if basis.shape[0] == 0:
                raise PolynomialError(f"{name}: the given Gram basis is empty")
        rows = [] if cliques is None else clique_rows(basis, len(aux), cliques)
        if len(rows) <= 1:
            block = self._new_block(certified.variables, basis, name)
            c = SOSConstraint(name, expression, certified, block, aux_variables=aux)
        else:
            parts = [
                (r, self._new_block(certified.variables, basis[r], f"{name}[{k}]"))
                for k, r in enumerate(rows)
            ]
            c = SOSConstraint(
                name,
                expression,
                certified,
                parts[0][1],
                aux_variables=aux,
                cliques=parts,
                union_basis=basis,
            )
        self.constraints.append(c)
        return c

    def _gram_basis(self, p: Polynomial, aux: tuple[str, ...], name: str) -> np.ndarray:
        """Newton-polytope basis of ``p`` (y-linear when ``aux`` is given)."""
        if p.nterms == 0:
            return np.zeros((0, p.nvars), dtype=np.int64)
        basis = gram_basis(p.exponents, len(aux))
        if basis.shape[0] == 0:
            raise PolynomialError(
                f"{name}: the Gram basis is empty (half the Newton polytope of the "
                "polynomial holds no monomial), so it cannot be a sum of squares"
            )
        return basis

    def aux_names(self, q: int) -> tuple[str, ...]:
        """Names of the ``q`` auxiliary variables ``y`` of a matrix constraint (``_y0``, ...).

        Prefixed with more underscores if an indeterminate already uses the prefix.
        """
        prefix = "_y"
        while any(v.startswith(prefix) for v in self.indeterminates):
            prefix = "_" + prefix
        return tuple(f"{prefix}{a}" for a in range(q))

    # ------------------------------------------------------------------ objective
    def _linear(self, expr, where: str) -> Polynomial:
        p = self._as_poly(expr, where)
        if p.degree > 0:
            raise PolynomialError(f"{where}: the objective must not depend on the indeterminates")
        return p

    def minimize(self, expr) -> None:
        """Minimise an affine function of the decision variables."""
        self.objective, self.sense = self._linear(expr, "minimize"), "minimize"
        self.gram_margin_cap = None

    def maximize(self, expr) -> None:
        """Maximise an affine function of the decision variables."""
        self.objective, self.sense = self._linear(expr, "maximize"), "maximize"
        self.gram_margin_cap = None

    def maximize_gram_margin(self, cap: float = 1.0, penalty=None) -> None:
        """Maximise ``t - penalty`` with every Gram block ``Q - t I >= 0``, ``0 <= t <= cap``.

        A zero objective leaves an interior-point method free to drift along
        an unbounded feasible set, and any other linear objective ends on the
        boundary, where Gram matrices are singular. This objective returns a
        point whose Gram matrices are positive definite by a margin, which is
        what a rigorous a-posteriori proof needs. The margin is reported as
        ``sol.info["gram_margin"]``.

        Parameters
        ----------
        cap : float, optional
            Upper bound of the margin (keeps the problem bounded).
        penalty : affine expression, optional
            A small regulariser to subtract, e.g. a weighted size of the
            controller multiplier, so that free directions do not drift.
        """
        if not cap > 0:
            raise ArgumentError(f"maximize_gram_margin: cap must be positive, got {cap}")
        self.objective = None if penalty is None else self._linear(penalty, "maximize_gram_margin")
        self.sense, self.gram_margin_cap = "maximize", float(cap)

    def use_cone(self, cone: str) -> None:
        """Constrain every Gram matrix to `cone` instead of the PSD cone.

        Parameters
        ----------
        cone : {"sos", "sdsos", "dsos"}
            ``"sos"``: positive semidefinite (the default); ``"sdsos"``:
            scaled diagonally dominant (second-order cones); ``"dsos"``:
            diagonally dominant (linear). Both are inner approximations
            (Ahmadi and Majumdar 2019, see :mod:`sosccm.sos.cones`): a program
            may become infeasible, but every solution is an SOS certificate.
        """
        self.cone = check_cone(cone)

    # ------------------------------------------------------------------ solving
    def compile(self):
        """Compile to one sparse conic problem (see :mod:`sosccm.sos.compile`)."""
        from .compile import compile_program

        return compile_program(self)

    def solve(self, solver: str = "clarabel", **options):
        """Compile and solve.

        Parameters
        ----------
        solver : str
            A registered back end (case-insensitive): ``"clarabel"`` (default,
            called directly with the sparse data), ``"scs"`` or ``"mosek"``
            (through :meth:`to_cvxpy`); see :mod:`sosccm.sos.solvers`.
        **options
            Solver settings, each on the solver's allow-list
            (``Solver.SETTINGS``): for Clarabel, fields of
            ``clarabel.DefaultSettings`` such as ``max_iter`` or ``tol_gap_rel``;
            for SCS ``max_iters``, ``eps_abs``, ...; settings that name files are
            refused.

        Returns
        -------
        SOSSolution

        Raises
        ------
        ArgumentError
            Before anything is compiled or solved: for a solver that cannot
            solve semidefinite programs or is unknown, one without the cones
            the program's ``cone`` needs, and for a setting that is not
            allowed or out of range (a :class:`SettingError`).
        SolverNotInstalled
            Before anything is compiled, for a registered solver that is not installed.
        """
        from .solution import SOSSolution
        from .solvers import solver_class

        backend = solver_class(solver)()
        backend.check_settings(options)
        backend.require_installed()
        backend.check_cones(SOLVER_CONES[self.cone])
        conic = self.compile()
        return SOSSolution(self, conic, backend.solve(conic, options))

    def to_cvxpy(self):
        """The same program as a cvxpy ``Problem`` (a ``CvxpyExport``)."""
        from .solvers.cvxpy import to_cvxpy

        return to_cvxpy(self.compile())

    def summary(self) -> dict:
        """Sizes: decision variables, Gram block sizes, equality rows."""
        conic = self.compile()
        return {
            "variables": self.nvars,
            "gram_blocks": [b.size for c in self.constraints for b in c.s0_blocks]
            + [b.size for c in self.constraints for _, b in c.multipliers]
            + [b.size for b in self.free_blocks],
            "equality_rows": conic.nzero,
        }


def _looks_like_matrix(value) -> bool:
    if isinstance(value, PolyMatrix):
        return True
    if hasattr(value, "shape") and len(getattr(value, "shape", ())) == 2:
        return True
    return isinstance(value, list | tuple) and bool(value) and isinstance(value[0], list | tuple)


def quadratic_form(G: PolyMatrix, aux: tuple[str, ...]) -> Polynomial:
    """``y' G(x) y`` as a polynomial in ``(x, y)``."""
    q = G.shape[0]
    exps, cols, vals = [], [], []
    ncols = 1
    for a in range(q):
        for b in range(q):
            e = G.entries[a, b]
            if e.is_zero:
                continue
            rows, c, v = e.triplets()
            ey = np.zeros((rows.shape[0], q), dtype=np.int64)
            ey[:, a] += 1
            ey[:, b] += 1
            exps.append(np.hstack([e.exponents[rows], ey]))
            cols.append(c)
            vals.append(v)
            ncols = max(ncols, e.ncols)
    variables = G.variables + aux
    if not exps:
        return Polynomial.zero(variables)
    return from_terms(variables, np.vstack(exps), np.concatenate(cols), np.concatenate(vals), ncols)


def scaled_generators(domain: Domain | GeneratorSet, indeterminates: tuple[str, ...]):
    """The substitution to the unit box and the set's (in)equalities after it."""
    domain = GeneratorSet.of(domain)
    center, halfwidth = domain.scaling()
    scale, offset = np.ones(len(indeterminates)), np.zeros(len(indeterminates))
    for i, v in enumerate(domain.variables):
        k = indeterminates.index(v)
        scale[k], offset[k] = halfwidth[i], center[i]
    sub = (indeterminates, np.diag(scale), offset)
    gens = [g.in_variables(indeterminates).substitute_affine(*sub) for g in domain.inequalities]
    hs = [h.in_variables(indeterminates).substitute_affine(*sub) for h in domain.equalities]
    return sub, gens, hs


def needed_generators(
    target: Polynomial, gens: Sequence[Polynomial], hs: Sequence[Polynomial]
) -> tuple[set[int], set[int], set[int]]:
    """What the multipliers of ``target``'s certificate need: generators and variables.

    A variable ``v`` that `target` does not depend on, and that every
    generator involving it holds alone (as for a box), can be fixed at a
    point ``v = c`` of the set's projection (the set is not empty): any
    certificate ``target = s_0 + sum g_i s_i + sum h_j t_j`` evaluated there
    is one in which no multiplier involves ``v`` and the generators in ``v``
    alone have none (``g_i(c) s_i`` joins ``s_0``, ``h_j(c) = 0``). Left in,
    those parts can only be zero at an optimum: Gram blocks with no strictly
    feasible point, which no proof can certify. Dropping them loses nothing.

    Returns
    -------
    needed_g, needed_h : set of int
        Indices of the inequality and equality generators that keep a multiplier.
    dropped : set of int
        Variable (column) indices the multipliers do not depend on.
    """
    used = _support(target)
    supports = [_support(p) for p in (*gens, *hs)]
    separable = {
        v
        for s in supports
        if len(s) == 1
        for v in s
        if all(v not in other or other == {v} for other in supports)
    }
    dropped = separable - used
    needed_g = {i for i, s in enumerate(supports[: len(gens)]) if not (s and s <= dropped)}
    needed_h = {j for j, s in enumerate(supports[len(gens) :]) if not (s and s <= dropped)}
    return needed_g, needed_h, dropped


def _support(p: Polynomial) -> set[int]:
    return set(np.nonzero(p.exponents.any(axis=0))[0].tolist()) if p.nterms else set()


def _without(mono: np.ndarray, columns: Sequence[int]) -> np.ndarray:
    """The monomials (rows) that do not involve the given variable columns."""
    if not columns:
        return mono
    return mono[~mono[:, list(columns)].any(axis=1)]


def _multiplier_degree(
    degree: int, generator: Polynomial, requested: int | None, even: bool
) -> int:
    """The multiplier degree that matches ``degree`` (rounded up to even)."""
    top = degree + (degree % 2)
    d = requested if requested is not None else max(0, top - generator.degree)
    return d - d % 2 if even else d


def multiplier_support(
    degree: int,
    domain: Domain | GeneratorSet,
    multiplier_degree: int | None,
    naux: int,
    indeterminates=None,
    target: Polynomial | None = None,
    bases: dict[int, np.ndarray] | None = None,
) -> np.ndarray:
    """Every monomial the multiplier terms of :meth:`SOSProgram.add_nonneg_on` can produce.

    Parameters
    ----------
    degree : int
        Degree (in x) of the expression constrained on the set.
    domain : Domain
    multiplier_degree : int or None
        As passed to ``add_nonneg_on``.
    naux : int
        Number of auxiliary variables ``y`` (0 for a scalar constraint).
    indeterminates : sequence of str, optional
        The program's indeterminates (default: the domain's variables).
    target : Polynomial, optional
        The scaled polynomial proved (``y' G y``): only the multipliers
        :func:`needed_generators` keeps for it are counted, as in
        ``add_nonneg_on``.
    bases : dict of int to ndarray of int, optional
        The ``multiplier_bases`` given to ``add_nonneg_on``: generator ``i``'s
        multiplier is ``b' S b`` over that basis instead of full support.

    Returns
    -------
    ndarray of int, shape (T, n + naux)
        Exponent rows over ``(x, y)``: the supports of ``g_i s_i`` and
        ``h_j t_j`` for multipliers of full support.
    """
    domain = GeneratorSet.of(domain)
    names = tuple(indeterminates) if indeterminates is not None else tuple(domain.variables)
    _, gens, hs = scaled_generators(domain, names)
    cols = [names.index(v) for v in domain.variables]
    needed_g, needed_h, off = set(range(len(gens))), set(range(len(hs))), []
    if target is not None:
        needed_g, needed_h, dropped = needed_generators(target, gens, hs)
        off = [k for k, c in enumerate(cols) if c in dropped]
    rows = []
    bases = bases or {}
    for i in bases:
        if i in needed_g:
            rows.append(_restricted_support(bases[i], gens[i], cols, len(names), naux))
    full_support = [(g, True) for i, g in enumerate(gens) if i not in bases and i in needed_g]
    equalities = [(h, False) for j, h in enumerate(hs) if j in needed_h]
    for gen, even in full_support + equalities:
        d = _multiplier_degree(degree, gen, multiplier_degree, even)
        mono = _without(monomials_up_to(len(cols), d // 2 if even else d), off)
        full = np.zeros((mono.shape[0], len(names)), dtype=np.int64)
        full[:, cols] = mono
        if even:
            i, j = np.triu_indices(full.shape[0])
            prods = full[i] + full[j]
        else:
            prods = full
        pairs = [(a, b) for a in range(naux) for b in range(a, naux)] if naux else [None]
        for pair in pairs:
            ey = np.zeros((prods.shape[0], naux), dtype=np.int64)
            if pair is not None:
                ey[:, pair[0]] += 1
                ey[:, pair[1]] += 1
            terms = np.hstack([prods, ey])
            rows.append(
                (
                    terms[:, None, :]
                    + np.hstack([gen.exponents, np.zeros((gen.nterms, naux), np.int64)])[None]
                ).reshape(-1, len(names) + naux)
            )
    if not rows:
        return np.zeros((0, len(names) + naux), dtype=np.int64)
    return np.unique(np.vstack(rows), axis=0)


def _restricted_support(basis, gen: Polynomial, cols, nnames: int, naux: int) -> np.ndarray:
    """Support of ``g * b' S b`` for a multiplier basis ``b`` over (domain variables, y)."""
    basis = np.asarray(basis, dtype=np.int64).reshape(-1, len(cols) + naux)
    full = np.zeros((basis.shape[0], nnames + naux), dtype=np.int64)
    full[:, cols] = basis[:, : len(cols)]
    full[:, nnames:] = basis[:, len(cols) :]
    i, j = np.triu_indices(full.shape[0])
    prods = full[i] + full[j]
    gexp = np.hstack([gen.exponents, np.zeros((gen.nterms, naux), np.int64)])
    return (prods[:, None, :] + gexp[None]).reshape(-1, nnames + naux)


def _aux_kron(mono: np.ndarray, dom_vars: tuple[str, ...], aux: tuple[str, ...]) -> np.ndarray:
    """Basis ``y ⊗ m(x)`` (or ``m(x)`` alone when there is no ``y``)."""
    if not aux:
        return mono
    q = len(aux)
    blocks = []
    for a in range(q):
        ey = np.zeros((mono.shape[0], q), dtype=np.int64)
        ey[:, a] = 1
        blocks.append(np.hstack([mono, ey]))
    return np.vstack(blocks)
