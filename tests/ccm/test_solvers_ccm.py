"""CCM synthesis on every advertised back end: SCS (always installed), MOSEK (optional)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from sosccm.ccm import System, synthesize
from sosccm.ccm.options import CCMOptions
from sosccm.sos.solvers import installed_sdp_solvers
from sosccm.systemfile import apply_overrides, load_system_file
from sosccm.verify import check

x1, x2 = sp.symbols("x1 x2")
EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "systems"


def double_integrator() -> System:
    return System([x1, x2], ["u"], [x2, 0], [[0], [1]], name="double_integrator")


def synth(solver: str):
    # The shipped example: constant W and rho, rate 0.5, minimum condition number.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SCS warns about inaccurate intermediate solves
        return synthesize(
            double_integrator(),
            solver=solver,
            degree=0,
            rho_degree=0,
            lam=0.5,
            objective="condition",
        )


@pytest.fixture(scope="module")
def clarabel_result():
    result = synth("clarabel")
    assert result.verified, result.message
    return result


def check_against_clarabel(result, reference) -> None:
    assert result.verified, result.message
    assert check(result.certificate).proved  # the independent verifier, once more
    # Both prove a small back-off from the same optimum (measured: Clarabel
    # 2.6215, SCS 2.6287, a slack of 0.27% more).
    assert result.condition_number == pytest.approx(reference.condition_number, rel=1e-2)
    assert result.condition_number >= reference.condition_number * (1 - 1e-3)
    W = result.W.evaluate(np.zeros(2))
    A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    rho = float(result.rho.evaluate(np.zeros(2)))
    lmi = A @ W + W @ A.T - rho * B @ B.T + 2 * 0.5 * W
    assert np.linalg.eigvalsh(lmi).max() < 0


def test_scs_synthesises_a_verified_metric(clarabel_result):
    result = synth("scs")
    # The proof decides: a back-off candidate SCS calls inaccurate is kept when proved.
    assert result.verified and result.solver["status"] in ("optimal", "optimal_inaccurate")
    check_against_clarabel(result, clarabel_result)


def test_scs_is_an_installed_sdp_solver():
    assert installed_sdp_solvers()[:2] == ["clarabel", "scs"]


def test_mosek_synthesises_a_verified_metric(clarabel_result):
    pytest.importorskip("mosek", reason="MOSEK is an optional solver (pip install mosek, licence)")
    check_against_clarabel(synth("mosek"), clarabel_result)


def synth_example(name: str, solver: str):
    """The shipped example file with only the solver replaced."""
    spec = apply_overrides(
        load_system_file(EXAMPLES / f"{name}.yaml"), [f"solver={{name: {solver}}}"]
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return synthesize(spec.to_system(), spec.to_options())


def test_scs_proves_the_metric_of_a_system_without_inputs():
    # A contraction metric on a disc (W of degree 2, objective condition).
    reference = synth_example("contraction_no_input", "clarabel")
    result = synth_example("contraction_no_input", "scs")
    assert reference.verified and result.verified, result.message
    assert result.condition_number == pytest.approx(reference.condition_number, rel=1e-4)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["van_der_pol", "pendulum"])
def test_scs_proves_the_examples_at_a_larger_back_off(name):
    # Measured 2026-12-21: SCS proves van der Pol at the 10% back-off and the
    # pendulum at 1% (condition 2.95 and 2.66 against Clarabel's 2.63 and 2.64).
    reference = synth_example(name, "clarabel")
    result = synth_example(name, "scs")
    assert result.verified, result.message
    assert reference.condition_number * (1 - 1e-3) <= result.condition_number
    assert result.condition_number <= 1.3 * reference.condition_number


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"solver": "ecos"}, r"^solver: solver 'ecos' cannot solve semidefinite programs"),
        ({"solver": "nope"}, r"^solver: unknown solver 'nope'"),
        (
            {"solver": "scs", "solver_options": {"write_data_filename": "/tmp/x"}},
            r"^solver\.write_data_filename: names a file",
        ),
        ({"solver": "clarabel", "solver_options": {"max_iter": 0}}, r"^solver\.max_iter: "),
    ],
)
def test_api_refuses_a_bad_solver_before_building(options, message):
    from sosccm.errors import OptionError

    # Refused by the options, before any program is built.
    with pytest.raises(OptionError, match=message):
        CCMOptions(**options).resolve(double_integrator())
    with pytest.raises(OptionError, match=message):
        synthesize(double_integrator(), degree=0, rho_degree=0, lam=0.5, **options)


def test_iteration_advice_names_the_solvers_setting():
    from sosccm.sos.solvers import solver_class

    assert solver_class("clarabel").ITERATION_SETTING in solver_class("clarabel").SETTINGS
    assert solver_class("scs").ITERATION_SETTING in solver_class("scs").SETTINGS
