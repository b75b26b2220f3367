"""The layout of docs/architecture.md, checked on the import graph: each layer imports
only from the layers below it, and no scenario imports another."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "drapesim"

FORBIDDEN = {
    # layer (a subpackage or module): what it must not import from
    "kernels": ("contact", "forming", "scenarios", "solver", "state", "model", "control",
                "run", "materials", "config", "post", "io", "cli", "api", "sweep"),
    "contact": ("forming", "scenarios", "solver", "run", "cli", "api", "sweep", "post"),
    "forming": ("scenarios", "cli", "api", "sweep"),
    "control": ("forming", "scenarios", "solver", "contact", "cli", "api"),
    "state": ("forming", "scenarios", "contact", "control", "cli", "api"),
    "model": ("forming", "scenarios", "contact", "control", "solver", "state", "cli",
              "api"),
    "solver": ("forming", "scenarios", "contact", "cli", "api", "sweep"),
    "post": ("scenarios", "forming", "solver", "cli", "api", "sweep"),
    "massmatrix": ("forming", "scenarios", "contact", "control", "solver", "state",
                   "model", "cli", "api"),
    "part": ("forming", "scenarios", "contact", "control", "solver", "state", "model",
             "massmatrix", "cli", "api"),
    "provenance": ("kernels", "contact", "forming", "scenarios", "solver", "state",
                   "model", "control", "run", "materials", "config", "post", "io", "cli",
                   "api", "sweep"),
}


def _imports(path: Path) -> set[str]:
    """The drapesim modules a file imports (dotted, without the package name), at any
    depth of the file (the lazy imports in functions count too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found.update(n[len("drapesim."):] for n in names if n.startswith("drapesim."))
    return found


def _layer_files(layer: str) -> list[Path]:
    folder = PACKAGE / layer
    return sorted(folder.glob("*.py")) if folder.is_dir() else [PACKAGE / f"{layer}.py"]


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_a_layer_imports_only_from_below(layer):
    files = _layer_files(layer)
    assert files and all(f.is_file() for f in files)
    bad = [f"{f.relative_to(PACKAGE)} imports drapesim.{m}" for f in files
           for m in sorted(_imports(f))
           if m.split(".")[0] in FORBIDDEN[layer]]
    assert not bad, bad


def test_no_scenario_imports_another():
    scenarios = {f.stem for f in (PACKAGE / "scenarios").glob("*.py") if f.stem != "__init__"}
    assert {"hemisphere", "picture_frame", "drape"} <= scenarios
    bad = [f"{name} imports {m}" for name in sorted(scenarios)
           for m in _imports(PACKAGE / "scenarios" / f"{name}.py")
           if m.startswith("scenarios.") and m.split(".")[1] in scenarios - {name}]
    assert not bad, bad


def test_the_layout_check_sees_an_import():
    # (the check itself: a lazy import inside a function is found)
    imports = _imports(PACKAGE / "scenarios" / "hemisphere.py")
    assert "forming.setup" in imports and "run" in imports
