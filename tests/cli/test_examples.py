"""sosccm synth on every shipped example: honest verdicts and matching files."""

from __future__ import annotations

import json

import pytest
from cli_helpers import EXAMPLES, run_cli

# Seconds on a laptop; the heavy ones (30 s and more) run only with -m slow.
# van_der_pol_cycle is also proved by tests/ccm/test_van_der_pol_cycle.py (slow),
# pvtol by tests/nonpoly/test_pvtol_example.py (slow, about two minutes),
# pvtol_tube (150 s) by tests/integration/test_tube_pvtol.py (slow),
# quadrotor (about a minute) by tests/nonpoly/test_quadrotor_example.py (slow).
# pendulum_true and ccm3_explicit run through synth in CI elsewhere
# (tests/nonpoly/test_remainder_extension.py, tests/ccm/test_explicit_feedback.py),
# so here they join the slow set to keep the CI-sized suite under 15 minutes.
HEAVY: set[str] = {
    "tube_mpc", "van_der_pol_cycle", "pvtol", "pvtol_tube", "pendulum_true", "ccm3_explicit",
    "quadrotor",
}  # fmt: skip
NAMES = sorted(p.stem for p in EXAMPLES.glob("*.yaml"))


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in HEAVY else n for n in NAMES]
)
def test_example(name, tmp_path):
    # Every shipped example is proved at its shipped settings.
    out = tmp_path / "out"
    proc = run_cli("synth", EXAMPLES / f"{name}.yaml", "-o", out, "--json", "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["name"] == name
    assert summary["verified"] and summary["verdict"] == "verified"
    # An optimising objective's proof costs under 1% of the solver's optimum.
    if summary["optimum"]:
        assert 0 <= summary["optimum"]["gap"] <= 0.01, summary["optimum"]
    files = sorted(p.name for p in out.iterdir())
    assert {f"{name}.cert.json", f"{name}_metric.py", f"{name}_report.md"} <= set(files)
    assert run_cli("verify", out / f"{name}.cert.json").returncode == 0
    # The report's simulations ran (open loop for a system without inputs).
    assert "run failed" not in (out / f"{name}_report.md").read_text()


def test_override_option_is_validated(tmp_path):
    proc = run_cli(
        "synth", EXAMPLES / "double_integrator.yaml", "-o", tmp_path / "o",
        "--set", "metric.degree=-1",
    )  # fmt: skip
    assert proc.returncode == 2
    assert "metric.degree" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_unverified_files_are_labelled(tmp_path, monkeypatch, capsys):
    # Make the verifier refuse every certificate, in process: --unverified
    # must then write files that say so, and exit 1.
    import dataclasses

    import sosccm.ccm.synthesis
    from sosccm.cli import main

    real_check = sosccm.ccm.synthesis.check

    def refusing_check(cert, **kwargs):
        return dataclasses.replace(
            real_check(cert, **kwargs), proved=False, message="refused for the test"
        )

    monkeypatch.setattr(sosccm.ccm.synthesis, "check", refusing_check)
    out = tmp_path / "out"
    code = main(
        [
            "synth",
            str(EXAMPLES / "double_integrator.yaml"),
            "-o",
            str(out),
            "--unverified",
            "--quiet",
        ]
    )
    capsys.readouterr()
    assert code == 1
    name = "double_integrator"
    cert = json.loads((out / f"{name}.cert.json").read_text())
    assert cert["verification"] is None
    assert "VERIFIED = False" in (out / f"{name}_metric.py").read_text()
    assert "NOT PROVED" in (out / f"{name}_report.md").read_text()
    # The file itself is fine: the real verifier, in a fresh process, proves it.
    assert run_cli("verify", out / f"{name}.cert.json").returncode == 0


def test_guaranteed_cost_system_file_is_proved_and_exported(tmp_path):
    # The double integrator's LQ problem: W = P^-1 has eigenvalues below 1,
    # so the default alpha1 must not be 1 for guaranteed cost.
    system = tmp_path / "lq.yaml"
    system.write_text(
        "name: lq\n"
        "states: [p, q]\n"
        "inputs: [u]\n"
        "dynamics: {p: q, q: 0}\n"
        "input_matrix: [[0], [1]]\n"
        "metric: {degree: 0, objective: guaranteed_cost, cost: {Q: [[1, 0], [0, 1]], R: [[1]]}}\n"
    )
    out = tmp_path / "out"
    proc = run_cli("synth", system, "-o", out, "--json", "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert json.loads(proc.stdout)["verified"]
    assert 'FORM = "guaranteed_cost"' in (out / "lq_metric.py").read_text()
    assert run_cli("verify", out / "lq.cert.json").returncode == 0
