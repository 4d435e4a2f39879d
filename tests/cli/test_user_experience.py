"""What a user sees: loud domain exits, file names, JSON keys, hints (issue 19)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import run_cli

# A double integrator certified on the box [-1, 1]^2 only (constant metric:
# a fast synthesis), so that a run from x0 = (3, 0) starts outside it.
BOX_SYSTEM = """\
name: dibox
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: 0
input_matrix: [[0], [1]]
domain:
  box: {x1: [-1, 1], x2: [-1, 1]}
metric: {degree: 0, rho_degree: 0, lambda: 0.5, objective: condition}
"""


@pytest.fixture(scope="module")
def box_out(tmp_path_factory):
    """Output set of ``sosccm synth`` on the box-domain double integrator."""
    root = tmp_path_factory.mktemp("dibox")
    (root / "dibox.yaml").write_text(BOX_SYSTEM)
    proc = run_cli("synth", root / "dibox.yaml", "-o", root / "out", "--json")
    assert proc.returncode == 0, proc.stderr
    (root / "out" / "synth.json").write_text(proc.stdout)
    return root / "out"


def _keys(value, where="$"):
    """Every (path, key) of a JSON document."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield where, key
            yield from _keys(item, f"{where}.{key}")
    elif isinstance(value, list):
        for item in value:
            yield from _keys(item, f"{where}[]")


def test_leaving_the_domain_is_counted_and_warned(box_out):
    proc = run_cli(
        "simulate", box_out / "dibox_metric.py", "--x0", "3,0", "--x0", "0.5,0", "--json"
    )
    assert proc.returncode == 0, proc.stderr
    out, inside = json.loads(proc.stdout)["runs"]
    # min_norm makes the energy decay at the certified rate 2 lambda = 1 and
    # no faster while the constraint is active, so with alpha2/alpha1 = 2.62
    # the error stays above 3 e^(-t/2) / sqrt(2.62) > sqrt(2) (a corner of the
    # box) for 0.5 s, 20 steps of dt = 0.025 s; measured: 96 steps.
    assert out["steps"] == 401 and 20 <= out["outside_domain_steps"] < 401
    assert out["unguaranteed_steps"] == out["outside_domain_steps"]
    assert out["fallbacks"] == 0 and out["fallback_reasons"] == {}
    assert inside["outside_domain_steps"] == inside["fallbacks"] == 0
    # One warning line per run that left the domain, on stderr (stdout is JSON).
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("sosccm: warning")]
    assert len(warnings) == 1, proc.stderr
    assert f"{out['outside_domain_steps']} of 401 steps outside the certified domain" in warnings[0]
    # The human summary says it too.
    proc = run_cli("simulate", box_out / "dibox_metric.py", "--x0", "3,0")
    assert f"{out['outside_domain_steps']} of 401 steps outside" in proc.stdout
    # --quiet: nothing at all.
    proc = run_cli("simulate", box_out / "dibox_metric.py", "--x0", "3,0", "--quiet")
    assert proc.returncode == 0 and proc.stdout == "" and proc.stderr == ""


def test_certified_envelope_restarts_after_a_stretch_outside():
    from sosccm.report import certified_envelope

    t = np.arange(6.0)
    values = np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.5])
    ok = np.array([True, True, False, False, True, True])
    env = certified_envelope(values, t, 0.5, ok)
    np.testing.assert_allclose(env[:2], 5.0 * np.exp(-0.5 * t[:2]))
    assert np.isnan(env[2:4]).all()  # not drawn where the guarantee does not apply
    np.testing.assert_allclose(env[4:], 1.0 * np.exp(-0.5 * (t[4:] - 4.0)))


def test_plots_follow_each_run_and_shade_the_exits(box_out, tmp_path):
    from sosccm.codegen import load_metric_module
    from sosccm.report import (
        certified_envelope,
        guarantee_flags,
        plot_simulations,
        riemannian_energy,
        run_simulations,
    )

    metric = load_metric_module(box_out / "dibox_metric.py")
    results, failures, target = run_simulations(metric, [[3.0, 0.0], [0.5, 0.5]], 10.0)
    assert not failures and target == "the origin"
    outside, inside = results
    ok = guarantee_flags(metric, outside)
    np.testing.assert_array_equal(ok, outside.in_domain)
    assert not ok[0] and ok[-1] and guarantee_flags(metric, inside).all()
    # min_norm holds dE/dt = -2 LAMBDA E at each sample while the constraint
    # is active: inside the domain the energy follows its envelope to 1%.
    energy = riemannian_energy(metric, inside)
    envelope = certified_envelope(energy, inside.timepts, 2 * metric.LAMBDA, np.ones(401, bool))
    assert np.nanmax(energy / envelope) < 1.01
    png = plot_simulations(metric, results, tmp_path / "dibox_simulation.png", target)
    assert png.read_bytes()[:4] == b"\x89PNG"
    report = (box_out / "dibox_report.md").read_text()
    assert "Riemannian energy E(t) against its certified envelope" in report
    assert "times its envelope" in report and "steps outside the guarantee" in report


def test_analysis_runs_get_the_geodesic_energy():
    # Without inputs there is no controller: the energy is computed from the
    # geodesic, and for a constant metric it is dx' M dx exactly.
    from types import SimpleNamespace

    from sosccm.report import riemannian_energy

    M = np.array([[2.0, 0.5], [0.5, 1.0]])
    W = np.linalg.inv(M)
    metric = SimpleNamespace(
        NSTATES=2, NINPUTS=0, LAMBDA=0.5, STATE_NAMES=("a", "b"), INPUT_NAMES=(),
        W=lambda x: np.broadcast_to(W, np.shape(x)[:-1] + (2, 2)),
        dW_dx=lambda x: np.zeros(np.shape(x)[:-1] + (2, 2, 2)),
        f=lambda x: -np.asarray(x), B=lambda x: np.zeros(np.shape(x) + (0,)), rho=None,
        in_domain=lambda x: np.ones(np.shape(x)[:-1], bool), DOMAIN={"kind": "global"},
    )  # fmt: skip
    states = np.array([[1.0, 0.0], [0.5, -0.5]])
    res = SimpleNamespace(
        energies=np.full(2, np.nan), timepts=np.array([0.0, 1.0]), states=states,
        reference=SimpleNamespace(states=np.zeros((2, 2))), diagnostics=[None, None],
    )  # fmt: skip
    np.testing.assert_allclose(riemannian_energy(metric, res), [2.0, 0.5 - 0.25 + 0.25], rtol=1e-9)


def test_simulate_writes_the_file_name_synth_uses(box_out):
    synth_plots = json.loads((box_out / "synth.json").read_text())["files"]["plots"]
    assert str(box_out / "dibox_simulation.png") in synth_plots
    before = (box_out / "dibox_simulation.png").stat().st_mtime_ns
    proc = run_cli("simulate", box_out / "dibox_metric.py", "--horizon", "2", "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["plot"] == str(box_out / "dibox_simulation.png")
    assert (box_out / "dibox_simulation.png").stat().st_mtime_ns > before
    assert not list(box_out.glob("*_metric_simulation.png"))


def test_json_keys_have_no_spaces_and_one_name_per_thing(box_out, tmp_path):
    documents = {"synth": json.loads((box_out / "synth.json").read_text())}
    for name, args in {
        "verify": ["verify", box_out / "dibox.cert.json", "--json"],
        "verify_module": [
            "verify", box_out / "dibox.cert.json", "--module", box_out / "dibox_metric.py",
            "--json",
        ],
        "simulate": ["simulate", box_out / "dibox_metric.py", "--horizon", "1", "--json",
                     "-o", tmp_path / "s.png"],
        "export": ["export", box_out / "dibox.cert.json", tmp_path / "bundle", "--json"],
    }.items():  # fmt: skip
        proc = run_cli(*args)
        assert proc.returncode == 0, proc.stderr
        documents[name] = json.loads(proc.stdout)
    for name, doc in documents.items():
        spaced = [(where, key) for where, key in _keys(doc) if " " in key]
        assert not spaced, (name, spaced)
        # One spelling: "verified" for the verdict, "times" for the seconds.
        assert doc["verified"] is True, name
        assert "proved" not in doc and "time" not in doc, name
    assert set(documents["verify"]["times"]) == {"verify"}
    assert documents["verify"]["times"]["verify"] > 0
    assert {"build", "solve", "verify", "total", "command"} <= set(documents["synth"]["times"])


def test_the_wrong_command_for_a_file_gets_a_hint(box_out, tmp_path):
    proc = run_cli("verify", box_out.parent / "dibox.yaml")
    assert proc.returncode == 2
    assert "this is a system file, not a certificate: use 'sosccm synth" in proc.stderr
    proc = run_cli("export", box_out.parent / "dibox.yaml", tmp_path / "b")
    assert proc.returncode == 2 and "use 'sosccm synth" in proc.stderr
    proc = run_cli("synth", box_out / "dibox.cert.json", "-o", tmp_path / "o")
    assert proc.returncode == 2
    assert "this looks like a certificate, not a system file: use 'sosccm verify" in proc.stderr
    # Whatever the file is called: the content decides too.
    renamed = tmp_path / "system.txt"
    renamed.write_text(BOX_SYSTEM)
    proc = run_cli("verify", renamed)
    assert proc.returncode == 2 and "use 'sosccm synth" in proc.stderr
    # A plain bad certificate gets no such hint.
    broken = tmp_path / "broken.cert.json"
    broken.write_text("{")
    proc = run_cli("verify", broken)
    assert proc.returncode == 2 and "invalid JSON" in proc.stderr and "synth" not in proc.stderr


def test_export_takes_the_directory_as_an_argument_or_an_option(box_out, tmp_path):
    cert = box_out / "dibox.cert.json"
    for args, where in (
        ([tmp_path / "positional"], "positional"),
        (["--standalone", tmp_path / "option"], "option"),
    ):
        proc = run_cli("export", cert, *args, "--json")
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["files"]["module"] == str(
            tmp_path / where / "dibox_metric.py"
        )
        assert (tmp_path / where / "sosccm_runtime" / "controller.py").is_file()
    proc = run_cli("export", cert)
    assert proc.returncode == 2 and "name the output directory" in proc.stderr
    proc = run_cli("export", cert, tmp_path / "a", "--standalone", tmp_path / "b")
    assert proc.returncode == 2 and "two output directories" in proc.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_runs_without_a_controller_are_flagged_by_the_states():
    # Contraction analysis has no controller (diagnostics None): a sample is
    # covered when the state and the reference are in the domain.
    from types import SimpleNamespace

    from sosccm.report import guarantee_flags

    metric = SimpleNamespace(in_domain=lambda x: np.linalg.norm(x, axis=-1) <= 2.0)
    res = SimpleNamespace(
        timepts=np.arange(4.0),
        states=np.array([[2.5, 0.0], [2.1, 0.0], [1.5, 0.0], [0.5, 0.0]]),
        reference=SimpleNamespace(states=np.array([[0.0, 0.0], [0, 0], [0, 0], [3.0, 0]])),
        diagnostics=[None] * 4,
    )
    np.testing.assert_array_equal(guarantee_flags(metric, res), [False, False, True, False])
