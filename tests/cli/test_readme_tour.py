"""The README's command-line tour runs verbatim, and its numbers are what it prints."""

from __future__ import annotations

import json
import re
import shlex

import pytest
from cli_helpers import REPO, run_cli

README = (REPO / "README.md").read_text()


def _tour() -> list[list[str]]:
    """The commands of the code block under "## The command line" (comments dropped)."""
    section = README[README.index("## The command line") :]
    start = section.index("```bash") + len("```bash")
    block = section[start : section.index("```", start)]
    commands = [shlex.split(line, comments=True) for line in block.strip().splitlines()]
    assert all(c[0] == "sosccm" for c in commands), commands
    return [c[1:] for c in commands]


def test_the_tour_is_four_commands():
    assert [c[0] for c in _tour()] == ["synth", "verify", "simulate", "export"]


@pytest.mark.slow
def test_the_tour_runs_verbatim_and_the_domain_exit_numbers_hold(tmp_path):
    (tmp_path / "examples").symlink_to(REPO / "examples")
    for args in _tour():
        proc = run_cli(*args, cwd=tmp_path)
        assert proc.returncode == 0, (args, proc.stdout, proc.stderr)
    assert (tmp_path / "ctl" / "ccm3_metric.py").is_file()
    assert (tmp_path / "out" / "ccm3" / "ccm3_simulation.png").is_file()
    # "... --x0 3,0,0` (outside the box ...) reports N of T steps outside the
    # domain, K of them with `u = u_ref`": the numbers the README states.
    command = re.search(r"`(sosccm simulate [^`]*--x0 3,0,0)`", README).group(1)
    claim = re.search(
        r"reports (\d+) of (\d+) steps outside the domain, (\d+) of them\s+with\s+`u = u_ref`",
        README,
    )
    outside, steps, no_feedback = map(int, claim.groups())
    proc = run_cli(*shlex.split(command)[1:], "--json", "-o", tmp_path / "x.png", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    (run,) = json.loads(proc.stdout)["runs"]
    assert (run["outside_domain_steps"], run["steps"]) == (outside, steps)
    assert sum(k for r, k in run["fallback_reasons"].items() if "u = u_ref" in r) == no_feedback
    assert run["final_error"] < 1e-2 * run["initial_error"]  # "and still converges"
