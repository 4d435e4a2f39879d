"""Argument and metric-module checks and lookups shared by the runtime modules.

The runtime is copied next to generated metric modules into other projects,
so it cannot use ``sosccm._validate``; this module is its small stand-in.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "as_vector",
    "check_metric",
    "module_verified",
    "planned",
    "supported_modes",
    "unsupported_mode",
]

_REQUIRED = ("NSTATES", "NINPUTS", "LAMBDA", "W", "dW_dx", "f", "B", "in_domain")


def as_vector(value: Any, size: int, name: str) -> np.ndarray:
    """Convert `value` to a finite float vector of shape ``(size,)``.

    Parameters
    ----------
    value : array_like
        The argument to check.
    size : int
        Expected length.
    name : str
        Argument name used in the error message.

    Returns
    -------
    ndarray, shape (size,)
        A scalar is accepted when `size` is 1 (one state, or one input).

    Raises
    ------
    ValueError
        If `value` is complex (even with zero imaginary parts: numpy's cast
        to float would silently drop them), the shape is not ``(size,)`` or
        an entry is NaN or infinite.
    """
    try:
        arr = np.asarray(value)
        real = arr.dtype.kind != "c"
        if real:
            arr = arr.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real array of shape ({size},): {exc}") from None
    if not real:
        raise ValueError(f"{name} must be real, found complex values (dtype {arr.dtype})")
    if arr.shape == () and size == 1:
        arr = arr.reshape(1)  # a scalar is the vector of a single state or input
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), found shape {arr.shape}")
    # A sum propagates NaN/inf (a Python sum of a short list is cheaper than
    # a numpy reduction); only when it is not finite (or overflows, for
    # entries near 1e308) is the entry-wise test needed.
    if not math.isfinite(sum(arr.tolist())) and not np.isfinite(arr).all():
        bad = np.flatnonzero(~np.isfinite(arr)).tolist()
        raise ValueError(f"{name} must be finite, found NaN or inf at index {bad}")
    return arr


def check_metric(metric: Any, require_inputs: bool = True) -> tuple[int, int]:
    """Check that `metric` provides the generated-module interface.

    Only the presence and basic consistency of the names the runtime uses
    are checked (see ``docs/metric_module.md``); the values are trusted.

    Parameters
    ----------
    metric : module or object
        A generated metric module or any object with the same attributes.
    require_inputs : bool, optional
        Whether the system must have inputs (a controller needs them; a
        simulation of a contracting autonomous system does not).

    Returns
    -------
    nstates, ninputs : int

    Raises
    ------
    TypeError
        If a required attribute is missing.
    ValueError
        If ``NSTATES``, ``NINPUTS`` or ``LAMBDA`` are invalid.
    """
    missing = [name for name in _REQUIRED if not hasattr(metric, name)]
    if missing:
        raise TypeError(f"metric is missing required attribute(s) {missing} (see metric_module.md)")
    n, m = int(metric.NSTATES), int(metric.NINPUTS)
    if n < 1 or m < int(require_inputs):
        need = "positive" if require_inputs else "non-negative"
        raise ValueError(
            f"metric has NSTATES={n}, NINPUTS={m}; NSTATES must be positive, NINPUTS {need}"
        )
    if any(mode != "min_norm" for mode in supported_modes(metric)) and not callable(
        getattr(metric, "rho", None)
    ):
        raise TypeError(f"metric supports {supported_modes(metric)} but has no rho function")
    gain = getattr(metric, "INPUT_GAIN", None)
    if gain is not None and np.shape(gain) != (m, m):
        raise TypeError(f"metric.INPUT_GAIN must have shape ({m}, {m}), found {np.shape(gain)}")
    lam = float(metric.LAMBDA)
    if not np.isfinite(lam) or lam < 0:
        raise ValueError(f"metric.LAMBDA must be finite and non-negative, found {lam}")
    return n, m


def module_verified(metric: Any) -> bool:
    """Whether `metric` says it is a verified module whose file is intact.

    ``VERIFIED is True`` (the certificate was proved when the module was
    generated) and ``INTEGRITY_OK`` not False (a generated module's check of
    its own source on import; a generated module already sets ``VERIFIED``
    False when it fails, so this second test only matters for a file whose
    ``VERIFIED`` was edited after the check). A module without
    ``INTEGRITY_OK`` (written by hand, or by an older sosccm) is judged by
    ``VERIFIED`` alone.
    """
    if getattr(metric, "VERIFIED", False) is not True:
        return False
    return getattr(metric, "INTEGRITY_OK", True) is True


def supported_modes(metric: Any) -> tuple[str, ...]:
    """The controller modes a metric supports: its ``CONTROLLER_MODES``.

    A module without the constant (written by hand) supports every mode when
    it has a ``rho`` function and the min-norm mode otherwise.
    """
    modes = getattr(metric, "CONTROLLER_MODES", None)
    if modes is not None:
        return tuple(str(mode) for mode in modes)
    if callable(getattr(metric, "rho", None)):
        return ("geodesic", "line", "min_norm")
    return ("min_norm",)


def unsupported_mode(metric: Any, mode: str) -> str:
    """One line saying why `metric` does not support controller `mode`, and what it supports.

    The path-integral modes ("geodesic", "line") integrate ``-1/2 rho B' M
    gamma_s``: they need a certified multiplier ``rho(x)`` that works for
    every input, which takes ``dW/dx B = 0`` on all of W (form rho). A
    B-perp metric certifies no rho, and its W may vary along the input
    directions outside ``Bperp' W Bperp``; its min-norm mode needs only the
    CCM property (docs/system-file.md, "W and the actuated states").
    """
    modes = supported_modes(metric)
    form = getattr(metric, "FORM", "?")
    if mode in ("geodesic", "line") and not callable(getattr(metric, "rho", None)):
        why = (
            "its path integral -1/2 int rho B' M gamma_s needs a certified multiplier rho "
            "and dW/dx B = 0 on all of W (form rho)"
        )
    elif mode == "explicit":
        why = "it carries no proved explicit feedback law (extension explicit)"
    else:
        why = "its certificate does not cover it"
    return (
        f"mode={mode!r} is not supported by this metric (FORM {form!r}): {why}; "
        f"it supports {', '.join(modes) or 'no controller'}"
    )


def planned(metric: Any, name: str, count: int) -> Any:
    """``metric.plan(name, count)``, or ``metric.<name>`` if the module cannot plan it.

    A plan (``docs/metric_module.md``) returns views of its workspace that
    its next call overwrites; callers that keep a result copy it.
    """
    planner = getattr(metric, "plan", None)
    if callable(planner):
        try:
            return planner(name, count)
        except ValueError:
            pass
    return getattr(metric, name)
