"""The code in the user documentation runs, as written, top to bottom.

Each document in :data:`DOCS` is executed in a fresh temporary directory
that holds a link to the repository's ``examples/``, so a block may name
``examples/systems/...`` as the README does:

* every ```` ```python ```` block runs with ``exec`` in one namespace per
  document (later blocks use what earlier ones defined, as a reader would);
* every line of a ```` ```bash ```` block that starts with ``sosccm `` runs
  through :func:`sosccm.cli.main` and must exit 0 (other shell lines, such
  as ``pip install``, are shown to the reader but not run);
* a block whose info string says ``requires=<module>`` (```` ```python
  requires=control ````) runs only when that module imports; otherwise it is
  left out with a printed reason, and no later block may depend on it.

``sys.path``, ``sys.modules`` and the working directory are restored after
each document, so a document that imports a generated module or the
standalone ``sosccm_runtime`` leaves nothing behind.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ["docs/api.md", "docs/runtime.md"]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```\s*$", re.MULTILINE | re.DOTALL)


def blocks(text: str) -> list[tuple[str, dict[str, str], str, int]]:
    """``(language, options, code, line)`` of every fenced block of a Markdown text."""
    found = []
    for match in FENCE.finditer(text):
        words = match.group(1).split()
        language = words[0] if words else ""
        options = dict(w.split("=", 1) for w in words[1:] if "=" in w)
        line = text.count("\n", 0, match.start()) + 1
        found.append((language, options, match.group(2), line))
    return found


def test_blocks_are_found_with_their_options():
    text = "a\n```python requires=control\nx = 1\n```\n\n```bash\nsosccm --help\n```\n"
    assert blocks(text) == [
        ("python", {"requires": "control"}, "x = 1\n", 2),
        ("bash", {}, "sosccm --help\n", 6),
    ]


def _run_document(doc: str, tmp_path: Path, capsys) -> list[str]:
    return _run_text((ROOT / doc).read_text(encoding="utf-8"), doc, capsys)


def _run_text(text: str, doc: str, capsys) -> list[str]:
    """Run the blocks of `text`; return the reasons of the blocks left out (also printed)."""
    left_out = []
    found = [b for b in blocks(text) if b[0] in ("python", "bash")]
    assert any(b[0] == "python" for b in found), f"{doc} has no python examples"
    from sosccm.cli import main

    namespace: dict = {"__name__": "__doc_example__"}
    for language, options, code, line in found:
        needed = options.get("requires")
        if needed and importlib.util.find_spec(needed) is None:
            left_out.append(f"{doc}:{line}: block left out: {needed} is not installed")
            with capsys.disabled():
                print("\n" + left_out[-1])
            continue
        where = f"{doc}:{line}"
        if language == "python":
            exec(compile(code, where, "exec"), namespace)  # noqa: S102 - the docs' own code
            continue
        for command in code.splitlines():
            if command.startswith("sosccm "):
                status = main(shlex.split(command)[1:])
                assert status == 0, f"{where}: {command!r} exited {status}"
    return left_out


def test_a_block_needing_a_missing_module_is_left_out_with_a_reason(capsys):
    text = (
        "```python\nvalue = 1\n```\n"
        "```python requires=no_such_module_sosccm\nraise AssertionError\n```\n"
        "```bash\npip install nothing\n```\n"
    )
    left_out = _run_text(text, "doc.md", capsys)
    assert left_out == ["doc.md:4: block left out: no_such_module_sosccm is not installed"]


@pytest.mark.parametrize("doc", DOCS)
def test_document_examples_run(doc, tmp_path, monkeypatch, capsys):
    (tmp_path / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    saved_path, saved_modules = list(sys.path), set(sys.modules)
    try:
        _run_document(doc, tmp_path, capsys)
    finally:
        sys.path[:] = saved_path
        for name in set(sys.modules) - saved_modules:
            if str(getattr(sys.modules[name], "__file__", "")).startswith(str(tmp_path)):
                del sys.modules[name]
