"""Every registered form, extension and domain kind goes through every layer.

For each kind a small system is synthesised, the certificate written and
read back, verified from the file, the module generated and imported, and
(where the form has a controller) the runtime controller run from it. A new
kind without a case here fails :func:`test_every_kind_has_a_case`: a kind
that skips a layer cannot land unnoticed.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from sosccm import Ball, Box, SemialgebraicSet
from sosccm.ccm import System, synthesize
from sosccm.ccm.extensions import synthesis_extensions
from sosccm.certificate import load_certificate, save_certificate
from sosccm.certificate.domains import kinds
from sosccm.certificate.extensions import extensions
from sosccm.certificate.forms import forms
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.runtime import CCMController
from sosccm.verify import check

X1, X2 = sp.symbols("x1 x2")
CUBIC = [-X1 + X2, -(X1**3) - X2]
DOMAINS = {
    "box": lambda: Box([X1, X2], [-1, -1], [1, 1]),
    "ellipsoid": lambda: Ball([X1, X2], [0, 0], 1),
    "semialgebraic": lambda: SemialgebraicSet(
        [X1, X2], [1 - X1**2, 1 - X2**2], center=[0, 0], halfwidth=[1, 1]
    ),
    "global": lambda: None,
}


R2 = X1**2 + X2**2
HOPF = [X1 - X2 - X1 * R2, X1 + X2 - X2 * R2]


def ANNULUS():
    return SemialgebraicSet(
        [X1, X2],
        [R2 - sp.Rational(16, 25), sp.Rational(36, 25) - R2],
        center=[0, 0],
        halfwidth=[1.2, 1.2],
    )


def _system(domain=None, inputs=True) -> System:
    if inputs:
        return System([X1, X2], ["u"], CUBIC, [[0], [1]], domain=domain, name="rt")
    return System([X1, X2], [], [-X1 - X1**3 + X2, -X1 - X2], domain=domain, name="rt")


# form -> (system, options): the smallest program that exercises it.
FORMS = {
    "rho": lambda: (_system(Box([X1, X2], [-1, -1], [1, 1])), {"degree": 2}),
    "bperp": lambda: (_system(Box([X1, X2], [-1, -1], [1, 1])), {"degree": 2, "form": "bperp"}),
    "analysis": lambda: (_system(Ball([X1, X2], [0, 0], 2), inputs=False), {"degree": 2}),
    "guaranteed_cost": lambda: (
        System([X1, X2], ["u"], [X2, -X1 - X2], [[0], [1]], name="rt"),
        {"degree": 0, "objective": "guaranteed_cost", "cost": (np.eye(2), np.eye(1)), "eps": 1e-6},
    ),
    # The Hopf oscillator's unit-circle limit cycle, on the annulus 0.8 <= |x| <= 1.2.
    "transverse": lambda: (
        System([X1, X2], [], HOPF, [], domain=ANNULUS(), name="rt"),
        {"degree": 0, "rho_degree": 0, "lam": 0.1, "multiplier_degree": 4, "form": "transverse"},
    ),
}
# extension -> (system, options).
EXTENSIONS: dict = {
    "tube": lambda: (
        System(
            [X1, X2],
            ["u"],
            CUBIC,
            [[0], [1]],
            Bw=[[0], [1]],
            domain=Box([X1, X2], [-1, -1], [1, 1]),
            name="rt",
        ),
        {"degree": 2, "extensions": {"tube": {}}},
    ),
    "invariant": lambda: (
        System([X1, X2], [], HOPF, [], domain=ANNULUS(), name="rt"),
        {
            **FORMS["transverse"]()[1],
            "extensions": {
                "invariant": {"V": R2, "inner": sp.Rational(16, 25), "outer": sp.Rational(36, 25)}
            },
        },
    ),
    "explicit": lambda: (
        _system(Box([X1, X2], [-1, -1], [1, 1])),
        {"degree": 2, "extensions": {"explicit": {"degree": 3, "lambda": 0.5}}},
    ),
    # A pendulum with the true sin: the remainder extension switches itself on.
    "remainder": lambda: (
        System(
            [X1, X2],
            ["u"],
            [X2, -sp.sin(X1) - X2],
            [[0], [1]],
            domain=Box([X1, X2], [-1, -1], [1, 1]),
        ),
        {"degree": 2},
    ),
}


def test_every_kind_has_a_case():
    assert set(forms()) == set(FORMS), "add a round-trip case for each form"
    assert set(kinds()) == set(DOMAINS), "add a round-trip case for each domain kind"
    assert set(extensions()) == set(EXTENSIONS) == set(synthesis_extensions()), (
        "add a round-trip case for each extension (and all three of its modules)"
    )


def _round_trip(system, options, tmp_path):
    result = synthesize(system, **options)
    assert result.verified, result.message
    path = tmp_path / "rt.cert.json"
    save_certificate(result.certificate, path)
    cert = load_certificate(path, check_sha256=True)
    report = check(path)
    assert report.proved, report.message
    module = load_metric_module(write_metric_module(cert, tmp_path, report))
    assert module.VERIFIED is True and module.FORM == cert.form
    x = np.asarray(module.DOMAIN_BOX, float).mean(axis=0)
    if not module.in_domain(x):  # an annulus: its witness point instead
        x = np.array([float(v) for v in cert.domain.witness()])
    assert module.in_domain(x)
    C = module.condition_matrix(x[None, :])
    assert np.linalg.eigvalsh(C).max() <= -0.99 * module.EPS  # the certified inequality
    for mode in module.CONTROLLER_MODES:
        u = CCMController(module, mode=mode).control(x + 0.05, x, np.zeros(module.NINPUTS))
        assert u.shape == (module.NINPUTS,) and np.all(np.isfinite(u))
    return cert


@pytest.mark.parametrize("name", sorted(FORMS))
def test_form_round_trip(name, tmp_path):
    system, options = FORMS[name]()
    cert = _round_trip(system, options, tmp_path)
    assert cert.form == name


@pytest.mark.parametrize("kind", sorted(DOMAINS))
def test_domain_round_trip(kind, tmp_path):
    domain = DOMAINS[kind]()
    if domain is None:
        # The cubic system has no global CCM; the double integrator has a constant one.
        system = System([X1, X2], ["u"], [X2, 0], [[0], [1]], name="rt")
        cert = _round_trip(system, {"degree": 0}, tmp_path)
    else:
        cert = _round_trip(_system(domain), {"degree": 2}, tmp_path)
    assert cert.domain.kind == kind


@pytest.mark.parametrize(
    "name",
    sorted(EXTENSIONS)
    or [pytest.param(None, marks=pytest.mark.skip(reason="no extension is registered yet"))],
)
def test_extension_round_trip(name, tmp_path):
    system, options = EXTENSIONS[name]()
    cert = _round_trip(system, options, tmp_path)
    assert name in cert.extensions
