"""Certificates of every kind, synthesised once per test session.

The security tests tamper with real certificates, not hand-made ones, so
that every field the synthesis writes is exercised.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import sympy as sp

from sosccm import Ball, Box, SemialgebraicSet
from sosccm.ccm import System, synthesize
from sosccm.certificate import Certificate
from sosccm.certificate.model import plain

X1, X2 = sp.symbols("x1 x2")


def _document(result) -> dict:
    assert result.verified, result.message
    cert: Certificate = result.certificate
    return plain(cert.to_dict(with_sha256=True))


def _systems() -> dict[str, tuple[System, dict]]:
    box = Box([X1, X2], [-1, -1], [1, 1])
    cubic = [-X1 + X2, -(X1**3) - X2]
    r2 = X1**2 + X2**2
    inner, outer = sp.Rational(16, 25), sp.Rational(36, 25)
    annulus = SemialgebraicSet(
        [X1, X2], [r2 - inner, outer - r2], center=[0, 0], halfwidth=[1.2, 1.2]
    )
    return {
        "rho_global": (
            System([X1, X2], ["u"], [X2, 0], [[0], [1]], name="di"),
            {"degree": 0, "rho_degree": 0, "objective": "condition"},
        ),
        "rho_box": (
            System([X1, X2], ["u"], cubic, [[0], [1]], domain=box, name="cubic_box"),
            {"degree": 2, "rho_degree": 2, "objective": "condition"},
        ),
        "bperp_box": (
            System([X1, X2], ["u"], cubic, [[0], [1]], domain=box, name="cubic_bperp"),
            {"degree": 2, "form": "bperp", "objective": "feasibility"},
        ),
        "guaranteed_cost": (
            System([X1, X2], ["u"], [X2, -X1 - X2], [[0], [1]], name="lq"),
            {
                "degree": 0,
                "objective": "guaranteed_cost",
                "cost": (np.eye(2), np.array([[1.0]])),
                "eps": 1e-6,
            },
        ),
        "analysis_ball": (
            System(
                [X1, X2],
                [],
                [-X1 - X1**3 + X2, -X1 - X2],
                domain=Ball([X1, X2], [0, 0], 2),
                name="no_input",
            ),
            {"degree": 2, "form": "bperp"},
        ),
        "semialgebraic": (
            System(
                [X1, X2],
                ["u"],
                cubic,
                [[0], [1]],
                domain=SemialgebraicSet(
                    [X1, X2], [1 - X1**2 - X2**2], center=[0, 0], halfwidth=[1, 1]
                ),
                name="cubic_disc",
            ),
            {"degree": 2, "rho_degree": 2, "objective": "feasibility"},
        ),
        # One certificate per extension, so every extension's fields are fuzzed,
        # bound into the hash and checked by the module's integrity test.
        "tube": (
            System(
                [X1, X2], ["u"], cubic, [[0], [1]], Bw=[[0], [1]], domain=box, name="cubic_tube"
            ),
            {"degree": 2, "extensions": {"tube": {}}},
        ),
        "explicit": (
            System([X1, X2], ["u"], cubic, [[0], [1]], domain=box, name="cubic_explicit"),
            {"degree": 2, "extensions": {"explicit": {"degree": 3, "lambda": 0.5}}},
        ),
        "remainder": (
            System(
                [X1, X2],
                ["u"],
                [X2, sp.sin(X1) - X2 / 10],
                [[0], [1]],
                domain=box,
                fit_degree=4,
                name="pendulum_true",
            ),
            {"degree": 2, "rho_degree": 2},
        ),
        "transverse": (
            System(
                [X1, X2],
                [],
                [X1 - X2 - X1 * r2, X1 + X2 - X2 * r2],
                [],
                domain=annulus,
                name="hopf",
            ),
            {
                "form": "transverse",
                "degree": 0,
                "rho_degree": 0,
                "lam": 0.1,
                "multiplier_degree": 4,
                "extensions": {"invariant": {"V": r2, "inner": inner, "outer": outer}},
            },
        ),
    }


@pytest.fixture(scope="session")
def certificate_documents() -> dict[str, dict]:
    """JSON documents of proved certificates, one per certificate kind."""
    out = {}
    for kind, (system, options) in _systems().items():
        out[kind] = _document(synthesize(system, **{"lam": 0.5, **options}))
    return out


@pytest.fixture
def documents(certificate_documents) -> dict[str, dict]:
    """Fresh deep copies of :func:`certificate_documents` (safe to edit)."""
    return copy.deepcopy(certificate_documents)
