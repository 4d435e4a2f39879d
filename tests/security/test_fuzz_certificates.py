"""Fuzz: proved certificates mutated field by field, then ``sosccm verify``.

Each example takes one of the proved certificates of every kind
(``conftest.py``), changes one thing (a leaf scaled, shifted, retyped or
replaced by a hostile value; a key deleted; a list item deleted,
duplicated or added), usually recomputes the hash as an attacker would,
and runs ``sosccm verify`` in-process. Whatever the file, the verifier must
answer with exit 0, 1 or 2 (never 3, an internal error) within
``CASE_LIMIT`` seconds.

A changed claim that is false must never exit 0. The oracle is a sampled
counterexample that shares nothing with the proof: the mutated file is
read, every condition matrix ``P(x)`` it claims PSD (less its margin) is
evaluated in floats at points of its own domain, and a clearly negative
eigenvalue shows the claim false. Where sampling finds none, the claim may
be true (a weaker rate, say) and either answer is allowed.

Bounded for CI: a fixed number of derandomised examples, well under a
minute in all.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import tempfile
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from sosccm.certificate.codec import from_document
from sosccm.certificate.model import hash_document
from sosccm.cli import main
from sosccm.verify.conditions import condition_matrices

CASE_LIMIT = 10.0  # seconds
KINDS = [
    "rho_global",
    "rho_box",
    "bperp_box",
    "guaranteed_cost",
    "analysis_ball",
    "semialgebraic",
    "tube",
    "explicit",
    "remainder",
    "transverse",
]
SAMPLES = 300
# Top-level keys that hold the claim or the model it is about.
CLAIM_KEYS = ("system", "domain", "metric", "extensions")
# A claim is refuted by an eigenvalue below -REFUTE * (1 + |P(x)|): far
# beyond the rounding of evaluating exact polynomials in floats.
REFUTE = 1e-7

# Raw JSON put in place of a marker string after dumping.
RAW = {
    '"@int@"': "1" * 5_000,
    '"@deep@"': "[" * 20_000 + "]" * 20_000,
    '"@float@"': "1e999999",
}
HOSTILE = st.sampled_from(
    [
        None,
        True,
        False,
        0,
        -1,
        2**63,
        -(2**63),
        2**200,
        1e300,
        [],
        {},
        [[]],
        "",
        "x",
        "nan",
        "inf",
        "-inf",
        "1/0",
        "0/0",
        "1e1000000000",
        "1e-1000000000",
        "0x10",
        "1_000",
        " 1",
        "１",
        "1" * 5_000,
        "9" * 400 + "/" + "7" * 400,
        "a" * 10_000,
        "x1\x00",
        "\ud800",
        *RAW,
    ]
)
FACTORS = st.sampled_from(
    [0, -1, 2, 10, Fraction(1, 2), Fraction(1, 10), 1 + Fraction(1, 10**6), 10**30]
)
SHIFTS = st.sampled_from([1, -1, 1000, -1000, Fraction(1, 10**9)])


def _leaves(doc: Any, path: tuple = ()) -> list[tuple]:
    """Key paths of every leaf and every container (deletions apply to both)."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for key, value in items:
        if key == "sha256":
            continue
        out.append((*path, key))
        if isinstance(value, dict | list):
            out += _leaves(value, (*path, key))
    return out


def _get(doc: Any, path: tuple) -> Any:
    for key in path:
        doc = doc[key]
    return doc


def _number(value: Any) -> Fraction | None:
    if isinstance(value, bool):
        return None
    try:
        return Fraction(value)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        return None


def _written(value: Fraction, like: Any) -> Any:
    """A changed number written as the certificate writes numbers (JSON strings)."""
    if isinstance(like, int) and value.denominator == 1:
        return int(value)
    if value.denominator == 1 or _two_five(value.denominator):
        return str(value.numerator / value.denominator) if abs(value) < 1e15 else str(value)
    return f"{value.numerator}/{value.denominator}"


def _two_five(q: int) -> bool:
    for p in (2, 5):
        while q % p == 0:
            q //= p
    return q == 1


@st.composite
def mutations(draw, documents: dict[str, dict]) -> tuple[str, dict, str]:
    """(kind, mutated document, label of the mutation)."""
    kind = draw(st.sampled_from(KINDS))
    doc = copy.deepcopy(documents[kind])
    every = _leaves(doc)
    claims = [p for p in every if p[0] in CLAIM_KEYS]
    numbers = [p for p in claims if _number(_get(doc, p)) is not None]
    # Mostly a claim or model field (a number of one, often): most leaves
    # are Gram entries, and a changed claim is where a false proof would be.
    path = draw(st.sampled_from(numbers) | st.sampled_from(claims) | st.sampled_from(every))
    parent, key = _get(doc, path[:-1]), path[-1]
    value = parent[key]
    number = _number(value)
    ops = ["hostile", "delete"]
    if number is not None:
        ops += ["scale", "shift"] * 3
    if isinstance(value, list) and value:
        ops += ["drop_item", "repeat_item", "append_item"]
    op = draw(st.sampled_from(ops))
    if op == "scale":
        parent[key] = _written(number * draw(FACTORS), value)
    elif op == "shift":
        parent[key] = _written(number + draw(SHIFTS), value)
    elif op == "hostile":
        parent[key] = draw(HOSTILE)
    elif op == "delete":
        del parent[key]
    elif op == "drop_item":
        del value[draw(st.integers(0, len(value) - 1))]
    elif op == "repeat_item":
        value.append(copy.deepcopy(value[draw(st.integers(0, len(value) - 1))]))
    else:
        value.append(draw(HOSTILE))
    if draw(st.integers(0, 9)) > 0:  # usually rehashed, as an attacker would
        with contextlib.suppress(Exception):
            doc["sha256"] = hash_document(doc)
    label = ".".join(map(str, path))
    return kind, doc, f"{op} {label}"


def _dump(doc: dict) -> str:
    text = json.dumps(doc, ensure_ascii=True)
    for marker, raw in RAW.items():
        text = text.replace(marker, raw)
    return text


def _evaluate(p: dict, points: np.ndarray) -> np.ndarray:
    out = np.zeros(points.shape[0])
    for exponents, c in p.items():
        out += float(c) * np.prod(points ** np.asarray(exponents, dtype=float), axis=1)
    return out


def refuted(doc: dict) -> str | None:
    """A sampled point where the document's own claim fails, or None.

    Reads the claim, not the proof: ``T0' (P(x) - margin I) T0 >= 0`` for
    every condition, with ``T0 = I`` (any invertible congruence states the
    same claim) or, for the B-perp form, a basis of the null space of B'.
    """
    try:
        cert = from_document(doc)
        matrices = condition_matrices(cert)
        points = cert.domain.sample(SAMPLES, np.random.default_rng(0))
    except Exception:  # an unreadable claim is nothing to refute
        return None
    points = points[cert.domain.contains(points)] if len(points) else points
    for c in cert.constraints:
        P = matrices.get(c.condition)
        margin = cert.margin(c.condition)
        if P is None or margin is None:
            continue
        T0 = _claim_congruence(cert, c)
        values = np.stack(
            [np.stack([_evaluate(e, points) for e in row], axis=-1) for row in P], axis=-2
        )
        values = values - float(margin) * np.eye(len(P))
        reduced = T0.T @ values @ T0
        lowest = np.linalg.eigvalsh(0.5 * (reduced + np.swapaxes(reduced, -1, -2)))[:, 0]
        scale = 1.0 + np.abs(values).max(axis=(-1, -2))
        bad = np.flatnonzero(lowest < -REFUTE * scale)
        if bad.size:
            return f"{c.condition} fails at {points[bad[0]]}: eigenvalue {lowest[bad[0]]:.3g}"
    return None


def _claim_congruence(cert, c) -> np.ndarray:
    n = len(c.congruence)
    if cert.form != "bperp" or c.condition != "contraction":
        return np.eye(n)
    B = np.array([[float(sum(p.coefficients, Fraction(0))) for p in row] for row in cert.B])
    _, s, vt = np.linalg.svd(B.T)
    rank = int((s > 1e-12 * max(s.max(initial=0.0), 1.0)).sum())
    return vt[rank:].T


@given(data=st.data())
@settings(
    max_examples=400,
    deadline=None,  # the hang guard below is explicit
    derandomize=True,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.function_scoped_fixture,
    ],
)
def test_mutated_certificates_are_never_falsely_proved(certificate_documents, data):
    kind, doc, label = data.draw(mutations(certificate_documents))
    with tempfile.TemporaryDirectory() as folder:
        source = Path(folder) / "cert.json"
        source.write_text(_dump(doc), encoding="utf-8")
        stderr = io.StringIO()
        start = time.perf_counter()
        with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
            status = main(["verify", str(source)])
        elapsed = time.perf_counter() - start
        event(f"exit status {status}")
        assert status in (0, 1, 2), (kind, label, stderr.getvalue()[-500:])
        assert elapsed < CASE_LIMIT, (kind, label, f"{elapsed:.1f} s")
        if status == 0:
            counterexample = refuted(doc)
            assert counterexample is None, (kind, label, counterexample)
            event(
                f"proved after {label.split()[0]} of a {'claim' if label.split()[1].split('.')[0] in CLAIM_KEYS else 'non-claim'} field"
            )


def test_the_oracle_refutes_a_false_claim(certificate_documents):
    # The oracle must be able to fail: lambda 1000 is false for the box metric.
    doc = copy.deepcopy(certificate_documents["rho_box"])
    assert refuted(doc) is None
    doc["metric"]["lambda"] = "1000"
    assert refuted(doc) is not None


def test_raw_markers_are_valid_substitutions():
    assert math.isinf(json.loads(_dump({"a": "@float@"}))["a"])
