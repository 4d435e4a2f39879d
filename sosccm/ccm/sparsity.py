"""A sparsity pattern of the metric W (option ``metric.sparsity``).

Two spellings, one key each:

* ``{"bandwidth": k}``: ``W_ij = 0`` whenever ``|i - j| > k`` (state order);
  ``k = 0`` is a diagonal W.
* ``{"zeros": [[a, b], ...]}``: the listed entries (state names, ``a != b``)
  are structurally zero, with their symmetric partners.

A metric restricted to a pattern is a CCM candidate like any other: the
search is over a subspace of the metrics, so a proved result is a proved
CCM, and a failure says nothing about the full W. The pattern is what lets
a chordal decomposition of the conditions (``metric.chordal``,
:mod:`sosccm.sos.chordal`) cut the Gram blocks: with a full W every
condition matrix is dense.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import OptionError
from .system import System

__all__ = ["resolve_sparsity", "zero_pairs"]

KEYS = ("bandwidth", "zeros")


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {value}"
    if isinstance(value, Mapping):
        return "a mapping"
    if isinstance(value, str):
        return f"string {value[:60]!r}"
    if isinstance(value, Sequence):
        return "a list"
    return f"{type(value).__name__} {repr(value)[:60]}"


def resolve_sparsity(value: Any, system: System) -> dict[str, Any] | None:
    """Validate ``metric.sparsity`` for `system`.

    Returns
    -------
    dict or None
        ``{"bandwidth": int}`` or ``{"zeros": [[a, b], ...]}`` (each pair
        once, ``a`` before ``b`` in state order, sorted); None for no pattern.

    Raises
    ------
    OptionError
        Naming ``sparsity``, ``sparsity.bandwidth`` or ``sparsity.zeros[i]``.
    """
    if value is None:
        return None
    if not isinstance(value, Mapping):
        raise OptionError(
            "sparsity", f"expected a mapping with bandwidth or zeros, got {_describe(value)}"
        )
    keys = [str(k) for k in value]
    unknown = [k for k in keys if k not in KEYS]
    if unknown or len(keys) != 1:
        raise OptionError(
            "sparsity", f"give exactly one of bandwidth, zeros; got {', '.join(keys) or 'nothing'}"
        )
    n = system.nstates
    if "bandwidth" in value:
        k = value["bandwidth"]
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < max(n, 1):
            raise OptionError(
                "sparsity.bandwidth", f"expected an integer 0..{n - 1}, got {_describe(k)}"
            )
        return {"bandwidth": int(k)}
    zeros = value["zeros"]
    if isinstance(zeros, str | Mapping) or not isinstance(zeros, Sequence):
        raise OptionError(
            "sparsity.zeros", f"expected a list of [a, b] pairs, got {_describe(zeros)}"
        )
    if len(zeros) > n * (n - 1) // 2:
        raise OptionError("sparsity.zeros", f"at most {n * (n - 1) // 2} pairs for {n} states")
    states = system.states
    pairs = set()
    for i, pair in enumerate(zeros):
        where = f"sparsity.zeros[{i}]"
        if isinstance(pair, str | Mapping) or not isinstance(pair, Sequence) or len(pair) != 2:
            raise OptionError(
                where, f"expected a pair [a, b] of state names, got {_describe(pair)}"
            )
        names = [p for p in pair if isinstance(p, str) and p in states]
        if len(names) != 2:
            raise OptionError(
                where, f"names must be states ({', '.join(states)}), got {_describe(list(pair))}"
            )
        a, b = sorted(states.index(p) for p in names)
        if a == b:
            raise OptionError(
                where, "a diagonal entry of W cannot be zero (W is positive definite)"
            )
        pairs.add((a, b))
    return {"zeros": [[states[a], states[b]] for a, b in sorted(pairs)]}


def zero_pairs(sparsity: Mapping[str, Any] | None, states: Sequence[str]) -> set[tuple[int, int]]:
    """The structurally zero entries ``(i, j)``, ``i < j``, of a resolved pattern."""
    if not sparsity:
        return set()
    n = len(states)
    if "bandwidth" in sparsity:
        k = sparsity["bandwidth"]
        return {(i, j) for i in range(n) for j in range(i + 1, n) if j - i > k}
    idx = {s: i for i, s in enumerate(states)}
    return {tuple(sorted((idx[a], idx[b]))) for a, b in sparsity["zeros"]}
