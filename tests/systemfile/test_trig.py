"""System files with parameters, sin/cos/exp dynamics and pi box bounds (issue 14).

Good files: parameters are substituted exactly, pi bounds are rounded
outward to a certified box that contains the written one, and the System
carries the polynomial fit with its remainder bounds. Bad files: exit 2 with
one line ``<file>: <key path>: <problem>`` and nothing written.
"""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
import sympy

from sosccm.cli import main
from sosccm.systemfile import SystemFileError, load_yaml_text, parse_system_dict

GOOD = """\
name: pend_true
states: [th, w]
inputs: [u]
parameters: {g: 9.81, b: "1/10"}
dynamics:
  th: w
  w: g*sin(th) - b*w
input_matrix: [[0], [1]]
domain:
  box: {th: [-pi/3, pi/3], w: [-2, 2]}
metric:
  degree: 2
  rho_degree: 2
  lambda: 0.5
"""


def spec_of(text: str):
    return parse_system_dict(load_yaml_text(text), source="t.yaml")


def test_parameters_and_pi_bounds():
    spec = spec_of(GOOD)
    th, w = spec.states
    assert spec.f[1] == sympy.Rational(981, 100) * sympy.sin(th) - w / 10
    lo, hi = spec.domain.lower[0], spec.domain.upper[0]
    # Outward: lo <= -pi/3 and hi >= pi/3, within 2^-40, exactly dyadic.
    assert lo < -math.pi / 3 + 1e-15 and hi > math.pi / 3 - 1e-15
    assert Fraction(lo).denominator <= 2**40 and Fraction(hi).denominator <= 2**40
    assert float(hi) - math.pi / 3 < 2**-39 and -math.pi / 3 - float(lo) < 2**-39
    assert sympy.Rational(hi) - sympy.pi / 3 >= 0 and sympy.Rational(lo) + sympy.pi / 3 <= 0
    system = spec.to_system()
    assert system.model is not None and system.model.degree == 6
    # sin on [-pi/3, pi/3] at degree 6: 4.2e-6 (docs/nonpolynomial.md), times g.
    assert 9.81 * 4.0e-6 < float(system.model.d[1]) < 9.81 * 6e-6
    assert system.model.d[0] == 0 and all(v == 0 for v in system.model.D[0])
    assert spec.options.extensions == {"remainder": {}}


def test_fit_degree_key():
    spec = spec_of(GOOD.replace("name: pend_true", "name: pend_true\nfit_degree: 4"))
    assert spec.to_system().model.degree == 4
    # sin at degree 4: 6.4e-4 (docs/nonpolynomial.md).
    assert 9.81 * 6e-4 < float(spec.to_system().model.d[1]) < 9.81 * 8e-4


def test_round_trip_of_analytic_spec():
    spec = spec_of(GOOD)
    again = parse_system_dict(spec.to_dict(), source="again")
    assert again.f == spec.f and again.domain == spec.domain


def test_polynomial_file_has_no_remainder():
    spec = spec_of(GOOD.replace("g*sin(th)", "g*th"))
    assert spec.to_system().model is None and spec.options.extensions == {}


BAD = [
    ("unknown_function", ("g*sin(th)", "g*tan(th)"), "dynamics.w", "tan"),
    ("function_of_input", ("g*sin(th)", "g*sin(u)"), "dynamics.w", "'u'"),
    ("parameter_shadows_state", ("{g: 9.81,", "{th: 1, g: 9.81,"), "parameters.th", "shadows"),
    ("parameter_shadows_input", ("{g: 9.81,", "{u: 1, g: 9.81,"), "parameters.u", "shadows"),
    ("parameter_not_finite", ("g: 9.81", "g: .inf"), "parameters.g", "finite"),
    ("parameter_builtin", ("{g: 9.81,", "{pi: 3, g: 9.81,"), "parameters.pi", "shadows"),
    (
        "global_domain",
        ("domain:\n  box: {th: [-pi/3, pi/3], w: [-2, 2]}\n", ""),
        "domain",
        "compact box",
    ),
    (
        "ellipsoid_domain",
        (
            "box: {th: [-pi/3, pi/3], w: [-2, 2]}",
            "ball: {center: [0, 0], radius: 1}",
        ),
        "domain",
        "give domain.box",
    ),
    ("bound_not_constant", ("[-pi/3, pi/3]", "[-pi/3, w]"), "domain.box.th", "w"),
    ("bound_function", ("[-pi/3, pi/3]", "[-pi/3, sin(1)]"), "domain.box.th", "sin"),
    ("B_non_polynomial", ("[[0], [1]]", "[[0], [cos(th)]]"), "input_matrix", "cos(th)"),
    ("fit_degree", ("name: pend_true", "name: pend_true\nfit_degree: 0"), "fit_degree", "1..12"),
]


@pytest.mark.parametrize(("change", "key", "needle"), [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_bad_trig_file(change, key, needle, tmp_path, monkeypatch, capsys):
    text = GOOD.replace(*change)
    assert text != GOOD
    with pytest.raises(SystemFileError) as info:
        spec_of(text)
    assert info.value.where.startswith(key), str(info.value)
    assert needle in info.value.problem, str(info.value)
    # The command line: exit 2, one line naming file, key and problem, no files.
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    out = tmp_path / "out"
    status = main(["synth", str(path), "-o", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert f"{path}: {info.value.where}: " in err[0], err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_pvtol_example_model():
    from pathlib import Path

    from sosccm.ccm.extensions.remainder import frobenius_bound
    from sosccm.ccm.program import CCMProgram
    from sosccm.systemfile import load_system_file

    path = Path(__file__).parents[2] / "benchmarks" / "pvtol_true.yaml"
    spec = load_system_file(path)
    assert spec.options.form == "bperp" and spec.options.depends_on == ("phi", "vx")
    # B = [[0,0]]*4 + [[1/m, 1/m], [len/J, -len/J]] exactly, from the parameters.
    assert spec.B[4, 0] == sympy.Rational(1000, 486) and spec.B[5, 1] == -sympy.Rational(25000, 383)
    system = spec.to_system()
    model = system.model
    assert model.degree == spec.fit_degree
    # x, z, vx, vz rows have remainders; phi and phidot are exact.
    assert [float(v) > 0 for v in model.d] == [True, True, False, True, True, False]
    # The B-perp congruence spans x, z, phi, vx: the vz row of D does not count.
    program = CCMProgram(system, spec.options)
    D_norm = program.extension_vars["remainder"]["D_norm"]
    assert D_norm == frobenius_bound(model.D[:4]) < frobenius_bound(model.D)
    assert set(program.extension_vars["remainder"]["gradients"]) == {3}  # vx only
