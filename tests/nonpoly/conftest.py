"""Shared models of the trigonometric examples: PVTOL's drift and the pendulum."""

from fractions import Fraction

import numpy as np
import pytest
import sympy

from sosccm.expression import (
    parse_analytic_expression,
    parse_constant,
    parse_parameters,
    rational_enclosure,
)

PVTOL_STATES = ("x", "z", "phi", "vx", "vz", "phidot")
PVTOL_F = (
    "vx*cos(phi) - vz*sin(phi)",
    "vx*sin(phi) + vz*cos(phi)",
    "phidot",
    "phidot*vz - g*sin(phi)",
    "-phidot*vx - g*cos(phi)",
    "0",
)


def outward_box(bounds):
    """Exact rational box containing the written one (pi rounded outward)."""
    box = []
    for lo_text, hi_text in bounds:
        lo, _ = rational_enclosure(parse_constant(lo_text, "lo"), "lo")
        _, hi = rational_enclosure(parse_constant(hi_text, "hi"), "hi")
        box.append((lo, hi))
    return box


def parse_system(states, texts, parameters):
    symbols = {name: sympy.Symbol(name) for name in states}
    params = parse_parameters(parameters)
    f = [
        parse_analytic_expression(t, symbols, f"dynamics.{s}", parameters=params).expr
        for s, t in zip(states, texts, strict=True)
    ]
    return f, [symbols[s] for s in states]


@pytest.fixture(scope="session")
def pvtol():
    f, symbols = parse_system(PVTOL_STATES, PVTOL_F, {"g": 9.81})
    box = outward_box(
        [("-5", "5"), ("-5", "5"), ("-pi/3", "pi/3"), ("-2", "2"), ("-1", "1"), ("-pi/3", "pi/3")]
    )
    return f, symbols, box


@pytest.fixture(scope="session")
def pendulum():
    f, symbols = parse_system(("th", "w"), ("w", "-sin(th) - w/10"), {})
    return f, symbols, [(Fraction(-5, 2), Fraction(5, 2)), (Fraction(-3), Fraction(3))]


@pytest.fixture(scope="session")
def pvtol_model(pvtol):
    from sosccm.ccm.remainder import polynomial_model

    f, symbols, box = pvtol
    return polynomial_model(f, symbols, box, degree=4)


@pytest.fixture(scope="session")
def pendulum_model(pendulum):
    from sosccm.ccm.remainder import polynomial_model

    f, symbols, box = pendulum
    return polynomial_model(f, symbols, box, degree=5)


@pytest.fixture
def proved_example(tmp_path, monkeypatch):
    """``proved_example(path, name)``: ``sosccm synth`` then ``sosccm verify`` on a shipped
    example (both must exit 0); returns its certificate and generated module."""
    from sosccm.certificate import load_certificate
    from sosccm.cli import main
    from sosccm.codegen import load_metric_module

    def run(example, name: str):
        monkeypatch.chdir(tmp_path)
        out = tmp_path / "out"
        assert main(["synth", str(example), "-o", str(out), "--quiet"]) == 0
        path = out / f"{name}.cert.json"
        assert main(["verify", str(path)]) == 0
        return load_certificate(path), load_metric_module(out / f"{name}_metric.py")

    return run


def track_under_envelope(module, reference, x0, tp):
    """Closed loop of the min-norm law on ``module.f`` (the true plant), 2 substeps per
    sample: it stays in the domain, its Riemannian energy under ``E(0) exp(-2 lambda t)``
    (continuous time gives <= 1; the hold adds a little) and falls below 1e-3 E(0)."""
    from sosccm.runtime import CCMController, simulate_tracking

    controller = CCMController(module, mode="min_norm")
    run = simulate_tracking(module, controller, reference, x0, tp, substeps=2)
    E = run.energies
    ratio = E / (E[0] * np.exp(-2 * module.LAMBDA * tp))
    assert np.all(module.in_domain(run.states))
    assert ratio.max() < 1.02
    assert E[-1] < 1e-3 * E[0]
    return run


@pytest.fixture(scope="session")
def tracks_under_envelope():
    """:func:`track_under_envelope` for the example tests."""
    return track_under_envelope
