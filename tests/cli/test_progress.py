"""Progress on a terminal: one line per phase with its time, a live timer, search steps."""

from __future__ import annotations

import io
import json
import os
import pty
import re
import shutil
import subprocess
import sys
import time

from sosccm.cli import Progress
from sosccm.cli.commands import SEARCH_TABLE_HEADER, search_table_row

# lambda is capped at 1 by the uncontrolled x1' = -x1: the bisection on
# (0, 2] with tol 0.25 tries 2 and 1 (infeasible), then 0.5 and 0.75 (proved).
RATE_CAP = """\
name: ratecap
states: [x1, x2]
inputs: [u]
dynamics:
  x1: -x1
  x2: x1
input_matrix: [[0], [1]]
metric:
  degree: 0
  rho_degree: 0
  lambda: {maximize: true, upper: 2, tol: 0.25}
"""


def test_each_phase_line_ends_with_its_elapsed_time():
    out = io.StringIO()
    progress = Progress(True, live=False, stream=out)
    progress("first")
    time.sleep(0.05)
    progress.note("a row")
    progress("second")
    progress.close()
    progress.close()  # idempotent
    lines = out.getvalue().splitlines()
    assert lines[:2] == ["sosccm: first", "sosccm: a row"]
    assert re.fullmatch(r"sosccm: first \((0\.[0-9]) s\)", lines[2])
    assert lines[3] == "sosccm: second"
    assert re.fullmatch(r"sosccm: second \(0\.0 s\)", lines[4]) and len(lines) == 5


def test_the_live_line_is_redrawn_with_a_running_clock(monkeypatch):
    monkeypatch.setattr(Progress, "INTERVAL", 0.02)
    out = io.StringIO()
    progress = Progress(True, stream=out)
    progress("solving")
    time.sleep(0.3)
    progress.close()
    text = out.getvalue()
    # Several redraws in place (carriage return, erase line), then the final line.
    assert text.count("\r\x1b[K") >= 5
    assert text.endswith("\n") and re.search(r"sosccm: solving \(0\.[2-9] s\)\n$", text)
    # Disabled: nothing at all, and no thread.
    quiet = io.StringIO()
    progress = Progress(False, stream=quiet)
    progress("solving")
    progress.note("row")
    progress.close()
    assert quiet.getvalue() == "" and progress._thread is None


def test_search_table_rows_line_up_with_the_header():
    row = search_table_row(3, {"lambda": 0.75, "status": "verified", "solve": 0.0231}, 1.5)
    assert row == "     3        0.75  verified        0.02 s     1.5 s"
    assert len(row) == len(SEARCH_TABLE_HEADER)
    assert search_table_row(1, {"lambda": 2.0, "status": "infeasible"}, 0.2).split()[3] == "-"


def _command() -> list[str]:
    exe = shutil.which("sosccm")
    return [exe] if exe else [sys.executable, "-m", "sosccm.cli"]


def _run_on_a_terminal(*args):
    """Run sosccm with stderr on a pseudo-terminal and stdout on a pipe."""
    main, sub = pty.openpty()
    proc = subprocess.Popen([*_command(), *map(str, args)], stdout=subprocess.PIPE, stderr=sub)
    os.close(sub)
    chunks = []
    while True:
        try:
            chunk = os.read(main, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    stdout = proc.stdout.read().decode()
    proc.wait(timeout=300)
    os.close(main)
    return proc.returncode, stdout, b"".join(chunks).decode()


def test_a_search_on_a_terminal_shows_its_steps_and_total_time(tmp_path):
    (tmp_path / "ratecap.yaml").write_text(RATE_CAP)
    code, stdout, terminal = _run_on_a_terminal(
        "synth", tmp_path / "ratecap.yaml", "-o", tmp_path / "out", "--json"
    )
    assert code == 0, terminal
    summary = json.loads(stdout)  # stdout stays clean JSON
    assert summary["lambda"] == 0.75
    assert [s["lambda"] for s in summary["search"]["steps"]] == [2.0, 1.0, 0.5, 0.75]
    screen = [line.split("\r\x1b[K")[-1] for line in terminal.replace("\r\n", "\n").split("\n")]
    rows = [line for line in screen if re.match(r"sosccm: +[1-4]  ", line)]
    assert [row.split()[1:4] for row in rows] == [
        ["1", "2", "infeasible"],
        ["2", "1", "infeasible"],
        ["3", "0.5", "verified"],
        ["4", "0.75", "verified"],
    ]
    assert any(re.search(r"bisecting on lambda .* \([0-9.]+ s\)$", line) for line in screen)
    assert any(re.search(r"writing the report and plots \([0-9.]+ s\)$", line) for line in screen)
    # The human summary (on stderr with --json) gives the time of the whole search.
    assert any(re.match(r"  search: 4 steps in [0-9.]+ s \(solves", line) for line in screen)
    report = (tmp_path / "out" / "ratecap_report.md").read_text()
    assert "The search took 4 step(s)" in report
    # --quiet: nothing on the terminal, even so.
    code, stdout, terminal = _run_on_a_terminal(
        "synth", tmp_path / "ratecap.yaml", "-o", tmp_path / "out", "--quiet"
    )
    assert code == 0 and stdout == "" and terminal == ""


def test_clarabel_iterations_reach_the_live_line_and_not_stdout(capfd):
    from sosccm.cli import solver_iterations

    out = io.StringIO()
    progress = Progress(True, stream=out)
    progress("solving")
    log = (
        "           Clarabel.rs v0.11.1  -  Clever Acronym\n"
        "iter    pcost        dcost       gap       pres      dres      k/t        mu       step\n"
        "  0  +6.1393e-01  +6.1393e-01  1.11e-16  6.56e-01  4.78e-01  1.00e+00  2.03e+00   ------\n"
        " 17  +2.6233e+00  +2.6233e+00  4.15e-08  5.22e-13  6.53e-13  1.09e-07  7.43e-12  8.80e-01\n"
    )
    with solver_iterations(progress):
        os.write(1, log.encode())  # as native code writes: straight to fd 1
    assert progress._detail == "solve 1, iteration 17: gap 4.15e-08, residuals 5.22e-13 / 6.53e-13"
    progress._draw()
    assert out.getvalue().endswith(
        "s  [solve 1, iteration 17: gap 4.15e-08, residuals 5.22e-13 / 6.53e-13]"
    )
    progress.close()
    assert capfd.readouterr().out == ""  # nothing of the log reached stdout
