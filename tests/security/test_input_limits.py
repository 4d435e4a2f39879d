"""Hostile system files and command-line values: exit 2, one line, nothing written, fast.

Each test is one class of attack from issue 20 (items 7, 8 and 10), tried
with several members of the class, not only the issue's examples. Every case
goes through :func:`sosccm.cli.main`, the code path of the console script,
and must end with exit status 2 and a single line ``sosccm: error: <file>:
<key>: <problem>`` on stderr, without creating the output directory. The
wall-time bound is a guard against hangs, not a performance claim.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

import pytest

from sosccm import limits, systemfile
from sosccm.cli import main
from sosccm.systemfile import SystemFileError

HANG_GUARD = 5.0  # seconds; every case here answers in milliseconds

GOOD = """\
name: pend
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: -x1 - x2
input_matrix: [[0], [1]]
domain:
  box: {x1: [-1, 1], x2: [-1, 1]}
metric:
  degree: 0
  rho_degree: 0
  lambda: 0.5
simulation:
  x0: [[0.5, 0]]
  horizon: 5
"""

HUGE = "1" * 5000  # beyond Python's 4,300-digit int-to-string limit
HEX = "0x" + "f" * 9000


def states_file(n: int, dynamics: str = "-{s}", extra: str = "") -> str:
    """A valid file with `n` states, one input on every state."""
    names = [f"x{i}" for i in range(1, n + 1)]
    lines = [f"name: big\nstates: [{', '.join(names)}]\ninputs: [u]\ndynamics:"]
    lines += [f"  {s}: '{dynamics.format(s=s)}'" for s in names]
    lines.append(f"input_matrix: [{', '.join('[1]' for _ in names)}]")
    lines.append("metric: {degree: 0, rho_degree: 0}")
    return "\n".join(lines) + "\n" + extra


def run(args: list, capsys) -> tuple[int, list[str]]:
    """``main(args)``: the exit status and the stderr lines, with a hang guard."""
    start = time.perf_counter()
    status = main([str(a) for a in args])
    elapsed = time.perf_counter() - start
    assert elapsed < HANG_GUARD, f"took {elapsed:.1f} s"
    return status, capsys.readouterr().err.strip().splitlines()


def assert_refused(path: Path, key: str, needle: str, tmp_path: Path, capsys) -> str:
    """synth `path`: exit 2, one line naming file and key, no output directory."""
    out = tmp_path / "out"
    status, lines = run(["synth", path, "-o", out], capsys)
    assert status == 2, lines
    assert len(lines) == 1, lines
    prefix = f"sosccm: error: {path}: {key}" if key else f"sosccm: error: {path}: "
    assert lines[0].startswith(prefix), lines[0]
    assert needle in lines[0], lines[0]
    assert not out.exists()
    return lines[0]


def refused_file(text: str, key: str, needle: str, tmp_path: Path, capsys) -> str:
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    return assert_refused(path, key, needle, tmp_path, capsys)


def test_the_base_file_is_valid(tmp_path):
    from sosccm.systemfile import load_system_file

    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    assert load_system_file(path).name == "pend"


# -- numbers: integers beyond 4,300 digits, huge constants, hex, exponents -----


@pytest.mark.parametrize(
    ("text", "key", "needle"),
    [
        (GOOD.replace("degree: 0\n", f"degree: {HUGE}\n"), "metric.degree", "5000 digits"),
        (GOOD.replace("rho_degree: 0", f"rho_degree: -{HUGE}"), "metric.rho_degree", "digits"),
        (GOOD.replace("x1: [-1, 1]", f"x1: [-1, {HUGE}]"), "domain.box.x1", "5000 digits"),
        (GOOD.replace("x1: [-1, 1]", f"x1: [-1, {HEX}]"), "domain.box.x1", "digits"),
        (GOOD.replace("x1: [-1, 1]", f"x1: [-1, '{HEX}']"), "domain.box.x1", "too large"),
        (GOOD.replace("x1: [-1, 1]", f"x1: [-1, '{HUGE}']"), "domain.box.x1", "digits"),
        (GOOD.replace("[[0], [1]]", f"[[0], [{HUGE}]]"), "input_matrix[1][0]", "digits"),
        (GOOD.replace("[[0.5, 0]]", f"[[0.5, {HUGE}]]"), "simulation.x0[0][1]", "digits"),
        (GOOD.replace("x2: -x1 - x2", "x2: " + "*".join(["9**99"] * 200)), "dynamics.x2", "large"),
        (GOOD.replace("x2: -x1 - x2", f"x2: {HEX}*x1"), "dynamics.x2", "too large"),
        (GOOD.replace("x2: -x1 - x2", f"x2: {HUGE}*x1"), "dynamics.x2", "digits"),
        (GOOD.replace("x2: -x1 - x2", f"x2: {HUGE}"), "dynamics.x2", "digits"),
        (GOOD.replace("x2: -x1 - x2", "x2: 2**100*x1"), "dynamics.x2", "coefficients"),
        (GOOD.replace("x2: -x1 - x2", "x2: 9**99*x1"), "dynamics.x2", "coefficients"),
        (GOOD.replace("x2: -x1 - x2", "x2: (10*x1 + 10)**20"), "dynamics.x2", "coefficients"),
        (GOOD.replace("x2: -x1 - x2", "x2: '-1e300*x1'"), "dynamics.x2", "coefficients"),
        (GOOD.replace("x2: -x1 - x2", "x2: '1e-1000000000*x1'"), "dynamics.x2", "exponent"),
        (GOOD.replace("x1: [-1, 1]", "x1: [-1, '1e1000000000']"), "domain.box.x1", "exponent"),
        (GOOD.replace("x1: [-1, 1]", "x1: [-1, 1e1000000000]"), "domain.box.x1", "finite"),
        (GOOD.replace("x2: -x1 - x2", "x2: " + ":".join(["59"] * 3000)), "dynamics.x2", "digits"),
    ],
    ids=[
        "degree-5000-digits",
        "rho-degree-negative-5000-digits",
        "box-int-5000-digits",
        "box-yaml-hex-9000-digits",
        "box-string-hex-9000-digits",
        "box-string-5000-digits",
        "input-matrix-5000-digits",
        "x0-5000-digits",
        "9**99-times-200",
        "hex-9000-digits-in-expression",
        "decimal-5000-digits-in-expression",
        "bare-5000-digit-dynamics",
        "2**100",
        "9**99",
        "expanded-coefficients",
        "1e300-coefficient",
        "decimal-exponent-in-expression",
        "decimal-exponent-in-bound",
        "yaml-float-overflow",
        "sexagesimal-9000-digits",
    ],
)
def test_huge_numbers(text, key, needle, tmp_path, capsys):
    refused_file(text, key, needle, tmp_path, capsys)


# -- numbers out of their range ------------------------------------------------


COST = GOOD.replace(
    "  lambda: 0.5\n",
    "  lambda: 0.5\n  objective: guaranteed_cost\n  cost: {Q: [[1, 0], [0, 1]], R: [[1]]}\n",
)


@pytest.mark.parametrize(
    ("text", "key", "needle"),
    [
        (GOOD.replace("x1: [-1, 1]", "x1: [-1e300, 1e300]"), "domain.box.x1", "out of range"),
        (GOOD.replace("x1: [-1, 1]", "x1: [-1, 2000000]"), "domain.box.x1", "out of range"),
        (GOOD.replace("x1: [-1, 1]", "x1: [0, 1e-300]"), "domain.box", "width"),
        (GOOD.replace("x1: [-1, 1]", "x1: [100000, 100000.00001]"), "domain.box", "width"),
        (GOOD.replace("x1: [-1, 1]", "x1: [-1, '1/3*10**7']"), "domain.box.x1", "out of range"),
        (
            GOOD.replace("box: {x1: [-1, 1], x2: [-1, 1]}", "ball: {radius: 1e-300}"),
            "domain.ball",
            "floating point",
        ),
        (
            GOOD.replace("box: {x1: [-1, 1], x2: [-1, 1]}", "ball: {radius: 1e300}"),
            "domain.ball.radius",
            "out of range",
        ),
        (
            GOOD.replace(
                "box: {x1: [-1, 1], x2: [-1, 1]}",
                "ellipsoid: {shape: [[1, '99999999999999999/100000000000000000'], "
                "['99999999999999999/100000000000000000', 1]]}",
            ),
            "domain.ellipsoid",
            "singular",
        ),
        (GOOD.replace("lambda: 0.5", "lambda: 1e300"), "metric.lambda", "out of range"),
        (GOOD.replace("lambda: 0.5", "lambda: 1001"), "metric.lambda", "out of range"),
        (
            GOOD.replace("lambda: 0.5", "lambda: {maximize: true, upper: 1e300}"),
            "metric.lambda.upper",
            "out of range",
        ),
        (GOOD.replace("lambda: 0.5", "lambda: 0.5\n  eps: 1e300"), "metric.eps", "out of range"),
        (
            GOOD.replace("lambda: 0.5", "lambda: 0.5\n  alpha1: 1e300"),
            "metric.alpha1",
            "out of range",
        ),
        (
            GOOD.replace("lambda: 0.5", "lambda: 0.5\n  max_condition: 1e300"),
            "metric.max_condition",
            "out of range",
        ),
        (
            COST.replace("Q: [[1, 0], [0, 1]]", "Q: [[1e300, 0], [0, 1]]"),
            "metric.cost.Q",
            "at most",
        ),
        (GOOD.replace("horizon: 5", "horizon: 1e300"), "simulation.horizon", "out of range"),
        (GOOD.replace("[[0.5, 0]]", "[[0.5, 1e300]]"), "simulation.x0[0][1]", "out of range"),
    ],
    ids=[
        "box-1e300",
        "box-beyond-1e6",
        "box-width-1e-300",
        "box-narrow-relative",
        "box-bound-expression",
        "ball-radius-1e-300",
        "ball-radius-1e300",
        "ellipsoid-singular-in-floats",
        "lambda-1e300",
        "lambda-above-1e3",
        "lambda-search-upper",
        "eps",
        "alpha1",
        "max-condition",
        "cost-matrix-entry",
        "horizon",
        "initial-state",
    ],
)
def test_numbers_out_of_range(text, key, needle, tmp_path, capsys):
    refused_file(text, key, needle, tmp_path, capsys)


@pytest.mark.parametrize(
    "simulation",
    [
        "{x0: [[0.5, 0]], horizon: 1, dt: 1e-300}",
        "{x0: [[0.5, 0]], horizon: 10, dt: 0.00001}",
        "{x0: [" + ", ".join(["[0.5, 0]"] * 50) + "], horizon: 10, dt: 0.001}",
    ],
    ids=["dt-1e-300", "a-million-steps", "fifty-runs"],
)
def test_simulation_step_count_is_checked_before_any_work(simulation, tmp_path, capsys):
    # dt used to be refused only after the certificate, module and plots were written.
    text = GOOD.split("simulation:")[0] + f"simulation: {simulation}\n"
    line = refused_file(text, "simulation.dt", "control steps", tmp_path, capsys)
    assert str(limits.MAX_SIMULATION_STEPS) in line


# -- problem size: degrees, states, expressions after expansion ---------------


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (GOOD.replace("degree: 0\n", "degree: 40\n"), "metric.degree"),
        (GOOD.replace("degree: 0\n", f"degree: {limits.MAX_METRIC_DEGREE + 1}\n"), "metric.degree"),
        (GOOD.replace("rho_degree: 0", "rho_degree: 40"), "metric.rho_degree"),
        (
            GOOD.replace(
                "rho_degree: 0",
                f"rho_degree: 0\n  multiplier_degree: {limits.MAX_MULTIPLIER_DEGREE + 2}",
            ),
            "metric.multiplier_degree",
        ),
    ],
    ids=["degree-40", "degree-limit-plus-one", "rho-degree", "multiplier-degree"],
)
def test_metric_degrees(text, key, tmp_path, capsys):
    refused_file(text, key, "must be an integer in [0, ", tmp_path, capsys)


@pytest.mark.parametrize("n", [limits.MAX_STATES + 1, 40, 1000])
def test_too_many_states(n, tmp_path, capsys):
    line = refused_file(states_file(n), "states", f"{n} states", tmp_path, capsys)
    assert "out of reach of SOS programming" in line


def test_ten_thousand_states_exceed_the_file_size(tmp_path, capsys):
    refused_file(states_file(10_000), "", "larger than the limit", tmp_path, capsys)


def test_too_many_inputs(tmp_path, capsys):
    names = ", ".join(f"u{i}" for i in range(limits.MAX_INPUTS + 1))
    text = GOOD.replace("inputs: [u]", f"inputs: [{names}]")
    refused_file(text, "inputs", "inputs; at most", tmp_path, capsys)


@pytest.mark.parametrize(
    ("text", "key", "needle"),
    [
        (GOOD.replace("x2: -x1 - x2", "x2: x2 + x1**100"), "dynamics.x2", "degree 100"),
        (GOOD.replace("x2: -x1 - x2", "x2: (1 + x1 + x2)**100"), "dynamics.x2", "degree 100"),
        (GOOD.replace("x2: -x1 - x2", "x2: (1 + x1 + x2)**21"), "dynamics.x2", "degree 21"),
        (GOOD.replace("x2: -x1 - x2", "x2: ((x1**5)**2)**3"), "dynamics.x2", "degree 30"),
        (GOOD.replace("x2: -x1 - x2", "x2: (1 + x1)**10**6"), "dynamics.x2", "exponent"),
        (GOOD.replace("[[0], [1]]", "[[0], [x1**50]]"), "input_matrix[1][0]", "degree 50"),
        (
            GOOD.replace(
                "box: {x1: [-1, 1], x2: [-1, 1]}",
                "semialgebraic: {inequalities: ['1 - (x1 + x2 + 1)**100']}",
            ),
            "domain.semialgebraic.inequalities[0]",
            "degree 100",
        ),
        (
            states_file(6, dynamics="(1 + x1 + x2 + x3 + x4 + x5 + x6)**8"),
            "dynamics.x1",
            "more than 1000 terms",
        ),
        (
            states_file(6, dynamics="(1 + x1 + x2 + x3 + x4 + x5 + x6)**5"),
            "dynamics.x5",
            "more than 2000 terms in all",
        ),
        (
            states_file(
                6,
                extra="domain: {semialgebraic: {inequalities: "
                "['-(1 + x1 + x2 + x3 + x4 + x5 + x6)**10']}}\n",
            ),
            "domain.semialgebraic.inequalities[0]",
            "terms",
        ),
    ],
    ids=[
        "x1**100",
        "sum**100",
        "sum**21",
        "nested-powers",
        "power-tower",
        "input-matrix-degree",
        "domain-generator",
        "terms-of-one-expression",
        "terms-of-the-file",
        "terms-of-a-generator",
    ],
)
def test_expression_size_after_expansion(text, key, needle, tmp_path, capsys):
    refused_file(text, key, needle, tmp_path, capsys)


def test_empty_semialgebraic_set_is_answered_fast(tmp_path, capsys):
    # The witness search screens points in floating point: an empty set
    # with a large generator is refused in well under a second, not minutes.
    gen = "-(1 + x1 + x2 + x3 + x4 + x5 + x6)**4 - 1"
    text = states_file(6, extra=f"domain: {{semialgebraic: {{inequalities: ['{gen}']}}}}\n")
    refused_file(text, "domain.semialgebraic", "vacuous", tmp_path, capsys)


@pytest.mark.parametrize(
    ("text", "key", "needle"),
    [
        (
            GOOD.replace(
                "box: {x1: [-1, 1], x2: [-1, 1]}",
                "semialgebraic: {inequalities: [" + ", ".join(["'1 - x1**2'"] * 101) + "]}",
            ),
            "domain.semialgebraic.inequalities",
            "101 items",
        ),
        (
            GOOD.replace("[[0.5, 0]]", "[" + ", ".join(["[0.5, 0]"] * 101) + "]"),
            "simulation.x0",
            "",
        ),
        (GOOD.replace("[x1, x2]", "[" + "x" * 65 + ", x2]"), "states[0]", "up to 64"),
        ("name: a\ndescription: '" + "x" * 70_000 + "'\n", "", "larger than the limit"),
    ],
    ids=["generators", "initial-states", "long-name", "file-size"],
)
def test_list_name_and_file_sizes(text, key, needle, tmp_path, capsys):
    refused_file(text, key, needle, tmp_path, capsys)


# -- YAML: aliases ("billion laughs") and nesting -------------------------------

LAUGHS = "".join(
    f"  - &{a} [{', '.join([f'*{b}'] * 9)}]\n" for b, a in zip("abcdefgh", "bcdefghi", strict=True)
)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (
            "description:\n  - &a [x1, x1, x1, x1, x1, x1, x1, x1, x1]\n"
            + LAUGHS
            + GOOD.replace("x2: -x1 - x2", "x2: *i"),
            "description[1][0]",
        ),
        (GOOD.replace("x1: x2", "x1: &e x2").replace("x2: -x1 - x2", "x2: *e"), "dynamics.x2"),
        (GOOD.replace("metric:", "metric: &m") + "solver: {<<: *m}\n", "solver.<<"),
        (GOOD.replace("[[0], [1]]", "&r [[0], *r]"), "input_matrix[1]"),
    ],
    ids=["billion-laughs-in-an-expression", "alias-of-an-expression", "merge-key", "recursive"],
)
def test_yaml_aliases_are_refused(text, key, tmp_path, capsys):
    refused_file(text, key, "aliases", tmp_path, capsys)


@pytest.mark.parametrize("depth", [limits.MAX_YAML_DEPTH + 5, 30_000])
def test_yaml_nesting(depth, tmp_path, capsys):
    text = GOOD.replace("x2: -x1 - x2", "x2: " + "[" * depth + "]" * depth)
    line = refused_file(text, "", "", tmp_path, capsys)
    assert "nest" in line


# -- non-ASCII: look-alike letters that Python's parser would read as ASCII -----


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (GOOD.replace("x2: -x1 - x2", "x2: -ｘ１ - x2"), "dynamics.x2"),
        (GOOD.replace("x2: -x1 - x2", "x2: -𝐱1 - x2"), "dynamics.x2"),
        (GOOD.replace("x2: -x1 - x2", "x2: -\u0445" + "1 - x2"), "dynamics.x2"),
        (GOOD.replace("x2: -x1 - x2", "x2: '-x1\u200b - x2'"), "dynamics.x2"),
        (GOOD.replace("x1: [-1, 1]", "x1: [-1, '１']"), "domain.box.x1"),
        (GOOD.replace("[[0], [1]]", "[[0], ['𝟏']]"), "input_matrix[1][0]"),
    ],
    ids=["fullwidth", "mathematical", "cyrillic", "zero-width-space", "fullwidth-digit", "bold"],
)
def test_non_ascii_expressions(text, key, tmp_path, capsys):
    refused_file(text, key, "non-ASCII character", tmp_path, capsys)


@pytest.mark.parametrize("name", ["ｘ１", "𝐱1", "x\u0301"])
def test_non_ascii_names(name, tmp_path, capsys):
    text = GOOD.replace("states: [x1, x2]", f"states: [{name}, x2]")
    refused_file(text, "states[0]", "ASCII", tmp_path, capsys)


# -- the disturbance matrix is validated like the input matrix -----------------


@pytest.mark.parametrize(
    ("matrix", "key", "needle"),
    [
        ("[[0, 1], [1]]", "disturbance_matrix[1]", "expected 2 entries"),
        ("[[0]]", "disturbance_matrix", "expected 2 rows"),
        ("5", "disturbance_matrix", "expected a list"),
        ("[[0], [u]]", "disturbance_matrix[1][0]", "input 'u' may not appear"),
        # sin, cos, exp are allowed on a box (docs/tubes.md); other functions are not
        ("[[0], ['tan(x1)']]", "disturbance_matrix[1][0]", "'tan' is not supported"),
        ("[[0], [x1**100]]", "disturbance_matrix[1][0]", "degree 100"),
        ("[[0], ['ｘ１']]", "disturbance_matrix[1][0]", "non-ASCII"),
        ("[[], []]", "disturbance_matrix[0]", "must not be empty"),
        (f"[[0], [{HUGE}]]", "disturbance_matrix[1][0]", "digits"),
        (f"[[{', '.join(['1'] * 31)}], [0]]", "disturbance_matrix[0]", "at most 30"),
    ],
    ids=[
        "ragged",
        "rows",
        "not-a-list",
        "input",
        "call",
        "degree",
        "non-ascii",
        "empty-rows",
        "huge-integer",
        "columns",
    ],
)
def test_disturbance_matrix(matrix, key, needle, tmp_path, capsys):
    refused_file(GOOD + f"disturbance_matrix: {matrix}\n", key, needle, tmp_path, capsys)


# -- files that are not regular UTF-8 text files of a sane size ----------------


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (GOOD.replace("name: pend", "name: pend\ndescription: café").encode("latin-1"), "UTF-8"),
        (GOOD.encode("utf-16"), "UTF-8"),
        (bytes(range(256)) * 4, "UTF-8"),
        (b"", "empty"),
        (b"  \n\n ", "empty"),
        (b"# x\n" * 20_000, "larger than the limit"),
    ],
    ids=["latin-1", "utf-16", "binary", "empty", "blank", "too-large"],
)
def test_system_file_encoding_and_size(content, needle, tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    assert_refused(path, "", needle, tmp_path, capsys)


@pytest.mark.parametrize("kind", ["fifo", "directory", "device"])
def test_non_regular_system_files(kind, tmp_path, capsys):
    # A FIFO would block the reader for ever, a device never end.
    path = tmp_path / "bad.yaml"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    else:
        path = Path("/dev/zero")
    assert_refused(path, "", "not a regular file", tmp_path, capsys)


# -- command-line values -------------------------------------------------------


def test_set_override_with_a_huge_integer(tmp_path, capsys):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD)
    out = tmp_path / "out"
    status, lines = run(["synth", path, "-o", out, "--set", f"metric.degree={HUGE}"], capsys)
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"sosccm: error: {path}: metric.degree: "), lines[0]
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--dt", "1e-300"], "--dt"),
        (["--horizon", "1e300"], "--horizon"),
        (["--horizon", "nan"], "--horizon"),
        (["--x0", "nan,0"], "--x0"),
        (["--x0", "1e300,0"], "--x0"),
        ([arg for _ in range(101) for arg in ("--x0", "0,0")], "--x0"),
    ],
    ids=["dt", "horizon", "horizon-nan", "x0-nan", "x0-huge", "x0-count"],
)
def test_simulate_arguments(args, needle, documents, tmp_path, capsys):
    from sosccm.certificate import load_certificate
    from sosccm.codegen import write_metric_module

    module = write_metric_module(load_certificate(documents["rho_global"]), tmp_path)
    plot = tmp_path / "plot.png"
    status, lines = run(["simulate", module, "-o", plot, *args], capsys)
    assert status == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"sosccm: error: {needle}"), lines[0]
    assert not plot.exists()


# -- warnings never come before the error line ---------------------------------


def _warn_then(outcome):
    def load_system_file(path):
        warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        raise outcome

    return load_system_file


def test_warnings_are_dropped_on_bad_input(monkeypatch, tmp_path, capsys, recwarn):
    monkeypatch.setattr(
        systemfile, "load_system_file", _warn_then(SystemFileError("f.yaml", "metric.eps", "bad"))
    )
    status, lines = run(["synth", "f.yaml", "-o", tmp_path / "out"], capsys)
    assert status == 2
    assert lines == ["sosccm: error: f.yaml: metric.eps: bad"]
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_warnings_are_kept_on_internal_errors(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(systemfile, "load_system_file", _warn_then(ZeroDivisionError("boom")))
    with pytest.warns(RuntimeWarning, match="overflow encountered in multiply"):
        status, lines = run(["synth", "f.yaml", "-o", tmp_path / "out"], capsys)
    assert status == 3
    assert lines[0] == "sosccm: internal error: ZeroDivisionError: boom"
