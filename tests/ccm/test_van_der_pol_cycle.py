"""The van der Pol limit cycle (mu = 1), certified: examples/systems/van_der_pol_cycle.yaml.

The certificate proves transverse contraction on the region R of the file
and that R is compact, forward invariant and free of equilibria. The test
checks the proof, then the conclusion by simulation: the orbit (period
6.663) lies in R, and solutions from R stay in it and converge to it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sosccm.ccm import synthesize
from sosccm.codegen import load_metric_module, write_metric_module
from sosccm.systemfile import load_system_file
from sosccm.verify import check

EXAMPLE = Path(__file__).resolve().parents[2] / "examples/systems/van_der_pol_cycle.yaml"


def _vdp(t, s):
    return [s[1], (1 - s[0] ** 2) * s[1] - s[0]]


@pytest.mark.slow
def test_van_der_pol_cycle_is_certified_and_attracts(tmp_path):
    spec = load_system_file(EXAMPLE)
    result = synthesize(spec.to_system(), spec.to_options())
    assert result.verified, result.message
    report = check(result.certificate)
    assert report.proved
    assert {c.condition for c in report.constraints} >= {
        "contraction",
        "invariant_outer",
        "invariant_inner",
        "flow_nonzero",
        "sublevel_bounded",
    }
    module = load_metric_module(write_metric_module(result.certificate, tmp_path, report))
    # The orbit and its period.
    sol = solve_ivp(_vdp, (0, 60), [2.0, 0.0], rtol=1e-11, atol=1e-12, dense_output=True)
    t = np.linspace(40, 60, 200_001)
    y = sol.sol(t)[1]
    down = np.where((y[:-1] > 0) & (y[1:] <= 0))[0]
    period = np.diff(t[down]).mean()
    assert abs(period - 6.6633) < 2e-3
    orbit = sol.sol(np.linspace(t[down[0]], t[down[0]] + period, 40_000)).T
    assert np.all(module.in_domain(orbit))
    # Solutions from the region stay in it and converge to the orbit.
    rng = np.random.default_rng(3)
    box = np.asarray(module.DOMAIN_BOX, float)
    starts = rng.uniform(box[0], box[1], size=(4000, 2))
    starts = starts[module.in_domain(starts)][:6]
    assert len(starts) == 6
    for x0 in starts:
        s = solve_ivp(_vdp, (0, 40), x0, rtol=1e-10, atol=1e-12, dense_output=True)
        path = s.sol(np.linspace(0, 40, 800)).T
        assert np.all(module.in_domain(path))
        assert np.min(np.linalg.norm(orbit - path[-1], axis=1)) < 1e-3
