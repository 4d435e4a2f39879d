"""Polynomial control-affine systems ``x' = f(x) + B(x) u (+ Bw(x) w)``."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import sympy

from ..certificate.domains import Box, Domain, Everywhere
from ..certificate.jsonpath import file_name, identifier
from ..errors import ArgumentError, CertificateError, DimensionError, PolynomialError
from ..limits import (
    MAX_EXPRESSION_DEGREE,
    MAX_INPUTS,
    MAX_STATES,
    OUT_OF_REACH,
    domain_extent_problem,
)
from ..poly import PolyMatrix, Polynomial, from_sympy, jacobian, to_sympy
from .remainder import (
    DEFAULT_FIT_DEGREE,
    FittedMatrix,
    RemainderModel,
    fit_matrix,
    polynomial_model,
)

__all__ = ["System"]

# python-control's generated labels ("x[0]", "u[0]", "sys[3]"): no names given.
_GENERIC_LABEL = {"state": re.compile(r"x\[\d+\]"), "input": re.compile(r"u\[\d+\]")}
_GENERIC_NAME = re.compile(r"sys\[\d+\]")


def _names(symbols, what: str) -> tuple[str, ...]:
    names = tuple(str(s) for s in symbols)
    if len(set(names)) != len(names):
        raise DimensionError(f"System: repeated {what} names in {names}")
    for i, name in enumerate(names):
        # The names end up in certificates and generated code: the rule of system files.
        try:
            identifier(name, f"System: {what}s[{i}]")
        except CertificateError as exc:
            raise DimensionError(str(exc)) from None
    return names


def _system_name(name: object) -> str:
    try:
        return file_name(str(name), "System: name")
    except CertificateError as exc:
        raise DimensionError(str(exc)) from None


def _matrix(value, states: tuple[str, ...], rows: int, where: str) -> PolyMatrix:
    if hasattr(value, "tolist") and not isinstance(value, np.ndarray):
        value = value.tolist()
    data = np.asarray(value, dtype=object)
    if data.ndim == 1 and rows > 0:
        data = data.reshape(rows, -1) if data.size % rows == 0 else data
    if data.ndim != 2 or data.shape[0] != rows:
        raise DimensionError(f"System: {where} must have {rows} rows, got shape {data.shape}")
    entries = [
        [from_sympy(data[i, j], states, where=f"{where}[{i},{j}]") for j in range(data.shape[1])]
        for i in range(rows)
    ]
    return PolyMatrix(entries, states)


def _check_limits(xs, fs, Bm, Bwm, domain) -> None:
    """The degree and domain limits of system files (sosccm.limits), for the API."""
    entries = [*fs, *Bm.entries.flat, *(Bwm.entries.flat if Bwm is not None else ())]
    degree = max((p.degree for p in entries), default=0)
    if degree > MAX_EXPRESSION_DEGREE:
        raise DimensionError(
            f"System: f, B or Bw has degree {degree}; the limit is {MAX_EXPRESSION_DEGREE}"
        )
    if domain is not None:
        try:
            center, halfwidth = domain.scaling()
            problem = domain_extent_problem(
                xs, [float(c) for c in center], [float(h) for h in halfwidth]
            )
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            problem = "its extent cannot be computed in floating point (nearly singular)"
        if problem is not None:
            raise DimensionError(f"System: domain: {problem}")


@dataclass(frozen=True, init=False)
class System:
    """A polynomial control-affine system.

    Parameters
    ----------
    states : sequence of sympy.Symbol or str
        State variables, in order.
    inputs : sequence of sympy.Symbol or str
        Input names (may be empty: contraction analysis of ``x' = f(x)``).
    f : sequence of sympy expressions or Polynomial, length n
        Drift, polynomial in the states.
    B : array_like, shape (n, m)
        Input matrix: numbers or polynomial expressions in the states.
    Bw : array_like, shape (n, p), optional
        Disturbance input matrix: polynomial, or with ``sin``, ``cos``,
        ``exp``, ``pi`` (sympy) on a box domain, then fitted like `f` (the
        tube's disturbance gain carries the fit's remainder).
    domain : Domain, optional
        Where the metric must be certified: a :class:`~sosccm.Box`,
        :class:`~sosccm.Ellipsoid`, ``Ball`` or
        :class:`~sosccm.SemialgebraicSet` in the states. None means global.
    name : str, optional
    fit_degree : int, optional
        Total degree of the Chebyshev fits of non-polynomial terms of `f`
        (default 6; see ``docs/nonpolynomial.md``).
    Bw_fit_degree : int or None, optional
        The same for `Bw` (default: `fit_degree`). Keep it low: the tube's
        ``[[W, Bw], [Bw', beta I]]`` must be SOS, so Bw's degree is limited
        by W's and the multipliers' (``docs/tubes.md``).

    Attributes
    ----------
    states, inputs : tuple of str
    f : tuple of Polynomial
        The polynomial drift the SOS program uses: `f` itself, or, when `f`
        has ``sin``, ``cos``, ``exp`` or ``pi`` terms, their polynomial fits.
    B : PolyMatrix, shape (n, m)
    Bw : PolyMatrix or None
        The polynomial Bw the SOS program uses (the fit of a non-polynomial one).
    Bw_model : FittedMatrix or None
        For non-polynomial `Bw`: the true entries, the fits and the rigorous
        bounds ``|Bw - Bw_p| <= e`` entrywise on the box.
    domain : Domain or None
    name : str
    model : RemainderModel or None
        For non-polynomial `f` (which needs a box domain): the true drift,
        the fits and the rigorous bounds ``|f - p| <= d``, ``|A - A_p| <= D``
        on the box; the ``remainder`` extension turns them into a robust
        margin so that certificates hold for the true dynamics.
    """

    states: tuple[str, ...]
    inputs: tuple[str, ...]
    f: tuple[Polynomial, ...]
    B: PolyMatrix
    Bw: PolyMatrix | None
    domain: Domain | None
    name: str
    model: RemainderModel | None
    Bw_model: FittedMatrix | None

    def __init__(
        self,
        states: Sequence,
        inputs: Sequence,
        f: Sequence,
        B=None,
        Bw=None,
        domain: Domain | None = None,
        name: str = "system",
        fit_degree: int = DEFAULT_FIT_DEGREE,
        Bw_fit_degree: int | None = None,
    ):
        xs = _names(states, "state")
        us = _names(inputs, "input")
        if not xs:
            raise DimensionError("System: at least one state is needed")
        if len(xs) > MAX_STATES or len(us) > MAX_INPUTS:
            raise DimensionError(
                f"System: {len(xs)} states and {len(us)} inputs; at most {MAX_STATES} and "
                f"{MAX_INPUTS} are supported ({OUT_OF_REACH})"
            )
        clash = set(xs) & set(us)
        if clash:
            raise DimensionError(f"System: {', '.join(sorted(clash))} is both a state and an input")
        f = list(f)
        if len(f) != len(xs):
            raise DimensionError(
                f"System: f has {len(f)} components but there are {len(xs)} states"
            )
        if isinstance(domain, Everywhere):
            domain = None  # the global problem: no generators, no multipliers
        model = None
        if any(_is_analytic(fi) for fi in f):
            model = _remainder_model(f, xs, domain, fit_degree)
            f = list(model.fits)
        fs = []
        for i, fi in enumerate(f):
            p = fi if isinstance(fi, Polynomial) else from_sympy(fi, xs, where=f"f[{xs[i]}]")
            if not p.is_numeric:
                raise PolynomialError(f"System: f[{xs[i]}] depends on decision variables")
            fs.append(p.in_variables(xs))
        if us:
            if B is None:
                raise DimensionError("System: inputs given but no input matrix B")
            Bm = _matrix(B, xs, len(xs), "B")
            if Bm.shape[1] != len(us):
                raise DimensionError(
                    f"System: B has {Bm.shape[1]} columns but there are {len(us)} inputs"
                )
        else:
            Bm = (
                PolyMatrix.from_numbers(np.zeros((len(xs), 0)), xs)
                if B is None
                else _matrix(B, xs, len(xs), "B")
            )
            if Bm.shape[1]:
                raise DimensionError("System: B has columns but no inputs are declared")
        Bw_model = None
        if Bw is not None and any(_is_analytic(e) for e in _entries(Bw)):
            degree = fit_degree if Bw_fit_degree is None else Bw_fit_degree
            Bw_model = _bw_model(Bw, xs, domain, degree)
            Bw = [list(row) for row in Bw_model.fits]
        Bwm = None if Bw is None else _matrix(Bw, xs, len(xs), "Bw")
        if domain is not None:
            if not isinstance(domain, Domain):
                raise DimensionError(
                    "System: domain must be a Box, Ellipsoid, Ball or SemialgebraicSet"
                )
            if tuple(domain.variables) != xs:
                raise DimensionError(
                    f"System: the domain must be over the states {xs} in order, got {domain.variables}"
                )
        _check_limits(xs, fs, Bm, Bwm, domain)
        for key, value in [
            ("states", xs),
            ("inputs", us),
            ("f", tuple(fs)),
            ("B", Bm),
            ("Bw", Bwm),
            ("domain", domain),
            ("name", _system_name(name)),
            ("model", model),
            ("Bw_model", Bw_model),
        ]:
            object.__setattr__(self, key, value)

    @classmethod
    def from_statespace(
        cls,
        sys: Any,
        B: Any = None,
        *,
        states: Sequence | None = None,
        inputs: Sequence | None = None,
        Bw: Any = None,
        domain: Domain | None = None,
        name: str | None = None,
    ) -> System:
        """The linear system ``x' = A x + B u`` of a ``control.StateSpace`` or two matrices.

        Called as ``System.from_statespace(sys)`` with a continuous-time
        python-control ``StateSpace`` (duck-typed: its ``A``, ``B``, ``dt``,
        labels and name are read; python-control itself is not imported),
        or as ``System.from_statespace(A, B)``. The outputs ``C``, ``D`` are
        not used: a CCM is a state-feedback object.

        Parameters
        ----------
        sys : control.StateSpace or array_like, shape (n, n)
            The system, or the matrix ``A``.
        B : array_like, shape (n, m), optional
            Input matrix, with ``A`` only.
        states, inputs : sequence of str, optional
            Names. Default: the StateSpace's labels when it was given names
            (they must be Python identifiers), otherwise ``x1 .. xn`` and
            ``u`` (one input) or ``u1 .. um``.
        Bw, domain : optional
            As in :class:`System`.
        name : str, optional
            Default: the StateSpace's name unless it is python-control's
            generated ``sys[k]``; otherwise ``"system"``.

        Returns
        -------
        System

        Raises
        ------
        DimensionError
            For bad shapes or non-finite entries.
        ArgumentError
            For a discrete-time system, an object that is neither a
            StateSpace nor matrices, or a label that is not a Python
            identifier.

        Notes
        -----
        The entries are read as floats, and the certificate holds each one
        as the exact rational value of that IEEE double: ``0.1`` becomes
        ``3602879701896397 / 2**55``. The proof is about the system as
        stored in floating point, which differs from the decimal ``0.1`` by
        at most half a unit in the last place; no rounding happens after
        that.

        Examples
        --------
        >>> import numpy as np
        >>> lti = System.from_statespace(np.array([[0.0, 1.0], [-0.1, 0.0]]), [[0.0], [1.0]])
        >>> lti.states, lti.inputs
        (('x1', 'x2'), ('u',))
        """
        where = "System.from_statespace"
        if B is None:
            A, B, label = _statespace_parts(sys, where)
            if states is None:
                states = _labels(getattr(sys, "state_labels", None), "state")
            if inputs is None:
                inputs = _labels(getattr(sys, "input_labels", None), "input")
            name = label if name is None else name
        else:
            A = sys
        A, B = _real_matrix(A, where, "A"), _real_matrix(B, where, "B")
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n:
            raise DimensionError(
                f"{where}: A must be square and B must have as many rows, found shapes "
                f"{A.shape} and {B.shape}"
            )
        m = B.shape[1]
        states = tuple(f"x{i + 1}" for i in range(n)) if states is None else tuple(states)
        if inputs is None:
            inputs = ("u",) if m == 1 else tuple(f"u{j + 1}" for j in range(m))
        xs = tuple(str(v) for v in states)
        if len(xs) != n:
            raise DimensionError(f"{where}: {len(xs)} state names for {n} states")
        exponents = np.eye(n, dtype=np.int64)
        f = [Polynomial(xs, exponents, row) for row in A]
        return cls(xs, inputs, f, B, Bw, domain=domain, name=name or "system")

    @property
    def nstates(self) -> int:
        """Number of states n."""
        return len(self.states)

    @property
    def ninputs(self) -> int:
        """Number of inputs m."""
        return len(self.inputs)

    def jacobian(self) -> PolyMatrix:
        """``A(x) = df/dx``."""
        return jacobian(self.f, self.states)

    @property
    def constant_B(self) -> bool:
        """Whether B does not depend on the state."""
        return all(e.degree <= 0 for e in self.B.entries.flat)

    def actuated_states(self) -> tuple[str, ...]:
        """States whose row of B is not identically zero."""
        return tuple(
            s for i, s in enumerate(self.states) if any(not e.is_zero for e in self.B.entries[i])
        )

    def B_numeric(self) -> np.ndarray:
        """B as an array (constant B only)."""
        if not self.constant_B:
            raise PolynomialError("B depends on the state")
        return self.B.evaluate(np.zeros(self.nstates))

    def __repr__(self) -> str:
        return (
            f"System(name={self.name!r}, states={self.states}, inputs={self.inputs}, "
            f"domain={type(self.domain).__name__ if self.domain else 'global'})"
        )


def _is_analytic(value: Any) -> bool:
    """Whether a component of f is a sympy expression with sin, cos, exp or pi."""
    if not isinstance(value, sympy.Basic):
        return False
    return bool(value.atoms(sympy.sin, sympy.cos, sympy.exp, sympy.NumberSymbol))


def _fit_box(what: str, xs, domain: Domain | None, degree: int):
    """The exact box of `domain`, for fitting `what`; refuses other domains and bad degrees."""
    if not isinstance(domain, Box):
        where = "no domain (the global problem)" if domain is None else f"a {domain.kind} domain"
        raise DimensionError(
            f"System: {what} has sin, cos, exp or pi terms, which are replaced by polynomial "
            f"fits with rigorous remainders on a box; give a box domain, not {where}"
        )
    if isinstance(degree, bool) or not isinstance(degree, int) or not 1 <= degree <= 12:
        raise DimensionError(f"System: fit_degree must be an integer in 1..12, got {degree!r}")
    return tuple(
        (Fraction(lo), Fraction(hi)) for lo, hi in zip(domain.lower, domain.upper, strict=True)
    )


def _state_expression(value: Any, xs: tuple[str, ...], where: str) -> sympy.Expr:
    """`value` as a sympy expression in the state symbols (by name)."""
    if isinstance(value, Polynomial):
        value = to_sympy(value)
    expr = sympy.sympify(value)
    expr = expr.subs({s: sympy.Symbol(str(s)) for s in expr.free_symbols})
    unknown = sorted(str(s) for s in expr.free_symbols if str(s) not in xs)
    if unknown:
        raise PolynomialError(f"System: {where} uses {', '.join(unknown)}, not a state")
    return expr


def _remainder_model(
    f: Sequence[Any], xs: tuple[str, ...], domain: Domain | None, degree: int
) -> RemainderModel:
    """Fit the non-polynomial terms of `f` on the box `domain` (see :mod:`.remainder`)."""
    box = _fit_box("f", xs, domain, degree)
    symbols = tuple(sympy.Symbol(x) for x in xs)
    exprs = [_state_expression(fi, xs, f"f[{xs[i]}]") for i, fi in enumerate(f)]
    return polynomial_model(exprs, symbols, box, degree=degree)


def _entries(value: Any) -> list[Any]:
    """The entries of a matrix-like value (nested sequences, sympy or numpy matrices)."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    out: list[Any] = []
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, list | tuple):
            stack.extend(item)
        else:
            out.append(item)
    return out


def _bw_model(Bw: Any, xs: tuple[str, ...], domain: Domain | None, degree: int) -> FittedMatrix:
    """Fit a non-polynomial disturbance matrix on the box `domain` (values only)."""
    box = _fit_box("Bw", xs, domain, degree)
    if hasattr(Bw, "tolist"):
        Bw = Bw.tolist()
    rows = [list(r) if isinstance(r, list | tuple) else [r] for r in Bw]
    if len(rows) != len(xs) or len({len(r) for r in rows}) != 1 or not rows[0]:
        raise DimensionError(f"System: Bw must have {len(xs)} rows of the same length")
    exprs = [
        [_state_expression(e, xs, f"Bw[{i},{j}]") for j, e in enumerate(row)]
        for i, row in enumerate(rows)
    ]
    return fit_matrix(exprs, tuple(sympy.Symbol(x) for x in xs), box, degree=degree)


def _real_matrix(value: Any, where: str, what: str) -> np.ndarray:
    """`value` as a finite 2-D float array."""
    try:
        M = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"{where}: {what} must be a real matrix") from None
    if M.ndim != 2:
        raise DimensionError(f"{where}: {what} must be a matrix, found shape {M.shape}")
    if not np.isfinite(M).all():
        raise DimensionError(f"{where}: {what} has NaN or infinite entries")
    return M


def _statespace_parts(sys: Any, where: str) -> tuple[Any, Any, str | None]:
    """``(A, B, name)`` of a continuous-time StateSpace; name None if generated."""
    if not all(hasattr(sys, key) for key in ("A", "B", "dt")):
        raise ArgumentError(
            f"{where}: expected a control.StateSpace or the matrices A, B, "
            f"found {type(sys).__name__} (convert a transfer function with control.ss)"
        )
    # python-control: dt = 0 continuous, None unspecified, True or > 0 discrete.
    if sys.dt is not None and sys.dt != 0:
        raise ArgumentError(
            f"{where}: the system is discrete-time (dt = {sys.dt}); CCM synthesis needs a "
            "continuous-time system (dt = 0)"
        )
    name = getattr(sys, "name", None)
    if not isinstance(name, str) or _GENERIC_NAME.fullmatch(name):
        name = None
    return sys.A, sys.B, name


def _labels(labels: Any, kind: str) -> tuple[str, ...] | None:
    """A StateSpace's labels, or None when python-control generated them."""
    if labels is None:
        return None
    labels = tuple(str(label) for label in labels)
    if all(_GENERIC_LABEL[kind].fullmatch(label) for label in labels):
        return None
    bad = [label for label in labels if not (label.isascii() and label.isidentifier())]
    if bad:
        raise ArgumentError(
            f"System.from_statespace: {kind} label(s) {bad} are not Python identifiers "
            f"(names become identifiers in generated code); pass {kind}s=[...]"
        )
    return labels
