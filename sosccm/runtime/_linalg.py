"""Batched small dense linear algebra without the per-call overhead.

``np.linalg.cholesky`` and ``np.linalg.solve`` spend most of their time on
a 3x3 batch in Python-level argument handling (about 10 us each on a slow
core, against a control-step budget of tens of microseconds). The
generalised ufuncs behind them are called directly when numpy exposes them;
otherwise the public functions are used. Failures are reported as a False
flag instead of an exception, because the callers fall back rather than
abort.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["spd_solve", "spd_check", "spd_inverse", "solve_trusted", "all_finite", "solve"]


def all_finite(a: np.ndarray) -> bool:
    """Whether no entry of `a` is NaN or infinite (cheap test).

    A sum propagates NaN and inf, so one reduction decides; for a few
    dozen entries a Python sum over ``tolist()`` is faster than any numpy
    reduction. Huge finite entries whose sum overflows also give False,
    which every caller treats as a failure anyway.
    """
    if a.size <= 64:
        return math.isfinite(sum(a.ravel().tolist()))
    return math.isfinite(np.add.reduce(a, axis=None))


try:  # numpy >= 1.x keeps these gufuncs in a private module
    from numpy.linalg import _umath_linalg as _gufuncs

    _cholesky = _gufuncs.cholesky_lo
    _solve1 = _gufuncs.solve1
    _inv = _gufuncs.inv
except (ImportError, AttributeError):  # pragma: no cover - depends on numpy build
    _cholesky = None
    _solve1 = None
    _inv = None

# A matrix that is singular in exact arithmetic often factors with a pivot
# of round-off size, and solving with it returns garbage of size 1e16 and
# more; pivots below sqrt(1e-14) times the largest count as a failure
# (condition number above about 1e14).
_MIN_RELATIVE_PIVOT2 = 1e-14


@functools.lru_cache(maxsize=32)
def _diagonal_index(shape: tuple[int, ...]) -> np.ndarray:
    """Flat indices of the diagonals of a C-contiguous batch of matrices."""
    n = shape[-1]
    batch = math.prod(shape[:-2])
    return (np.arange(batch)[:, None] * (n * n) + np.arange(n) * (n + 1)).ravel()


def _pivots_ok(L: np.ndarray) -> bool:
    """Whether a batch of Cholesky factors is finite and well conditioned.

    The gufunc writes NaN over the whole factor when a factorisation fails,
    and a NaN or inf in the lower triangle of ``W`` reaches the diagonal of
    ``L`` (``L_ii`` depends on every ``W_ij``, ``j <= i``), so the diagonal
    alone decides. It is read as a Python list: for a few dozen pivots that
    is several times cheaper than numpy reductions.
    """
    pivots = L.reshape(-1)[_diagonal_index(L.shape)].tolist()
    if not math.isfinite(sum(pivots)):
        return False
    pivots.sort()  # cheaper than min and max for a few dozen floats
    return pivots[0] * pivots[0] >= _MIN_RELATIVE_PIVOT2 * pivots[-1] * pivots[-1]


def spd_check(W: np.ndarray) -> bool:
    """Whether every matrix of the batch `W` is finite and positive definite.

    Parameters
    ----------
    W : ndarray, shape (N, n, n)

    Returns
    -------
    bool
        False also for a numerically singular matrix (condition number
        above about 1e14).
    """
    if _cholesky is None:  # pragma: no cover
        try:
            L = np.linalg.cholesky(W)
        except np.linalg.LinAlgError:
            return False
        return _pivots_ok(L)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        L = _cholesky(W)
    return _pivots_ok(L)


def spd_solve(W: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """Solve ``W_i v_i = b_i`` for a batch of SPD matrices.

    Parameters
    ----------
    W : ndarray, shape (N, n, n)
        Matrices, expected symmetric positive definite.
    b : ndarray, shape (N, n) or (n,)
        Right-hand sides (one shared vector is broadcast).

    Returns
    -------
    v : ndarray, shape (N, n)
        Solutions; undefined when `ok` is False.
    ok : bool
        False if some ``W_i`` is not positive definite, is numerically
        singular (condition number above about 1e14) or a value is not
        finite.
    """
    if _cholesky is None:  # pragma: no cover
        if not spd_check(W):
            return np.empty(W.shape[:-1]), False
        v = np.linalg.solve(W, np.broadcast_to(b, W.shape[:-1])[..., None])[..., 0]
        return v, all_finite(v)
    v = _certified_solve(W, b)
    if v is None:
        return np.empty(W.shape[:-1]), False
    return v, all_finite(v)


# One error state for both gufuncs, set by the decorator: entering a
# ``with np.errstate(...)`` block costs about as much as the solve itself.
@np.errstate(invalid="ignore", divide="ignore", over="ignore")
def _certified_solve(W: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """``W_i^-1 b_i`` if the Cholesky factors certify every ``W_i``, else None.

    The factor only certifies W; the solve itself is an LU of the full W,
    which also catches a NaN in its upper triangle.
    """
    if not _pivots_ok(_cholesky(W)):
        return None
    return _solve1(W, b)  # the gufunc broadcasts a shared b over the batch


def solve_trusted(W: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``W_i v_i = b_i`` for matrices known to be well-conditioned SPD.

    No factorisation test and no error-state handling: the caller knows,
    e.g. from a certificate, that every ``W_i`` is positive definite. The
    result should still be checked for finiteness.
    """
    if _solve1 is None:  # pragma: no cover
        return np.linalg.solve(W, np.broadcast_to(b, W.shape[:-1])[..., None])[..., 0]
    return _solve1(W, b)


def spd_inverse(W: np.ndarray) -> np.ndarray:
    """Inverses of a batch of matrices already checked by :func:`spd_check`."""
    if _inv is None:  # pragma: no cover
        return np.linalg.inv(W)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        return _inv(W)


def solve(A: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """Solve one dense system ``A x = b``; None if it is singular or not finite."""
    if _solve1 is None:  # pragma: no cover
        try:
            x = np.linalg.solve(A, b)
        except np.linalg.LinAlgError:
            return None
    else:
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            x = _solve1(A, b)
    return x if all_finite(x) else None
