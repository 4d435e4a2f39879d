"""What a user sees: loud domain exits, file names, JSON keys, hints (issue 19)."""

from __future__ import annotations

import json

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
