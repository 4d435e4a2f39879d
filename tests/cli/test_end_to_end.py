"""synth -> verify -> import -> export -> simulate on the double integrator."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from cli_helpers import EXAMPLES, run_cli

from sosccm.cli import main
from sosccm.codegen import load_metric_module

NAME = "double_integrator"
EXAMPLES_DI = EXAMPLES / f"{NAME}.yaml"


def test_synth_writes_the_three_files_and_plots(di_out):
    for suffix in (".cert.json", "_metric.py", "_report.md"):
        assert (di_out / f"{NAME}{suffix}").is_file()
    for plot in ("eigenvalues", "margin", "simulation"):
        png = di_out / f"{NAME}_{plot}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.name in (di_out / f"{NAME}_report.md").read_text()
    # No temporary file of the atomic writers is left behind.
    assert not [p for p in di_out.iterdir() if p.name.startswith(".")]


def test_json_summary(di_out):
    summary = json.loads((di_out / "synth.json").read_text())
    assert summary["verdict"] == "verified" and summary["verified"] is True
    assert summary["lambda"] == 0.5 and summary["alpha1"] > 0
    assert summary["sizes"]["variables"] > 0
    assert {"build", "solve", "verify", "total"} <= set(summary["times"])


def test_certificate_verifies_through_the_cli(di_out):
    proc = run_cli("verify", di_out / f"{NAME}.cert.json")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "PROVED" in proc.stdout
    proc = run_cli("verify", di_out / f"{NAME}.cert.json", "--json")
    assert json.loads(proc.stdout)["verified"] is True


def test_module_imports_and_w_is_positive_definite(di_out):
    path = di_out / f"{NAME}_metric.py"
    module = load_metric_module(path)
    assert module.VERIFIED is True
    rng = np.random.default_rng(1)
    for x in rng.uniform(-3, 3, size=(20, 2)):
        assert np.linalg.eigvalsh(module.W(x)).min() >= module.ALPHA1 * (1 - 1e-9)


def test_export_standalone_runs_without_sympy_cvxpy_clarabel(di_out, tmp_path):
    bundle = tmp_path / "bundle"
    proc = run_cli("export", di_out / f"{NAME}.cert.json", "--standalone", bundle)
    assert proc.returncode == 0, proc.stderr
    assert (bundle / f"{NAME}_metric.py").is_file()
    assert (bundle / "sosccm_runtime" / "__init__.py").is_file()
    script = textwrap.dedent(
        f"""
        import sys
        class Block:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("sympy", "cvxpy", "clarabel", "sosccm"):
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        sys.path.insert(0, {str(bundle)!r})
        import numpy as np
        import {NAME}_metric as metric
        from sosccm_runtime import CCMController
        assert metric.VERIFIED is True
        ctrl = CCMController(metric, mode="min_norm")
        x, dt = np.array([1.0, 0.0]), 0.01
        e0 = np.linalg.norm(x)
        for _ in range(500):
            u = ctrl.control(x, np.zeros(2), np.zeros(1))
            x = x + dt * (metric.f(x) + metric.B(x) @ u)
        assert np.linalg.norm(x) < 0.5 * e0, x
        print("ok")
        """
    )
    # -I: isolated mode, so the repository's own sosccm is not importable
    # through the current directory or PYTHONPATH either.
    proc = subprocess.run(
        [sys.executable, "-I", "-c", script], capture_output=True, text=True, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_simulate_produces_a_plot(di_out, tmp_path):
    plot = tmp_path / "sim.png"
    proc = run_cli(
        "simulate", di_out / f"{NAME}_metric.py", "--x0", "1,0", "--horizon", "3", "-o", plot,
        "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert plot.read_bytes()[:4] == b"\x89PNG"
    run = json.loads(proc.stdout)["runs"][0]
    assert run["final_error"] < run["initial_error"]


def test_version_through_the_console_script():
    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.startswith("sosccm ")


@pytest.mark.parametrize("cmd", ["synth", "verify", "simulate", "export"])
def test_help(cmd, capsys):
    # In-process: each interpreter start costs seconds (sympy, scipy).
    with pytest.raises(SystemExit) as exc:
        main([cmd, "--help"])
    assert exc.value.code == 0
    assert f"usage: sosccm {cmd}" in capsys.readouterr().out


def test_solver_log_does_not_corrupt_json(tmp_path):
    # Clarabel prints from native code to fd 1; the CLI moves it to stderr.
    proc = run_cli(
        "synth", EXAMPLES_DI, "-o", tmp_path / "o", "--json", "--solver-log",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["verdict"] == "verified"
    assert "Clarabel" in proc.stderr
