"""Hostile values in the keys this round added: one line, exit 2, nothing written, fast.

Keys: ``parameters``, ``fit_degree``, ``disturbance_fit_degree``, ``units``,
``metric.cone``, ``metric.sparsity``, ``metric.chordal``,
``metric.extensions.{tube,explicit,invariant,remainder}``, analytic dynamics
and an analytic ``disturbance_matrix``. Each
case must be refused by the validator before any fit or solve, with the
file and the key path in the one line, and leave the output directory
absent.
"""

from __future__ import annotations

import contextlib
import copy
import io
import time

import pytest
import yaml

from sosccm.cli import main

BASE = {
    "name": "hostile",
    "states": ["th", "w"],
    "inputs": ["u"],
    "parameters": {"g": 9.81},
    "dynamics": {"th": "w", "w": "-g*sin(th) - w/10"},
    "input_matrix": [[0], [1]],
    "domain": {"box": {"th": ["-pi/2", "pi/2"], "w": [-1, 1]}},
    "metric": {"degree": 0, "rho_degree": 0, "lambda": 0.5, "eps": 0.001},
}

CASES = [
    ("parameters", {"g": "1e999999"}, "parameters"),
    ("parameters", {"g": float("inf")}, "parameters"),
    ("parameters", {"th": 1}, "parameters"),
    ("parameters", {"sin": 1}, "parameters"),
    ("parameters", {"g": 1, "lambda": 2}, "parameters"),
    ("parameters", ["g", 1], "parameters"),
    ("fit_degree", 10**9, "fit_degree"),
    ("fit_degree", -1, "fit_degree"),
    ("fit_degree", "6; rm -rf /", "fit_degree"),
    ("disturbance_fit_degree", 10**9, "disturbance_fit_degree"),
    ("disturbance_fit_degree", True, "disturbance_fit_degree"),
    ("disturbance_fit_degree", "4; rm -rf /", "disturbance_fit_degree"),
    ("disturbance_matrix", [[0], ["tan(th)"]], "disturbance_matrix"),
    ("disturbance_matrix", [[0], ["cos(u)"]], "disturbance_matrix"),
    ("disturbance_matrix", [[0], ["cos(" * 500 + "th" + ")" * 500]], "disturbance_matrix"),
    ("disturbance_matrix", [[0], ["__import__('os').system('true')"]], "disturbance_matrix"),
    ("dynamics", {"th": "w", "w": "__import__('os').system('true')"}, "dynamics"),
    ("dynamics", {"th": "w", "w": "sin(" * 500 + "th" + ")" * 500}, "dynamics"),
    ("dynamics", {"th": "w", "w": "tan(th)"}, "dynamics"),
    ("dynamics", {"th": "w", "w": "sin(u)"}, "dynamics"),
    ("units", {"th": "x" * 60000}, "units"),
    ("units", ["rad"], "units"),
    ("metric.cone", "psd; drop", "metric.cone"),
    ("metric.sparsity", {"bandwidth": 10**9}, "metric.sparsity.bandwidth"),
    ("metric.sparsity", {"bandwidth": -1}, "metric.sparsity.bandwidth"),
    ("metric.sparsity", {"bandwidth": True}, "metric.sparsity.bandwidth"),
    ("metric.sparsity", {"bandwidth": "1; rm -rf /"}, "metric.sparsity.bandwidth"),
    ("metric.sparsity", {"bandwidth": 1, "zeros": []}, "metric.sparsity"),
    ("metric.sparsity", {}, "metric.sparsity"),
    ("metric.sparsity", {"band": 1}, "metric.sparsity"),
    ("metric.sparsity", "banded", "metric.sparsity"),
    ("metric.sparsity", {"zeros": [["th", "th"]]}, "metric.sparsity.zeros[0]"),
    ("metric.sparsity", {"zeros": [["th", "u"]]}, "metric.sparsity.zeros[0]"),
    ("metric.sparsity", {"zeros": [["th", "w", "th"]]}, "metric.sparsity.zeros[0]"),
    ("metric.sparsity", {"zeros": [[["th"], {"w": 1}]]}, "metric.sparsity.zeros[0]"),
    ("metric.sparsity", {"zeros": "th,w"}, "metric.sparsity.zeros"),
    ("metric.sparsity", {"zeros": [["th", "w"]] * 2000}, "metric.sparsity.zeros"),
    ("metric.chordal", "yes please", "metric.chordal"),
    ("metric.chordal", 1, "metric.chordal"),
    ("metric.extensions", {"tube": {"nonsense": 1}}, "metric.extensions"),
    ("metric.extensions", {"no_such_extension": {}}, "metric.extensions"),
    ("metric.extensions", {"remainder": {"rate_shift": -0.01}}, "rate_shift"),
    ("metric.extensions", {"remainder": {"rate_shift": float("nan")}}, "rate_shift"),
    ("metric.extensions", {"remainder": {"rate_shift": 1e300}}, "rate_shift"),
    ("metric.extensions", {"remainder": {"rate_shift": "0.01; rm -rf /"}}, "rate_shift"),
    ("metric.extensions", {"remainder": {"slack": 1}}, "metric.extensions"),
]


def _set(data: dict, path: str, value) -> dict:
    out = copy.deepcopy(data)
    *parents, last = path.split(".")
    node = out
    for key in parents:
        node = node[key]
    node[last] = value
    return out


@pytest.mark.parametrize(("path", "value", "named"), CASES, ids=[c[0] for c in CASES])
def test_hostile_value_is_one_line_exit_2_nothing_written(tmp_path, path, value, named):
    system = tmp_path / "hostile.yaml"
    system.write_text(yaml.safe_dump(_set(BASE, path, value), width=10**7))
    outdir = tmp_path / "out"
    err = io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = main(["synth", str(system), "-o", str(outdir), "--quiet"])
    elapsed = time.perf_counter() - start
    lines = [line for line in err.getvalue().splitlines() if line.strip()]
    assert status == 2, err.getvalue()
    assert len(lines) == 1 and str(system) in lines[0] and named in lines[0], lines
    assert not outdir.exists()
    assert elapsed < 10.0
