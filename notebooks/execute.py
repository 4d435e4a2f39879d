"""Run the notebooks top to bottom and store their outputs in place.

The notebooks are kept with their executed outputs (text and the PNG plots)
so that they read on GitHub without running anything. After editing a
notebook, or when the library's output changes, regenerate them from the
repository root with the development install (``pip install -e ".[dev]"``,
which brings nbclient, nbformat and ipykernel)::

    python notebooks/execute.py                 # every notebook
    python notebooks/execute.py 02_theory_check  # one (name with or without .ipynb)

Each notebook runs in ``notebooks/`` on a kernel of the current interpreter
(a kernelspec written to a temporary ``JUPYTER_PATH``, so whichever
``python3`` kernel Jupyter would pick does not matter), with matplotlib's
Agg backend. The plots the notebooks save go to a fixed temporary folder,
so the paths printed in the outputs do not change from run to run, and the
per-cell timing metadata nbclient records is dropped, so that a rerun
changes only what the code printed. ``tests/notebooks`` executes the same
notebooks and checks that the stored outputs are current enough to read
(present, without errors, small).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import nbclient
import nbformat

HERE = Path(__file__).resolve().parent
KERNEL = "sosccm-notebooks-python"
#: The kernelspec stored in the notebooks (what Jupyter shows on opening).
STORED_KERNELSPEC = {"display_name": "Python 3", "language": "python", "name": "python3"}


def kernel_path(root: Path) -> Path:
    """Write a kernelspec for ``sys.executable`` under `root`; return `root`."""
    spec = root / "kernels" / KERNEL
    spec.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "sosccm", "language": "python"})
    )
    return root


def execute(path: Path, timeout: int = 600) -> nbformat.NotebookNode:
    """Execute the notebook at `path` (in its folder) and return it with outputs."""
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=timeout, kernel_name=KERNEL, resources={"metadata": {"path": str(path.parent)}}
    )
    client.execute()
    nb.metadata["kernelspec"] = dict(STORED_KERNELSPEC)
    nb.metadata["language_info"] = {"name": "python"}
    for cell in nb.cells:
        cell.metadata.pop("execution", None)
    return nb


def main(argv: list[str]) -> int:
    names = [a if a.endswith(".ipynb") else f"{a}.ipynb" for a in argv]
    paths = [HERE / n for n in names] if names else sorted(HERE.glob("*.ipynb"))
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        print(f"no such notebook: {', '.join(missing)}", file=sys.stderr)
        return 2
    plots = Path(tempfile.gettempdir()) / "sosccm-notebooks"
    shutil.rmtree(plots, ignore_errors=True)
    with tempfile.TemporaryDirectory() as jupyter:
        os.environ["JUPYTER_PATH"] = str(kernel_path(Path(jupyter)))
        os.environ["SOSCCM_NOTEBOOK_OUTPUT"] = str(plots)
        os.environ["MPLBACKEND"] = "Agg"
        for path in paths:
            nb = execute(path)
            nbformat.validate(nb)
            nbformat.write(nb, path)
            print(f"{path.name}: {path.stat().st_size / 1024:.0f} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
