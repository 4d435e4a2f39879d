"""The notebooks run top to bottom, draw their plots, and are stored executed.

Each notebook is executed with nbclient on a kernel that runs the current
interpreter (a kernelspec written to a temporary ``JUPYTER_PATH``), so the
test does not depend on which ``python`` a pre-installed ``python3``
kernelspec would start. Plots are saved by the notebooks to
``$SOSCCM_NOTEBOOK_OUTPUT`` and shown inline, and both are checked.

The notebooks are stored *with* their outputs, so that they read on GitHub
with the plots: ``python notebooks/execute.py`` regenerates them. The
stored copies must hold every code cell's output (no cell left unrun, no
error), the plots as PNG, and stay small.
"""

from __future__ import annotations

import base64
import json
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = Path(__file__).resolve().parents[2] / "notebooks"
KERNEL = "sosccm-test-python"
# notebook -> the PNG files it must write
PLOTS = {
    "01_getting_started.ipynb": ["01_tracking.png"],
    "02_theory_check.ipynb": ["02_theory_check.png"],
    "03_python_api.ipynb": ["03_python_api.png"],
    "04_pvtol.ipynb": ["04_pvtol.png"],
}
# Notebooks whose run takes minutes (a PVTOL synthesis): executed with -m slow.
SLOW = {"04_pvtol.ipynb"}


@pytest.fixture(scope="module")
def kernel_path(tmp_path_factory) -> Path:
    """A JUPYTER_PATH holding a kernelspec for ``sys.executable``."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "sosccm tests", "language": "python"})
    )
    return root


def test_every_notebook_is_listed():
    assert sorted(p.name for p in NOTEBOOKS.glob("*.ipynb")) == sorted(PLOTS)


#: Largest stored notebook and stored PNG (outputs at modest dpi; see notebooks/execute.py).
MAX_NOTEBOOK_BYTES = 250_000
MAX_PNG_BYTES = 150_000


@pytest.mark.parametrize("name", sorted(PLOTS))
def test_notebook_is_stored_executed_with_its_plots(name):
    path = NOTEBOOKS / name
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert path.stat().st_size <= MAX_NOTEBOOK_BYTES
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    counts = [cell.execution_count for cell in code]
    regenerate = "run python notebooks/execute.py"
    assert counts == list(range(1, len(code) + 1)), f"not run top to bottom: {regenerate}"
    outputs = [out for cell in code for out in cell.outputs]
    assert not [out for out in outputs if out.output_type == "error"], regenerate
    pngs = [out.data["image/png"] for out in outputs if "image/png" in out.get("data", {})]
    assert len(pngs) == len(PLOTS[name]), f"the stored plots are missing: {regenerate}"
    for png in pngs:
        raw = base64.b64decode(png)
        assert raw[:8] == b"\x89PNG\r\n\x1a\n" and 1000 < len(raw) <= MAX_PNG_BYTES
    assert nb.metadata["kernelspec"]["name"] == "python3"
    assert all("execution" not in cell.metadata for cell in code), "timings are not stored"


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(PLOTS)]
)
def test_notebook_runs_and_plots(name, kernel_path, tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_path))
    monkeypatch.setenv("SOSCCM_NOTEBOOK_OUTPUT", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOKS / name, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=600,  # per cell: the PVTOL synthesis takes minutes on two busy cores
        kernel_name=KERNEL,
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    client.execute()
    images = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
        if "image/png" in out.get("data", {})
    ]
    assert len(images) >= len(PLOTS[name])
    for png in PLOTS[name]:
        path = tmp_path / png
        assert path.is_file() and path.stat().st_size > 1000
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
