"""Bad input: one line naming file, key and problem; exit 2; no files."""

from __future__ import annotations

import json
import textwrap

import pytest
from cli_helpers import EXAMPLES, run_cli

from sosccm.cli import main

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
"""

# (id, file text, substring the message must contain)
CASES = [
    ("bad_yaml", "name: [unclosed\n", "line"),
    ("missing_key", GOOD.replace("inputs: [u]\n", ""), "inputs"),
    ("unknown_key", GOOD + "colour: red\n", "colour"),
    ("unknown_symbol", GOOD.replace("x2: -x1 - x2", "x2: -x1 - y7"), "dynamics.x2"),
    ("tan", GOOD.replace("x2: -x1 - x2", "x2: tan(x1)"), "dynamics.x2"),
    ("wrong_dimensions", GOOD.replace("[[0], [1]]", "[[0], [1], [2]]"), "input_matrix"),
    ("negative_degree", GOOD.replace("degree: 0\n  rho", "degree: -1\n  rho"), "metric.degree"),
    ("empty_box", GOOD.replace("x1: [-1, 1]", "x1: [1, -1]"), "domain.box.x1"),
    ("lambda_not_positive", GOOD.replace("lambda: 0.5", "lambda: 0"), "metric.lambda"),
    (
        "code_injection",
        GOOD.replace("x2: -x1 - x2", "x2: \"__import__('os').system('touch HACKED')\""),
        "dynamics.x2",
    ),
]


@pytest.mark.parametrize(("text", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_system_file(text, needle, tmp_path, monkeypatch, capsys):
    # In-process through main(): the same code path as the console script,
    # without paying an interpreter start per case.
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    status = main(["synth", str(path), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("sosccm: error: "), err
    assert str(path) in lines[0] and needle in lines[0], lines[0]
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


def test_code_injection_through_the_console_script(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text(GOOD.replace("x2: -x1 - x2", "x2: \"__import__('os').system('touch HACKED')\""))
    proc = run_cli("synth", path, "-o", tmp_path / "out", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.startswith("sosccm: error: ") and "Traceback" not in proc.stderr
    assert not (tmp_path / "HACKED").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evil.yaml"]


def test_missing_file(tmp_path, capsys):
    assert main(["synth", str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "out")]) == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_output_directory_not_writable(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    # A regular file where the directory should go: cannot be created even
    # as root, unlike a chmod-protected directory.
    status = main(["synth", str(EXAMPLES / "double_integrator.yaml"), "-o", str(blocker / "out")])
    assert status == 2
    assert "output directory" in capsys.readouterr().err


@pytest.fixture(scope="module")
def cert(di_out):
    return json.loads((di_out / "double_integrator.cert.json").read_text())


def test_tampered_certificate_is_not_proved(cert, tmp_path):
    doc = json.loads(json.dumps(cert))
    doc["metric"]["lambda"] = "5"  # claim a faster rate than was proved
    path = tmp_path / "tampered.cert.json"
    path.write_text(json.dumps(doc))
    proc = run_cli("verify", path)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "NOT PROVED" in proc.stdout


@pytest.mark.parametrize(
    "content",
    ["{not json", "[]", json.dumps({"format": "nonsense"})],
    ids=["garbage", "list", "schema"],
)
def test_unusable_certificate(content, tmp_path, capsys):
    path = tmp_path / "x.cert.json"
    path.write_text(content)
    assert main(["verify", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sosccm: error: ") and "Traceback" not in err


def test_garbage_certificate_through_the_console_script(tmp_path):
    path = tmp_path / "x.cert.json"
    path.write_text(textwrap.dedent("garbage {"))
    proc = run_cli("verify", path)
    assert proc.returncode == 2 and proc.stderr.startswith("sosccm: error: ")
    assert run_cli("verify", tmp_path / "missing.json").returncode == 2
