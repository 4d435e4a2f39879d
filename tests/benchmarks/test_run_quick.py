"""``benchmarks/run.py --quick`` runs and prints one complete table.

Only the format is checked, never the times (performance is measured by
the benchmarks themselves, not by tests).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUN = ROOT / "benchmarks" / "run.py"
HEADER = (
    "problem",
    "Gram blocks",
    "eq rows",
    "build s",
    "solve s",
    "verify s",
    "peak MiB",
    "code 1x us",
    "code 10k ms",
    "step med us",
    "step p99 us",
    "status",
)


def run_quick(*extra: str, timeout: float) -> str:
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    proc = subprocess.run(
        [sys.executable, str(RUN), "--quick", *extra],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=timeout,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def table(stdout: str) -> tuple[list[str], list[str]]:
    """(preamble lines, table rows) of the output."""
    lines = stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("problem"))
    assert set(lines[start + 1]) == {"-"}, "the header is followed by a rule"
    rows = []
    for line in lines[start + 2 :]:
        if not line.strip():
            break
        rows.append(line)
    return lines[:start], [lines[start], *rows]


def check_table(stdout: str, prefixes: dict[str, int]) -> list[str]:
    preamble, (header, *rows) = table(stdout)
    text = "\n".join(preamble)
    for word in ("CPUs", "python", "numpy", "scipy", "clarabel", "mode quick"):
        assert word in text, f"machine description lacks {word!r}"
    for title in HEADER:
        assert title in header
    for prefix, count in prefixes.items():
        found = [r for r in rows if r.startswith(prefix)]
        assert len(found) >= count, f"expected {count} {prefix!r} rows, found {len(found)}"
    assert len(rows) == sum(1 for r in rows if any(r.startswith(p) for p in prefixes))
    for row in rows:
        assert "nan" not in row.split() and row.split()[-1], row
    return rows


def test_unknown_group_is_a_usage_error():
    proc = subprocess.run(
        [sys.executable, str(RUN), "--only", "nonsense"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2 and "unknown group" in proc.stderr


def test_quick_run_covers_every_group():
    # About 7-16 s on the 2-core development machine, so not marked slow.
    rows = check_table(
        run_quick(timeout=600),
        {
            "sos:": 2,
            "ccm:": 2,
            "scaling (degree):": 2,
            "scaling (dimension):": 2,
            "scale:": 3,
            "verify:": 2,
            "codegen:": 4,
            "remainder:": 2,
            "runtime:": 6,
            "tube:": 1,
        },
    )
    codegen = [r for r in rows if r.startswith("codegen:")]
    assert all(r.split()[-1] == "ok" for r in codegen)
    # Each codegen row carries both call times: two numbers before the status.
    assert all(float(r.split()[-2]) > 0 and float(r.split()[-3]) > 0 for r in codegen)
    runtime = [r for r in rows if r.startswith("runtime:")]
    assert all(r.split()[-1] == "steps" and int(r.split()[-2]) > 0 for r in runtime)


def test_only_selects_groups():
    rows = check_table(run_quick("--only", "codegen", timeout=180), {"codegen:": 4})
    assert len(rows) == 4
