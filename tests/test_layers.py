"""The layering docs/architecture.md draws, checked on every module's imports (also the
ones inside functions): language -> runtime -> motion -> robots, vision beside, session
above them, the rooms (labs, batch, debug, editor) above session, the CLI and its front
ends (repl.py, live.py) on top, and geometry/ (rotations, poses) under all of them,
importing none. links/ is a robot and a camera behind a network: it
stands beside robots/ and vision/, and the composition root builds it like a backend."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "matrol"
FRONT_ENDS = ("matrol.cli", "matrol.repl", "matrol.live")
ROOMS = ("labs", "batch", "debug", "editor")
BELOW = {
    "geometry": tuple(
        f"matrol.{layer}"
        for layer in ("language", "runtime", "motion", "robots", "vision", "links", "session")
    )
    + tuple(f"matrol.{room}" for room in ROOMS),
    "robots": ("matrol.language", "matrol.runtime", "matrol.motion", "matrol.session")
    + ("matrol.vision",)
    + tuple(f"matrol.{room}" for room in ROOMS),
    "motion": ("matrol.language", "matrol.runtime", "matrol.session", "matrol.vision")
    + tuple(f"matrol.{room}" for room in ROOMS),
    "language": ("matrol.runtime", "matrol.session") + tuple(f"matrol.{r}" for r in ROOMS),
    "runtime": ("matrol.session",) + tuple(f"matrol.{room}" for room in ROOMS),
    "session": tuple(f"matrol.{room}" for room in ROOMS),
    "links": ("matrol.language", "matrol.runtime", "matrol.session")
    + tuple(f"matrol.{room}" for room in ROOMS),
}
"""What each layer must not import (on top of the front ends, which nothing below imports)."""


def imports(path: Path) -> set[str]:
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def layer_modules():
    layers = ("geometry", "language", "runtime", "motion", "robots", "vision", "links", "session")
    for layer in (*layers, *ROOMS):
        for path in sorted((PACKAGE / layer).rglob("*.py")):
            yield pytest.param(layer, path, id=str(path.relative_to(PACKAGE)))


@pytest.mark.parametrize(("layer", "path"), list(layer_modules()))
def test_no_module_imports_a_layer_above_it(layer: str, path: Path) -> None:
    banned = FRONT_ENDS + BELOW.get(layer, ())
    wrong = sorted(m for m in imports(path) if m.startswith(banned))
    assert not wrong, f"{path.relative_to(PACKAGE)} ({layer}) imports {wrong}"
