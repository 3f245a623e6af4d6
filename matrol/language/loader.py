"""Reading a MatRoL file, with its INCLUDEs, into one Program.

`INCLUDE "file.mrl"` makes the procedures (LABEL ... RETURN) of another file
available: the included bodies are appended after the including program, behind an
implicit END, so they run only when called. A path is looked up next to the file
that includes it, then in the shipped stdlib/. Each file is included once, which also
ends include cycles.
"""

from __future__ import annotations

from pathlib import Path

from matrol import resources
from matrol.language import ast
from matrol.language.diagnostics import MatrolError, error
from matrol.language.parser import parse


def read_source(path: str | Path) -> str:
    """The text of a MatRoL file, or a MatrolError E004 saying why it cannot be read."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise MatrolError(
            [error("E004", f"cannot read {p}: {reason}", ast.Span(str(p), 0, 0, 0, 0))]
        ) from None


def load_program(path: str | Path, source: str | None = None) -> ast.Program:
    """Parse `path` (or `source` under that name) and splice in what it INCLUDEs."""
    path = str(path)
    text = read_source(path) if source is None else source
    program = parse(text, path)
    included: list[ast.Stmt] = []
    _include(program, Path(path), {Path(path).resolve()}, included)
    if included:
        end = ast.EndStmt(program.body[-1].span if program.body else ast.Span(path, 1, 1, 1, 1))
        program.body = [*program.body, end, *included]
    return program


def resolve_include(name: str, including: Path) -> Path | None:
    for base in (including.parent, resources.data_dir("stdlib")):
        candidate = base / name
        if candidate.is_file():
            return candidate
    return None


def _include(program: ast.Program, path: Path, seen: set[Path], out: list[ast.Stmt]) -> None:
    for stmt in ast.walk_statements(program.body):
        if not isinstance(stmt, ast.Include):
            continue
        found = resolve_include(stmt.path, path)
        if found is None:
            raise MatrolError(
                [
                    error(
                        "E111",
                        f"included file {stmt.path!r} not found",
                        stmt.span,
                        hint=f"looked next to {path.name} and in the stdlib",
                    )
                ],
                program.source,
            )
        key = found.resolve()
        if key in seen:
            continue  # included once already (or a cycle, which this also ends)
        seen.add(key)
        child = parse(read_source(found), str(found))
        _include(child, found, seen, out)
        out.extend(child.body)
