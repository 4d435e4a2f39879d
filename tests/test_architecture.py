"""The architecture of docs/architecture.md, enforced on the source.

Every import of every module under ``sosccm/`` (top-level and inside
functions) is read with ``ast``: imports go to the same or a lower layer
only, there is no import cycle between modules except the documented
``poly.polynomial`` <-> ``poly.sympy_io`` pair, and no module imports an
underscore name of another package's module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import sosccm

ROOT = Path(sosccm.__file__).parent

# docs/architecture.md, "Layers": package -> layer.
LAYERS = {
    "errors": 0,
    "_files": 0,
    "_validate": 0,
    "exact": 0,
    "certificate": 1,
    "limits": 1,
    "verify": 2,
    "poly": 2,
    "expression": 2,
    "runtime": 2,
    "sos": 3,
    "codegen": 3,
    "ccm": 4,
    "systemfile": 5,
    "report": 5,
    "tube_report": 5,
    "pipeline": 5,
    "cli": 6,
    "sweep": 6,
    "montecarlo": 6,
}
ALLOWED_CYCLES = {frozenset({"sosccm.poly.polynomial", "sosccm.poly.sympy_io"})}
# The runtime is copied standalone into other projects: numpy and itself only.
RUNTIME_ALLOWED = {"numpy"}
# ... and, inside the function of an option that needs them, these.
RUNTIME_OPTIONAL = {"scipy", "control"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, runtime_only: bool = False) -> list[tuple[str, list[str], int]]:
    """(imported module, imported names, line) of every import in a file.

    Imports under ``if TYPE_CHECKING:`` never run and are left out when
    `runtime_only` is set (for the cycle test).
    """
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text())
    skipped = set()
    if runtime_only:
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                skipped |= {id(n) for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((target, [a.name for a in node.names], node.lineno))
    return out


def _function_level(path: Path) -> set[int]:
    """Lines of imports made inside functions (they run only when called)."""
    lines = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for inner in ast.walk(node):
                if isinstance(inner, ast.Import | ast.ImportFrom):
                    lines.add(inner.lineno)
    return lines


def _package(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "sosccm" or len(parts) < 2:
        return None
    return parts[1]


SOURCES = sorted(p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_package_has_a_layer():
    packages = {_package(_module_name(p)) for p in SOURCES} - {None}
    assert packages <= set(LAYERS), (
        f"add to LAYERS (and docs/architecture.md): {packages - set(LAYERS)}"
    )


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_go_down_the_layers(path):
    here = _package(_module_name(path))
    lazy = _function_level(path)
    for target, _names, line in _imports(path):
        there = _package(target)
        if here == "runtime":
            top = target.split(".")[0]
            optional = line in lazy and top in RUNTIME_OPTIONAL
            assert there == "runtime" or top in RUNTIME_ALLOWED | _STDLIB or optional, (
                f"{path.name}:{line}: the runtime imports {target}"
            )
            continue
        if there is None or here is None:
            continue
        assert LAYERS[there] <= LAYERS[here], (
            f"{path.relative_to(ROOT)}:{line}: {here} (layer {LAYERS[here]}) imports {target} "
            f"(layer {LAYERS[there]})"
        )


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_underscore_names_of_other_packages(path):
    here = _package(_module_name(path))
    for target, names, line in _imports(path):
        if _package(target) in (None, here):
            continue
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
        private += [p for p in target.split(".")[2:] if p.startswith("_")]
        assert not private, f"{path.relative_to(ROOT)}:{line}: imports {private} from {target}"


def test_no_import_cycles():
    modules = {_module_name(p): p for p in SOURCES}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for m, p in modules.items():
        for target, names, _ in _imports(p, runtime_only=True):
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in modules]
            graph[m].update(submodules)
            # A name that is not a submodule is read from the package: its __init__ runs.
            if target in modules and len(submodules) < max(len(names), 1):
                graph[m].add(target)
        graph[m].discard(m)
    cycles = set()
    for start in graph:
        stack, seen = [(start, [start])], set()
        while stack:
            node, trail = stack.pop()
            for nxt in graph[node]:
                if nxt == start and len(trail) > 1:
                    cycles.add(frozenset(trail))
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*trail, nxt]))
    unexpected = [sorted(c) for c in cycles if c not in ALLOWED_CYCLES]
    assert not unexpected, f"import cycles: {unexpected}"
    assert ALLOWED_CYCLES <= cycles  # the documented one is seen: the search works


def test_the_verifier_and_the_certificate_import_no_synthesis_code():
    forbidden = ("poly", "sos", "ccm", "systemfile", "codegen", "cli", "pipeline", "report")
    for path in SOURCES:
        here = _package(_module_name(path))
        if here not in ("verify", "certificate", "exact"):
            continue
        for target, _, line in _imports(path):
            assert _package(target) not in forbidden, f"{path.name}:{line}: imports {target}"
            assert target.split(".")[0] not in ("sympy", "cvxpy", "clarabel", "scs"), (
                f"{path.name}:{line}: imports {target}"
            )


_STDLIB = {
    "__future__",
    "abc",
    "collections",
    "contextlib",
    "dataclasses",
    "enum",
    "functools",
    "itertools",
    "math",
    "time",
    "typing",
    "warnings",
}
