"""``metric.cone``: SDSOS/DSOS CCM searches, their proofs and their limits.

Measured on the cubic chain ``x_i' = -x_i - x_i^3 + x_{i+1}``, ``x_n' = u``
(global, W of degree 2, rho of degree 2, lambda 0.5): with 3 states all
three cones give a verified metric; with 4 states SOS and SDSOS do and the
DSOS program is infeasible, so the option really changes the program.
"""

from __future__ import annotations

import pytest
import sympy as sp

from sosccm.ccm import System, synthesize
from sosccm.ccm.options import CCMOptions
from sosccm.ccm.program import CCMProgram
from sosccm.certificate.codec import load_certificate, save_certificate
from sosccm.errors import OptionError
from sosccm.sos.solvers.clarabel import ClarabelSolver
from sosccm.systemfile import parse_system_dict
from sosccm.verify import check


def chain(n: int) -> System:
    """x_i' = -x_i - x_i^3 + x_{i+1} (i < n), x_n' = u."""
    x = sp.symbols(f"x1:{n + 1}")
    f = [-x[i] - x[i] ** 3 + x[i + 1] for i in range(n - 1)] + [0]
    return System(x, [sp.Symbol("u")], f, [[0]] * (n - 1) + [[1]], name=f"chain{n}")


OPTIONS = {"degree": 2, "rho_degree": 2, "lam": 0.5}


@pytest.mark.parametrize("cone", ["sdsos", "dsos"])
def test_certificate_of_each_cone_verifies_from_the_file(cone, tmp_path):
    result = synthesize(chain(3), cone=cone, **OPTIONS)
    assert result.verified, result.message
    assert result.certificate.solver["cone"] == cone
    path = tmp_path / f"chain3_{cone}.cert.json"
    save_certificate(result.certificate, path)
    assert load_certificate(path).solver["cone"] == cone
    report = check(path)
    assert report.proved, report.message


def test_dsos_is_infeasible_where_sos_and_sdsos_verify():
    system = chain(4)
    assert synthesize(system, cone="sos", **OPTIONS).verified
    assert synthesize(system, cone="sdsos", **OPTIONS).verified
    dsos = synthesize(system, cone="dsos", **OPTIONS)
    assert dsos.status == "infeasible"
    assert dsos.W is None


def test_the_program_uses_the_cone():
    system = chain(3)
    kinds = {}
    for cone in ("sos", "sdsos", "dsos"):
        ccm = CCMProgram(system, CCMOptions(cone=cone, **OPTIONS))
        kinds[cone] = {k for k, _ in ccm.program.compile().cones}
    assert "psd" in kinds["sos"] and "soc" not in kinds["sos"]
    assert "soc" in kinds["sdsos"] and "psd" not in kinds["sdsos"]
    assert kinds["dsos"] <= {"zero", "nonneg"}


def test_bad_cone_and_unsupported_solver_are_refused_before_building(monkeypatch):
    with pytest.raises(OptionError, match="cone"):
        CCMOptions(cone="psd", **OPTIONS).resolve(chain(3))
    monkeypatch.setattr(ClarabelSolver, "SUPPORTED_CONES", frozenset({"zero", "nonneg", "psd"}))
    with pytest.raises(OptionError, match="soc") as info:
        CCMOptions(cone="sdsos", **OPTIONS).resolve(chain(3))
    assert info.value.key == "cone"
    # DSOS is linear: any registered solver has its cones
    assert CCMOptions(cone="dsos", **OPTIONS).resolve(chain(3)).cone == "dsos"


BASE = {
    "name": "chain3",
    "states": ["x1", "x2", "x3"],
    "inputs": ["u"],
    "dynamics": {"x1": "-x1 - x1**3 + x2", "x2": "-x2 - x2**3 + x3", "x3": "0"},
    "input_matrix": [[0], [0], [1]],
    "metric": {"degree": 2, "rho_degree": 2, "lambda": 0.5, "cone": "sdsos"},
}


def test_system_file_cone_round_trips_and_errors_name_the_key():
    spec = parse_system_dict(BASE)
    assert spec.options.cone == "sdsos"
    assert parse_system_dict(spec.to_dict()).options.cone == "sdsos"
    assert parse_system_dict({**BASE, "metric": {"degree": 2}}).options.cone == "sos"
    bad = {**BASE, "metric": {**BASE["metric"], "cone": "sdos"}}
    with pytest.raises(Exception, match=r"metric\.cone: must be one of sos, sdsos, dsos") as info:
        parse_system_dict(bad)
    assert "did you mean 'sdsos'" in str(info.value) or "did you mean 'dsos'" in str(info.value)


def test_facial_reduction_keeps_a_gram_matrix_left_at_zero():
    # Measured on the dense family with 6 states and SDSOS: the metric_lower
    # Gram matrix came back numerically zero, and the rebuild on an empty
    # basis raised "the given Gram basis is empty".
    ccm = CCMProgram(chain(3), CCMOptions(**OPTIONS))
    sol = ccm.program.solve()
    zero = next(iter(ccm.constraints))

    class Zeroed:
        x = sol.x

        @staticmethod
        def gram(c):
            g = sol.gram(c)
            return type(g)(g.variables, g.basis, 0.0 * g.Q) if c is ccm.constraints[zero] else g

    restrict = ccm.facially_reduced(Zeroed())
    assert restrict is None or zero not in restrict
    if restrict is not None:
        CCMProgram(chain(3), CCMOptions(**OPTIONS), restrict=restrict)
