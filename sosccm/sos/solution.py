"""SOSSolution: the values of a solved program, read through the program's objects."""

from __future__ import annotations

import numpy as np

from ..errors import ArgumentError, SOSCCMError
from ..poly import PolyMatrix, Polynomial
from .gram import GramMatrix
from .solvers.result import RawResult, Status

__all__ = ["SOSSolution", "Status"]


class SOSSolution:
    """Result of :meth:`SOSProgram.solve`.

    Index it with the program's decision objects: ``sol[g]`` is a number for
    a scalar, a numeric :class:`Polynomial` for a decision polynomial and a
    :class:`PolyMatrix` for a matrix.

    Attributes
    ----------
    status : Status
        ``optimal``, ``optimal_inaccurate``, ``infeasible``, ... A solution is
        usable only when :attr:`ok` is true.
    solver_status : str
        The solver's own status name.
    value : float or None
        Objective value in the user's sense (None without a solution).
    x : ndarray or None
        All decision variables.
    info : dict
        Solver information (iterations, time, residuals) plus
        ``identity_residual`` (largest violation of a coefficient identity),
        ``min_gram_eigenvalue`` computed here and ``cone``, the cone the
        Gram matrices were constrained to (``sos``, ``sdsos`` or ``dsos``).
    """

    def __init__(self, program, conic, raw: RawResult):
        self.program = program
        self.conic = conic
        self.status: Status = raw.status
        self.solver_status = raw.solver_status
        self.x = raw.x
        self.info = dict(raw.info)
        self.log = raw.log
        self.value = None
        self.info["cone"] = conic.cone
        if self.x is not None:
            self.value = float(conic.objective_sign * conic.q @ self.x + conic.objective_offset)
            zero = conic.nzero
            resid = conic.A[:zero] @ self.x - conic.b[:zero]
            self.info["identity_residual"] = float(np.max(np.abs(resid), initial=0.0))
            if conic.margin_column is not None:
                self.info["gram_margin"] = float(self.x[conic.margin_column])
            eig = [self.gram_of_block(b).min_eigenvalue() for b in conic.blocks]
            self.info["min_gram_eigenvalue"] = float(min(eig, default=np.inf))

    @property
    def ok(self) -> bool:
        """True only for status ``optimal``."""
        return self.status == Status.OPTIMAL and self.x is not None

    def _require(self) -> np.ndarray:
        if self.x is None:
            raise SOSCCMError(f"no solution available: status {self.status} ({self.solver_status})")
        return self.x

    def blended(self, anchor: SOSSolution, weight: float) -> SOSSolution:
        """The point ``(1 - weight) anchor + weight self`` of the same program.

        The feasible set of an SOS program is convex, so the blend of an
        optimum (on the boundary, its Gram matrices singular to rounding)
        with a point of Gram margin ``m`` has eigenvalues of at least about
        ``weight m`` minus the optimum's rounding, and its objective moves
        only ``weight`` of the way from the optimum: a small weight buys a
        provable point close to the optimum without another solve. The
        anchor may come from an earlier compile of the program, before
        variables were appended (a back-off bound): the variables both have
        are blended, the rest keep this solution's values. The status and
        solver information are this solution's, with ``blend_weight``
        added and no ``gram_margin``; the identity residual and Gram
        eigenvalues are recomputed.
        """
        x, y = self._require(), anchor._require()
        k = anchor.conic.program_columns
        if not 0.0 <= weight <= 1.0:
            raise ArgumentError(f"blended: weight must lie in [0, 1], got {weight}")
        if k > self.conic.program_columns:
            raise ArgumentError(
                f"blended: the anchor has more variables than this solution "
                f"({k} > {self.conic.program_columns})"
            )
        mixed = x.copy()
        mixed[:k] = (1.0 - weight) * y[:k] + weight * x[:k]
        raw = RawResult(
            self.status, self.solver_status, mixed, {**self.info, "blend_weight": weight}, self.log
        )
        out = SOSSolution(self.program, self.conic, raw)
        out.info.pop("gram_margin", None)  # the margin variable is this solution's, not the blend's
        return out

    def __getitem__(self, item):
        x = self._require()
        if isinstance(item, Polynomial):
            p = item.assign(x)
            if p.degree <= 0:
                return float(p.numeric_coefficients().sum()) if p.nterms else 0.0
            return p
        if isinstance(item, PolyMatrix):
            return item.assign(x)
        raise ArgumentError(f"cannot read a value for {type(item).__name__}")

    def gram_of_block(self, block) -> GramMatrix:
        """Gram matrix of a block at the solution."""
        return block.value(self._require())

    def gram(self, constraint) -> GramMatrix:
        """Gram matrix and basis of ``s_0`` behind an SOS constraint.

        With a chordal decomposition, the clique blocks padded into place
        and summed over the union basis (:meth:`SOSConstraint.s0_value`).
        """
        return constraint.s0_value(self._require())

    def multiplier_grams(self, constraint) -> list[tuple[int, GramMatrix]]:
        """``(generator index, Gram matrix)`` of each S-procedure multiplier."""
        return [(i, self.gram_of_block(b)) for i, b in constraint.multipliers]

    def certify(self, *, slacks=None, exact_limit: int = 60):
        """Prove this solution exactly and certify its objective value.

        Fixes every global decision variable (scalars, free polynomials, SOS
        polynomials) at an exact rational value, backed off in the objective
        by the first relative slack in `slacks` that proves, and proves every
        SOS constraint as an exact identity with PSD Gram matrices (see
        :mod:`sosccm.sos.certify`).

        Parameters
        ----------
        slacks : sequence of float, optional
            Relative back-offs to try (default
            :data:`~sosccm.sos.certify.DEFAULT_SLACKS`, 0 to 1e-2).
        exact_limit : int, default 60
            Largest Gram block handed to exact elimination.

        Returns
        -------
        CertifiedResult
            ``proved``, ``certified_value`` (a proved lower bound on the
            optimum of a maximisation, a proved upper bound for a
            minimisation), ``float_value``, per-constraint margins and
            messages, and the time taken.
        """
        from .certify import DEFAULT_SLACKS, certify_solution

        return certify_solution(
            self, slacks=DEFAULT_SLACKS if slacks is None else slacks, exact_limit=exact_limit
        )

    def __repr__(self) -> str:
        return f"SOSSolution(status={self.status}, value={self.value})"
