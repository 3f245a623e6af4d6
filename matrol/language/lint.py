"""Static checks on a MatRoL program, without running it.

`lint(program)` returns diagnostics sorted by (line, col); `lint_source(source, path)`
first parses (with the INCLUDEd files, as matrol.language.loader splices them), so
syntax errors come back as diagnostics too: it never raises for bad MatRoL. The checks
and their codes (matrol.language.rules.RULES):

- labels: GOSUB/GOTO to an undefined label (E101), a duplicate LABEL (E102);
- control flow, on a graph with one node per statement (below): RETURN reachable from
  the main program (E103), a subroutine falling into the next LABEL (W201),
  unreachable code (W202);
- frames: a numbered frame used where no FRAME statement can have set it (E104);
- FOR/NEXT variables that differ (E105);
- constants (a small folder over literals): SPEED/ACC outside (0, 1] (E106), a 7-vector
  whose quaternion is off unit length by more than 1% (W203), a constant pose that is
  not a pose (E110), a constant pose the robot cannot reach (E108, inverse kinematics);
- `!` blocks that are not valid Python (E107), names Python reserves (E003: `in`,
  `lambda`; expressions compile to Python), unknown TRAJECTORY modes (E109), GLOBALs
  never used (W204).

Control flow (matrol.language.analysis.Flow). Each statement is a node, plus one node
per REPEAT for its UNTIL test.
Edges: to the next statement (fall), GOTO to its label (jump), GOSUB both to the next
statement (it comes back) and to its label (call), FOR and UNTIL back to the loop
start; RETURN, STOP and END have none. The main program is what the first statement
reaches without following calls; a subroutine is what a procedure's label reaches (a
GOSUB target, or a label that neither the main program nor a GOTO reaches: a library
file's procedures are called from the file that INCLUDEs it). Falling into another
procedure's label is W201; falling into a GOTO's label (a loop inside a subroutine) is
not. Code reached from neither the entry nor any label is unreachable; an END is
exempt (the BASIC end-of-listing mark).

Frames (E104) are checked along that flow: a use is an error when no path from the
entry (following calls, and from every RETURN back to every GOSUB) passes a FRAME
statement for that number. This is sound, never a false error, as long as frames are
only set by FRAME statements; unreachable uses are left to W202 unless the frame is
defined nowhere at all.
"""

from __future__ import annotations

import ast as pyast
import difflib
import math
import re
from functools import cache, lru_cache
from pathlib import Path

import numpy as np

from matrol.geometry.pose import (
    as_frame,
    frame_to_pose,
    offset_frame,
    offset_tool,
    pose_to_frame,
    quat_norm_error,
)
from matrol.language import ast
from matrol.language.analysis import FALL, IDENTIFIER, JUMP, Facts, Flow, analyze
from matrol.language.cache import cache_file, read_json, write_json
from matrol.language.diagnostics import Diagnostic, Fix, MatrolError, Related, error, warning
from matrol.language.loader import load_program
from matrol.language.rules import TRAJECTORY_MODES, escape_syntax_error, is_fraction

QUAT_TOLERANCE = 0.01
"""W203 above this | |q| - 1 |: the listing's 0.707 (|q| = 0.99985) passes."""
REACH_POS_TOL = 1e-3
REACH_ORI_TOL = 1e-2
"""E108 only when IK misses by more than 1 mm or about 0.6 deg: a hair is reachable."""
ROBOT = "pa10"
_MAX_FOLD_DEPTH = 64  # deeper expressions are simply not treated as constants


def lint_source(
    source: str,
    path: str = "<input>",
    *,
    check_reach: bool = True,
    sources: dict[str, str] | None = None,
) -> list[Diagnostic]:
    """Lint the file `path` whose text is `source`, with the procedures it INCLUDEs.

    Syntax errors and missing INCLUDEs are returned as diagnostics. The INCLUDEd code
    is what defines the labels and frames a program uses from a library, and the
    program is what calls and feeds the library's procedures, so they are linted
    together: diagnostics in an included file come back at that file's path, after
    `path`'s own. `sources`, if given, receives the text of every file linted, by the
    path its diagnostics carry (Program.sources).
    """
    try:
        program = load_program(path, source)
    except MatrolError as exc:
        if sources is not None and exc.source is not None and exc.diagnostics:
            sources[exc.diagnostics[0].span.path] = exc.source
        return _sorted(exc.diagnostics)
    if sources is not None:
        sources.update(program.sources)
    diags = lint(program, check_reach=check_reach)
    return [d for d in diags if d.span.path == path] + [d for d in diags if d.span.path != path]


def lint(program: ast.Program, *, check_reach: bool = True) -> list[Diagnostic]:
    """Every diagnostic for `program`, sorted by (line, col)."""
    diags: list[Diagnostic] = []
    lines = program.source.split("\n")  # as the lexer counts lines (not \f, \v)
    analysis = analyze(program)
    flow, facts = analysis.flow, analysis.facts
    _check_labels(flow, diags)
    _check_flow(flow, diags)
    _check_frames(flow, facts, diags)
    _check_constants(flow, diags, check_reach)
    _check_statements(flow, facts, (program.path, lines), program.sources, diags)
    return _sorted(diags)


def _sorted(diags: list[Diagnostic]) -> list[Diagnostic]:
    return sorted(diags, key=lambda d: (d.span.line, d.span.col, d.code))


# ---- labels and control flow ------------------------------------------------------------


def _name_span(stmt: ast.Stmt, name: str) -> ast.Span:
    """The span of the name that ends `stmt` (GOSUB x, GOTO x, LABEL x)."""
    s = stmt.span
    return ast.Span(s.path, s.end_line, max(1, s.end_col - len(name)), s.end_line, s.end_col)


def _check_labels(flow: Flow, diags: list[Diagnostic]) -> None:
    names = list(flow.labels)
    for stmt in flow.stmts[: flow.n_stmts]:
        if isinstance(stmt, ast.Label) and flow.stmts[flow.labels[stmt.name]] is not stmt:
            first = flow.stmts[flow.labels[stmt.name]]
            diags.append(
                error(
                    "E102",
                    f"duplicate LABEL {stmt.name}",
                    _name_span(stmt, stmt.name),
                    f"first defined at line {first.span.line}",
                    "rename one of them; GOSUB and GOTO go to the first",
                    related=(Related(_name_span(first, first.name), "first defined here"),),
                )
            )
        elif isinstance(stmt, (ast.Gosub, ast.Goto)) and stmt.label not in flow.labels:
            keyword = "GOSUB" if isinstance(stmt, ast.Gosub) else "GOTO"
            close = difflib.get_close_matches(stmt.label, names, n=1)
            hint = f"did you mean '{close[0]}'?" if close else f"add LABEL {stmt.label}"
            span = _name_span(stmt, stmt.label)
            fixes = (Fix(span, close[0], f"write '{close[0]}'"),) if close else ()
            diags.append(
                error(
                    "E101",
                    f"{keyword} to undefined label '{stmt.label}'",
                    span,
                    "no LABEL with this name",
                    hint,
                    fixes=fixes,
                )
            )


_TERMINATORS = {ast.StopStmt: "STOP", ast.EndStmt: "END", ast.Goto: "GOTO", ast.Return: "RETURN"}


def _check_flow(flow: Flow, diags: list[Diagnostic]) -> None:
    main = flow.reach([flow.entry], follow_calls=False)
    labels = sorted(set(flow.labels.values()))
    procedures = flow.procedures(main)
    subs = flow.reach(sorted(procedures), follow_calls=True)
    for n in main:
        if n < flow.n_stmts and isinstance(flow.stmts[n], ast.Return):
            diags.append(
                error(
                    "E103",
                    "RETURN reachable outside a subroutine",
                    flow.stmts[n].span,
                    "the main program can get here",
                    _how_main_reaches(flow, main, n),
                )
            )
    warned: set[int] = set()
    for n in subs:
        for t, kind in flow.succ[n]:
            # Into another procedure; a loop label inside one (a GOTO target) is fine.
            if kind != FALL or t not in procedures or t in warned:
                continue
            warned.add(t)
            entry = flow.stmts[_root(subs, n)]
            sub = entry.name if isinstance(entry, ast.Label) else "?"
            label = flow.stmts[t]
            assert isinstance(label, ast.Label)
            s = label.span
            indent = " " * (s.col - 1)  # the label's column, kept for the line it moves to
            at = ast.Span(s.path, s.line, s.col, s.line, s.col)
            diags.append(
                warning(
                    "W201",
                    f"subroutine '{sub}' falls through into LABEL {label.name}",
                    label.span,
                    "reached without RETURN",
                    f"end '{sub}' with RETURN (or GOTO, STOP, END) before this label",
                    related=(Related(entry.span, f"subroutine '{sub}' starts here"),),
                    fixes=(
                        Fix(at, f"RETURN\n{indent}", f"write RETURN before LABEL {label.name}"),
                    ),
                )
            )
    # Every label is an entry point: a GOSUB or GOTO here, or the file that INCLUDEs
    # this one, can go there.
    _check_unreachable(flow, flow.reach([flow.entry, *labels], follow_calls=True), diags)


def _root(parent: dict[int, tuple[int, str] | None], n: int) -> int:
    while (step := parent[n]) is not None:
        n = step[0]
    return n


def _how_main_reaches(flow: Flow, main: dict[int, tuple[int, str] | None], n: int) -> str:
    """Explain how the main program gets to RETURN node `n`: the subroutine it entered."""
    subs = set(flow.referenced_labels((ast.Gosub,)))
    entered: tuple[int, str] | None = None  # (label node, edge kind), nearest the entry
    while (step := main[n]) is not None:
        prev, kind = step
        if n in subs or (entered is None and isinstance(flow.stmts[n], ast.Label)):
            entered = (n, kind)
        n = prev
    if entered is None:
        return "RETURN only ends a subroutine; use STOP or END to end the main program"
    label, kind = entered
    stmt = flow.stmts[label]
    assert isinstance(stmt, ast.Label)
    if kind == JUMP:
        return f"GOTO {stmt.name} jumps into it; call it with GOSUB instead"
    return (
        f"the main program runs on into LABEL {stmt.name} (line {stmt.span.line}); "
        "put STOP before the label"
    )


def _check_unreachable(flow: Flow, reached: dict, diags: list[Diagnostic]) -> None:
    in_dead_run = False
    for i in range(flow.n_stmts):
        stmt = flow.stmts[i]
        if i in reached:
            in_dead_run = False
            continue
        # An END nobody reaches marks the end of a listing (the loader also puts one
        # before INCLUDEd code): harmless, and it neither starts nor ends a dead run.
        if in_dead_run or isinstance(stmt, ast.EndStmt):
            continue
        in_dead_run = True
        prev = flow.stmts[i - 1] if i else None
        if type(prev) in _TERMINATORS:
            label = f"after {_TERMINATORS[type(prev)]} at line {prev.span.line}"
        else:
            label = "no path leads here"
        diags.append(
            warning(
                "W202",
                "unreachable code",
                stmt.span,
                label,
                "remove it, or start it with a LABEL that GOSUB or GOTO names",
            )
        )


# ---- frames ----------------------------------------------------------------------------


def _check_frames(flow: Flow, facts: Facts, diags: list[Diagnostic]) -> None:
    if not facts.frame_uses:
        return
    defs: dict[int, list[ast.FrameDef]] = {}
    for stmt in flow.stmts[: flow.n_stmts]:
        if isinstance(stmt, ast.FrameDef) and isinstance(stmt.key, int):
            defs.setdefault(stmt.key, []).append(stmt)
    bit = {number: 1 << k for k, number in enumerate(sorted(defs))}
    gen = [0] * len(flow.succ)
    for i, stmt in enumerate(flow.stmts[: flow.n_stmts]):
        if isinstance(stmt, ast.FrameDef) and isinstance(stmt.key, int):
            gen[i] = bit[stmt.key]
    defined = _may_define(flow, gen)
    for node, uses in facts.frame_uses.items():
        for ref in uses:
            if ref.number not in defs:
                diags.append(
                    error(
                        "E104",
                        f"frame {ref.number} is never defined",
                        ref.span,
                        "no FRAME statement sets it",
                        f"define it first: FRAME {ref.number} = [x y z qw qx qy qz]",
                    )
                )
            elif node in defined and not defined[node] & bit[ref.number]:
                lines = ", ".join(str(d.span.line) for d in defs[ref.number])
                related = tuple(
                    Related(d.key_span or d.span, f"FRAME {ref.number} is set here")
                    for d in defs[ref.number]
                )
                diags.append(
                    error(
                        "E104",
                        f"frame {ref.number} is used before it is defined",
                        ref.span,
                        "no FRAME statement for it can have run yet",
                        f"FRAME {ref.number} is set at line {lines}, never before this point",
                        related=related,
                    )
                )


def _may_define(flow: Flow, gen: list[int]) -> dict[int, int]:
    """For each node reachable from the entry: the frames some path there has defined.

    Every RETURN goes to one hub node that goes back to every GOSUB (an over-approximation
    of which caller returns where; sound for errors and linear in size). Round-robin
    passes in reverse postorder, so loops and returns settle in a few passes.
    """
    if flow.entry < 0:
        return {}
    hub = len(flow.succ)
    hub_edges = [p for p in flow.return_points if p >= 0]

    def successors(n: int) -> list[int]:
        if n == hub:
            return hub_edges
        if n < flow.n_stmts and isinstance(flow.stmts[n], ast.Return):
            return [hub]
        return [t for t, _ in flow.succ[n] if t >= 0]

    order = _reverse_postorder(flow.entry, successors)
    succ = {n: successors(n) for n in order}
    defined = dict.fromkeys(order, 0)
    changed = True
    while changed:
        changed = False
        for n in order:
            out = defined[n] | (gen[n] if n < hub else 0)
            for t in succ[n]:
                if out & ~defined[t]:
                    defined[t] |= out
                    changed = True
    return defined


def _reverse_postorder(entry: int, successors) -> list[int]:
    """Nodes reachable from `entry`, each before its successors except along back edges."""
    post: list[int] = []
    seen = {entry}
    stack = [(entry, iter(successors(entry)))]
    while stack:
        n, it = stack[-1]
        for t in it:
            if t not in seen:
                seen.add(t)
                stack.append((t, iter(successors(t))))
                break
        else:
            stack.pop()
            post.append(n)
    post.reverse()
    return post


# ---- constants -------------------------------------------------------------------------

Value = float | np.ndarray


class _Folder:
    """Values of literal expressions; None for anything that is not a constant."""

    def __init__(self, frames: dict[int, np.ndarray]) -> None:
        self.frames = frames
        self.bad_offsets: dict[int, tuple[ast.Expr, int]] = {}
        """`F + d` with a frame F and a vector d of neither 3 nor 6 values (E112), by id(d)."""

    def fold(self, expr: ast.Expr, depth: int = 0) -> Value | None:
        if depth > _MAX_FOLD_DEPTH:
            return None
        d = depth + 1
        if isinstance(expr, ast.Number):
            return expr.value
        if isinstance(expr, ast.FrameRef):
            frame = self.frames.get(expr.number)
            return None if frame is None else frame.reshape(1, 7)
        if isinstance(expr, ast.Unary) and expr.op in "+-":
            v = self.fold(expr.operand, d)
            return None if v is None else (v if expr.op == "+" else -v)
        if isinstance(expr, ast.Transpose):
            v = self.fold(expr.operand, d)
            return v.T if isinstance(v, np.ndarray) else v
        if isinstance(expr, ast.Matrix):
            return self._matrix(expr, d)
        if isinstance(expr, ast.Binary):
            return self._binary(expr, d)
        return None

    def _matrix(self, expr: ast.Matrix, depth: int) -> np.ndarray | None:
        rows = []
        for row in expr.rows:
            values = [self.fold(element, depth) for element in row]
            if any(v is None for v in values):
                return None
            if all(isinstance(v, float) for v in values):  # the common case: numbers
                rows.append(np.array([values]))
                continue
            parts = [np.atleast_2d(np.asarray(v, dtype=float)) for v in values]
            parts = [p for p in parts if p.size]
            if not parts:
                continue
            if len({p.shape[0] for p in parts}) != 1:
                return None
            rows.append(np.hstack(parts))
        if not rows:
            return np.zeros((0, 0))
        if len({r.shape[1] for r in rows}) != 1:
            return None
        return np.vstack(rows)

    def _binary(self, expr: ast.Binary, depth: int) -> Value | None:
        left = self.fold(expr.left, depth)
        # HERE and a numbered frame are frames even when their value is not known here.
        framed = expr.op in "+-" and isinstance(expr.left, (ast.FrameRef, ast.Here))
        right = self.fold(expr.right, depth) if left is not None or framed else None
        if right is not None and (framed or (expr.op in "+-" and _vector(left, 7) is not None)):
            size = _offset_size(right)
            if size is not None and size not in (1, 3, 6, 7):  # 1 and 7: elementwise
                self.bad_offsets[id(expr.right)] = (expr.right, size)
        if left is None or right is None:
            return None
        if expr.op in "+-" and _vector(left, 7) is not None:
            offset = _vector(right, 3)
            offset = _vector(right, 6) if offset is None else offset
            if offset is not None:  # MatRoL `F + d`: a base-frame offset
                sign = 1.0 if expr.op == "+" else -1.0
                frame = _to_frame(left)
                return None if frame is None else offset_frame(frame, sign * offset).reshape(1, 7)
        if isinstance(left, float) and isinstance(right, float):
            if expr.op == "+":
                return left + right
            if expr.op == "-":
                return left - right
            if expr.op in ("*", ".*"):
                return left * right
            if expr.op in ("/", "./") and right != 0.0:
                return left / right
        return None


def _vector(value: Value, n: int) -> np.ndarray | None:
    """`value` as a flat n-vector if it is a row or column of n numbers."""
    if isinstance(value, np.ndarray) and value.size == n and max(value.shape) == n:
        return value.ravel()
    return None


def _offset_size(value: Value) -> int | None:
    """How many values a row or column vector holds (None for a scalar or a matrix)."""
    if isinstance(value, np.ndarray) and (value.ndim == 1 or min(value.shape, default=0) <= 1):
        return int(value.size)
    return None


def _scalar(value: Value | None) -> float | None:
    if isinstance(value, float):
        return value
    if isinstance(value, np.ndarray) and value.size == 1:
        return float(value.ravel()[0])
    return None


def _to_frame(value: Value) -> np.ndarray | None:
    """The frame FRAME would store for a folded value (matrol.geometry.pose.as_frame), or None."""
    try:
        return as_frame(value)
    except ValueError:
        return None


def _pose_targets(flow: Flow) -> list[tuple[ast.Expr, ast.Expr | None]]:
    """Expressions in pose position (FRAME right-hand sides, MOVE and APPRO targets),
    each with the APPRO distance (the robot stops that far back along tool z)."""
    out: list[tuple[ast.Expr, ast.Expr | None]] = []
    for stmt in flow.stmts[: flow.n_stmts]:
        if isinstance(stmt, ast.FrameDef):
            out.append((stmt.value, None))
        elif isinstance(stmt, ast.Move):
            out.append((stmt.target, None))
        elif isinstance(stmt, ast.Appro):
            out.append((stmt.target, stmt.distance))
    return out


def constant_frame(flow: Flow, key: int | str) -> np.ndarray | None:
    """The frame `key` (a number or a name) where exactly one FRAME statement sets it to a
    value lint can fold (what the editor's hover shows); None otherwise."""
    stmts = [s for s in flow.stmts[: flow.n_stmts] if isinstance(s, ast.FrameDef) and s.key == key]
    if len(stmts) != 1:
        return None
    value = _Folder(_constant_frames(flow)).fold(stmts[0].value)
    frame = None if value is None else _to_frame(value)
    return None if frame is None else frame.ravel()


def _constant_frames(flow: Flow) -> dict[int, np.ndarray]:
    """Frames set by exactly one FRAME statement whose value folds to a pose."""
    defs: dict[int | str, list[ast.FrameDef]] = {}
    for stmt in flow.stmts[: flow.n_stmts]:
        if isinstance(stmt, ast.FrameDef):
            defs.setdefault(stmt.key, []).append(stmt)
    frames: dict[int, np.ndarray] = {}
    folder = _Folder(frames)
    for key, stmts in defs.items():
        if isinstance(key, int) and len(stmts) == 1:
            value = folder.fold(stmts[0].value)
            frame = None if value is None else _to_frame(value)
            if frame is not None:
                frames[key] = frame
    return frames


def _check_constants(flow: Flow, diags: list[Diagnostic], check_reach: bool) -> None:
    with np.errstate(all="ignore"):  # folding overflow is the runtime's business
        folder = _Folder(_constant_frames(flow))
        for stmt in flow.stmts[: flow.n_stmts]:
            if isinstance(stmt, (ast.Speed, ast.Acc)):
                _check_fraction(stmt, folder, diags)
            elif isinstance(stmt, ast.Grip):
                _check_grip(stmt, folder, diags)
        reach: list[tuple[ast.Expr, np.ndarray, tuple[np.ndarray, float | None, _Folder]]] = []
        for target, distance in _pose_targets(flow):
            pose = _check_pose(target, folder, diags)
            if pose is None:
                continue
            stated, d = pose, None
            if distance is not None:  # APPRO F, d goes to F moved back d along tool z
                d = _scalar(folder.fold(distance))
                if d is None:
                    continue
                if d < 0:
                    diags.append(_negative_appro(distance, d))
                pose = offset_tool(pose, [0.0, 0.0, -d])
            elif isinstance(target, ast.FrameRef):
                continue  # a bare frame is checked where it is set
            reach.append((target, pose, (stated, d, folder)))
        for offset, size in folder.bad_offsets.values():
            diags.append(
                error(
                    "E112",
                    f"a frame offset takes 3 or 6 values, got {size}",
                    offset.span,
                    "F + [dx dy dz] or F + [dx dy dz roll pitch yaw]",
                    "3 values move the frame in base coordinates (m); 6 also turn it by "
                    "roll-pitch-yaw (rad) about axes parallel to the base",
                )
            )
    if check_reach:
        for target, pose, mirror in reach:
            _check_reach(target, pose, mirror, diags)
        _save_reach_answers()


def _check_fraction(stmt: ast.Speed | ast.Acc, folder: _Folder, diags: list[Diagnostic]) -> None:
    value = _scalar(folder.fold(stmt.value))
    if value is None or is_fraction(value):
        return
    word = "SPEED" if isinstance(stmt, ast.Speed) else "ACC"
    what = "speed" if word == "SPEED" else "acceleration"
    diags.append(
        error(
            "E106",
            f"{word} {value:g} is outside (0, 1]",
            stmt.value.span,
            f"a fraction of the robot's maximum {what}",
            f"{word} 1 is the robot's full {what}; use a value in (0, 1]",
        )
    )


def _check_grip(stmt: ast.Grip, folder: _Folder, diags: list[Diagnostic]) -> None:
    value = _scalar(folder.fold(stmt.value))
    if value is None or 0.0 <= value <= 1.0:
        return
    diags.append(
        error(
            "E113",
            f"GRIP {value:g} is outside [0, 1]",
            stmt.value.span,
            "the gripper's opening: 1 open, 0 closed",
            "GRIP 1 opens the gripper, GRIP 0 closes it; values in between open it partly",
        )
    )


def _negative_appro(distance: ast.Expr, d: float) -> Diagnostic:
    literal = isinstance(distance, ast.Unary) and isinstance(distance.operand, ast.Number)
    fixes = (Fix(distance.span, f"{-d:g}", f"write {-d:g}"),) if literal else ()
    return warning(
        "W207",
        f"APPRO distance {d:g} is negative: the TCP stops {-d:g} m past the frame",
        distance.span,
        "APPRO F, d stops d short of F, back along F's tool z",
        f"write {-d:g} to stop short of the frame (above it, for a tool pointing down); "
        f"to back away from where the TCP is, use DEPART {-d:g}",
        fixes=fixes,
    )


SCALAR_LAST_QW = 0.9
SCALAR_LAST_QX = 0.1
"""W208 when the normalised quaternion of a literal frame has qz > SCALAR_LAST_QW and
|qw| < SCALAR_LAST_QX: [x y z qx qy qz qw] of a rotation under 52 deg whose qx is small,
read scalar first, is a half turn (qw ~ 0) about an axis near base z. The identity
[0 0 0 1] of ROS or scipy is the typical case; a half turn about z written on purpose
is rare (and can be written with qz = -1)."""


def _check_scalar_last(v: np.ndarray, span: ast.Span, diags: list[Diagnostic]) -> None:
    if not v[6] > 9.0 * abs(v[3]):  # necessary for the rule below; true of few frames
        return
    norm = float(np.linalg.norm(v[3:]))
    if not norm > 0:
        return
    q = v[3:] / norm
    if not (q[3] > SCALAR_LAST_QW and abs(q[0]) < SCALAR_LAST_QX):
        return
    reordered = np.concatenate([v[:3], v[6:], v[3:6]])
    conjugate = reordered.copy()
    conjugate[4:] = -conjugate[4:]
    angle = math.degrees(2 * math.acos(min(1.0, abs(q[0]))))
    hint = f"if it is [x y z qx qy qz qw], write it scalar first: {_fmt_frame(reordered)}"
    if np.any(reordered[4:]):
        hint += (
            f"; from ROS, Eigen or scipy (Hamilton), the rotation they mean is its conjugate, "
            f"{_fmt_frame(conjugate)}, since MatRoL reads a quaternion as quat2dcm does"
        )
    diags.append(
        warning(
            "W208",
            "quaternion looks scalar-last",
            span,
            f"read scalar first (qw = {v[3]:g}), a {angle:.0f} deg turn about (nearly) base z",
            hint,
        )
    )


def _fmt_frame(v: np.ndarray) -> str:
    """A frame as a program writes it, 4 significant digits (no -0)."""
    return "[" + " ".join(f"{x + 0.0:.4g}" if abs(x) >= 5e-5 else "0" for x in v) + "]"


def _mirrored(pose: np.ndarray) -> np.ndarray | None:
    """The pose of the frame written with the conjugate quaternion (the rotation a Hamilton
    reader of [qw qx qy qz] means); None where that is the same rotation (no turn, or a
    half turn)."""
    w = abs(float(pose[3]))
    if w > 1.0 - 1e-9 or w < 1e-9:
        return None
    mirror = np.array(pose, dtype=float)
    mirror[4:] = -mirror[4:]
    return mirror


def _mirrored_frame(target: ast.Expr, folder: _Folder, mirror: np.ndarray) -> np.ndarray:
    """The mirrored frame as the program would write it: a literal 7-vector with its own
    numbers and qx, qy, qz negated; anything else as the frame of the mirrored pose."""
    raw = folder.fold(target) if isinstance(target, ast.Matrix) else None
    v = None if raw is None else _vector(raw, 7)
    if v is None:
        return pose_to_frame(mirror)
    v = v.astype(float)
    v[4:] = -v[4:]
    return v


def _check_pose(target: ast.Expr, folder: _Folder, diags: list[Diagnostic]) -> np.ndarray | None:
    """W203 on the literal a pose starts from, E110 if it is no pose; the folded pose."""
    base = target
    while isinstance(base, ast.Binary) and base.op in "+-":
        base = base.left
    if not isinstance(base, ast.FrameRef):
        raw = folder.fold(base)
        v = None if raw is None else _vector(raw, 7)
        if v is not None and np.all(np.isfinite(v)) and np.any(v[3:]):
            err = quat_norm_error(v)
            if err > QUAT_TOLERANCE:
                diags.append(
                    warning(
                        "W203",
                        f"quaternion is not unit length (|q| = {np.linalg.norm(v[3:]):.4g})",
                        base.span,
                        "[x y z qw qx qy qz]: qw^2 + qx^2 + qy^2 + qz^2 should be 1",
                        "matrol normalises it; check the numbers (or the order, scalar first)",
                    )
                )
            _check_scalar_last(v, base.span, diags)
    value = folder.fold(target)
    if value is None:
        return None
    try:
        return frame_to_pose(value)
    except ValueError as exc:
        diags.append(error("E110", "malformed pose", target.span, str(exc)))
        return None


@cache
def _robot():
    from matrol.robots.model import RobotModel  # pinocchio: only when a reach check runs

    return RobotModel.load(ROBOT)


@lru_cache(maxsize=4096)
def _ik_miss(pose: tuple[float, ...]) -> tuple[float, float] | None:
    """(position, orientation) miss of the best IK solution, or None if reachable; from
    the reach cache when an earlier lint solved the same pose (no pinocchio then)."""
    key = ",".join(f"{x + 0.0:.9g}" for x in pose)  # + 0.0: -0 and 0 are one pose
    answers = _reach_answers()
    if key in answers:
        miss = answers[key]
        return None if miss is None else (float(miss[0]), float(miss[1]))
    result = _robot().ik(np.array(pose))
    miss = None
    if not (result.ok or (result.pos_err <= REACH_POS_TOL and result.ori_err <= REACH_ORI_TOL)):
        miss = (result.pos_err, result.ori_err)
    if len(answers) >= _REACH_CACHE_SIZE:
        answers.clear()
    answers[key] = miss
    _REACH_NEW.append(key)
    return miss


_REACH_CACHE_SIZE = 20000
_REACH_NEW: list[str] = []
"""Poses solved since the reach cache was last written."""


@cache
def _reach_cache_path() -> str | None:
    """The reach cache's file, named by what an answer depends on: the robot's model
    file, the inverse kinematics (matrol/robots/model.py), pinocchio's installed files
    and the tolerances."""
    from importlib.util import find_spec

    from matrol import resources

    parts = [ROBOT, f"{REACH_POS_TOL}:{REACH_ORI_TOL}"]
    try:
        model_code = Path(find_spec("matrol.robots.model").origin)
        parts += [resources.model_path(ROBOT).read_bytes(), model_code.read_bytes()]
        pin = find_spec("pinocchio")
        origin = Path(pin.origin if pin and pin.origin else "")
        parts.append(f"{origin}:{origin.stat().st_mtime_ns}")
    except (OSError, AttributeError, ImportError, TypeError):
        return None
    path = cache_file("reach", *parts)
    return None if path is None else path + ".json"


@cache
def _reach_answers() -> dict:
    return read_json(_reach_cache_path())


def _save_reach_answers() -> None:
    if _REACH_NEW:
        path = _reach_cache_path()
        stored = read_json(path)  # another lint may have added its own meanwhile
        stored.update(_reach_answers())
        write_json(path, stored)
        _REACH_NEW.clear()


def _check_reach(
    target: ast.Expr,
    pose: np.ndarray,
    stated: tuple[np.ndarray, float | None, _Folder],
    diags: list[Diagnostic],
) -> None:
    """E108; the hint shows the mirrored frame (the conjugate quaternion) when the robot
    reaches that one: the rotation a reader of Hamilton quaternions (ROS, Eigen) meant.
    `stated` is the target's pose before an APPRO distance, that distance, the folder."""
    miss = _ik_miss(tuple(np.round(pose, 9).tolist()))
    if miss is None:
        return
    pos_err, ori_err = miss
    hint = "frames are in metres in the robot base frame; check the numbers"
    base, d, folder = stated
    mirror = _mirrored(base)
    reached = None
    if mirror is not None:
        reached = mirror if d is None else offset_tool(mirror, [0.0, 0.0, -d])
    if reached is not None and _ik_miss(tuple(np.round(reached, 9).tolist())) is None:
        shown = _mirrored_frame(target, folder, mirror)
        hint = (
            f"the mirrored frame {_fmt_frame(shown)} is reachable: MatRoL reads "
            "[qw qx qy qz] as Matlab's quat2dcm does, the mirror image of ROS and Eigen; "
            "the rotation they mean is the conjugate [qw -qx -qy -qz]"
        )
    diags.append(
        error(
            "E108",
            f"the {ROBOT.upper()} cannot reach this frame",
            target.span,
            f"best reach misses it by {pos_err * 1000:.0f} mm and {math.degrees(ori_err):.1f} deg",
            hint,
        )
    )


# ---- statement checks ------------------------------------------------------------------


def _check_statements(
    flow: Flow,
    facts: Facts,
    source: tuple[str, list[str]],
    sources: dict[str, str],
    diags: list[Diagnostic],
) -> None:
    path, lines = source
    for expr in facts.reserved:
        name = expr.id if isinstance(expr, ast.Name) else expr.name
        diags.append(
            error(
                "E003",
                f"'{name}' is a Python keyword and cannot be used as a name",
                expr.span,
                "reserved by Python",
                "expressions and `!` escapes share names with Python; choose another name",
            )
        )
    texts = {path: lines, **{p: t.split("\n") for p, t in sources.items() if p != path}}
    in_one_line_if: set[int] = set()
    for stmt in flow.stmts[: flow.n_stmts]:
        if isinstance(stmt, ast.If) and stmt.one_line:
            then = stmt.branches[0][1][0]
            if isinstance(then, ast.Escape) and _check_one_line_if_escape(stmt, then, texts, diags):
                in_one_line_if.add(id(then))
    for stmt in flow.stmts[: flow.n_stmts]:
        if isinstance(stmt, ast.For):
            _check_for(stmt, diags)
        elif isinstance(stmt, ast.Trajectory):
            _check_trajectory(stmt, diags)
        elif isinstance(stmt, ast.Escape):
            diag = None if id(stmt) in in_one_line_if else escape_syntax_error(stmt)
            if diag is not None:
                diags.append(diag)
            _check_escape_percent(stmt, texts.get(stmt.span.path), diags)
        elif isinstance(stmt, ast.Global):
            for name in stmt.names:
                if name not in facts.names:
                    diags.append(
                        warning(
                            "W204",
                            f"GLOBAL {name} is never used",
                            _global_name_span(stmt, name, lines, path),
                            "declared here only",
                            "remove it, or use it (programs share GLOBALs)",
                        )
                    )


def _check_for(stmt: ast.For, diags: list[Diagnostic]) -> None:
    if stmt.next_var is None or stmt.next_var == stmt.var:
        return
    diags.append(
        error(
            "E105",
            f"NEXT {stmt.next_var} closes FOR {stmt.var}",
            stmt.next_span or stmt.span,
            f"expected NEXT {stmt.var} (or a bare NEXT)",
            f"the loop at line {stmt.span.line} counts {stmt.var}",
            related=(Related(stmt.var_span or stmt.span, f"FOR {stmt.var} opens the loop"),),
            fixes=(Fix(stmt.next_span, stmt.var, f"write NEXT {stmt.var}"),)
            if stmt.next_span
            else (),
        )
    )


def _check_trajectory(stmt: ast.Trajectory, diags: list[Diagnostic]) -> None:
    for mode, span in zip(stmt.modes, stmt.mode_spans, strict=True):
        if mode in TRAJECTORY_MODES:
            continue
        close = difflib.get_close_matches(mode, TRAJECTORY_MODES, n=1)
        diags.append(
            error(
                "E109",
                f"unknown TRAJECTORY mode '{mode}'",
                span,
                f"did you mean '{close[0]}'?" if close else "not a trajectory mode",
                "modes: " + ", ".join(TRAJECTORY_MODES),
                fixes=(Fix(span, close[0], f"write '{close[0]}'"),) if close else (),
            )
        )


_ELSE_WORD = re.compile(r"(?<![A-Za-z_0-9])ELSE(?![A-Za-z_0-9])", re.IGNORECASE)


def _compiles(code: str) -> bool:
    try:
        compile(code, "<escape>", "exec", pyast.PyCF_ONLY_AST)
    except (SyntaxError, ValueError, RecursionError, MemoryError):
        return False
    return True


def _check_one_line_if_escape(
    stmt: ast.If, then: ast.Escape, texts: dict[str, list[str]], diags: list[Diagnostic]
) -> bool:
    """E107 for `IF c THEN ! a ELSE b`: the escape took the ELSE (Python cannot run it).
    True when reported (the plain E107 is then left out)."""
    code = then.code
    m = _ELSE_WORD.search(code)
    if m is None or len(then.lines) != 1 or _compiles(code):
        return False
    line = then.lines[0]
    span = ast.Span(then.span.path, line.line, line.col + m.start(), line.line, line.col + m.end())
    cond = _span_text(stmt.branches[0][0].span, texts) or "condition"
    orelse = code[m.end() :].strip() or "statement"
    block = [
        f"IF {cond} THEN",
        f"    ! {code[: m.start()].strip()}",
        "ELSE",
        f"    {orelse}",
        "ENDIF",
    ]
    diags.append(
        error(
            "E107",
            "a `!` escape in a one-line IF runs to the end of the line: its ELSE went to Python",
            span,
            f"Python got `{code}`",
            "in a one-line IF a `!` escape must come last; use the block form:\n"
            + "\n".join("      " + b for b in block),
        )
    )
    return True


def _span_text(span: ast.Span, texts: dict[str, list[str]]) -> str:
    lines = texts.get(span.path)
    if lines is None or span.line != span.end_line or not 1 <= span.line <= len(lines):
        return ""
    return lines[span.line - 1][span.col - 1 : span.end_col - 1]


# W206: a `%` that cuts Python code. At most one blank before the `%`; the code before it
# ends in an operand; the comment starts like one: a number, or a name followed by a
# symbol operator, or a name and a closing bracket that the code before left open, or
# any name right after a `%` with no blank before it (`n%k`) or after a string literal
# (`'%d' % n`), possibly after `(`, `[` or
# a sign; and the block compiles with the comment put back as code. A prose comment
# (`% the count`, `% radians`, `% left-hand`) does not.
_ENDS_IN_OPERAND = re.compile(r"""(?:[A-Za-z_0-9)\]}]|(?<!\\)['"])$""")
_NUMBER_START = re.compile(r"(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?(?![A-Za-z_])")
_NAME_THEN_OPERATOR = re.compile(
    r"[A-Za-z_][A-Za-z_0-9]*[ \t]*(?:\*\*|//|==|!=|<=|>=|[-+*/%@<>&|^~]|\.[A-Za-z_]|\(|\[)"
)
_NAME_THEN_CLOSER = re.compile(r"[A-Za-z_][A-Za-z_0-9]*[ \t]*[)\],]")
_HYPHENATED = re.compile(r"[A-Za-z_][A-Za-z_0-9]*-[A-Za-z]")
_SIMPLE_OPERAND = re.compile(r"[A-Za-z_0-9.]+$")


def _open_brackets(code: str) -> int:
    depth = 0
    for ch in code:
        depth += ch in "([{"
        depth -= ch in ")]}"
    return depth


def _starts_like_operand(text: str, open_brackets: bool, glued: bool) -> bool:
    text = text.lstrip(" \t+-~([")
    if _NUMBER_START.match(text):
        return True
    if glued and IDENTIFIER.match(text):  # `n%k`: no comment is written so
        return True
    if _HYPHENATED.match(text):
        return False
    if (m := _NAME_THEN_OPERATOR.match(text)) and not m.group().endswith("="):
        return True
    return open_brackets and _NAME_THEN_CLOSER.match(text) is not None


def _check_escape_percent(
    stmt: ast.Escape, lines: list[str] | None, diags: list[Diagnostic]
) -> None:
    """W206 where a `%` comment on a `!` line cut what reads as Python's `%` operator
    (`! y = x % 2` runs `y = x`): the block compiles with the comment put back as code."""
    if lines is None:
        return
    for k, line in enumerate(stmt.lines):
        if not 1 <= line.line <= len(lines):
            continue
        text, start = lines[line.line - 1], line.col - 1
        if text[start : start + len(line.code)] != line.code:
            continue  # the code's text is not where the span says (should not happen)
        rest = text[start + len(line.code) :]
        comment = rest.lstrip(" \t")
        gap = len(rest) - len(comment)
        # An operator has at most one blank before it; a comment after code, more (PEP 8
        # asks two before a `#`, and `! print(x)   % 3` shows what the line prints).
        if not comment.startswith("%") or not line.code.strip() or rest[:gap] not in ("", " "):
            continue
        before = line.code.rstrip()
        if not _ENDS_IN_OPERAND.search(before) or not _starts_like_operand(
            comment[1:], _open_brackets(before) > 0, gap == 0 or before[-1] in "'\""
        ):
            continue
        # Put the comment back as code, up to each later `%` in turn: does Python take it?
        pieces = comment[1:].split("%")
        for n in range(1, len(pieces) + 1):
            restored = line.code + rest[:gap] + "%" + "%".join(pieces[:n])
            code = "\n".join(
                restored.rstrip() if j == k else other.code for j, other in enumerate(stmt.lines)
            )
            if _compiles(code):
                diags.append(_percent_warning(stmt, line, before, pieces[0], gap))
                break


def _percent_warning(
    stmt: ast.Escape, line: ast.EscapeLine, before: str, after: str, gap: int
) -> Diagnostic:
    col = line.col + len(line.code) + gap
    span = ast.Span(stmt.span.path, line.line, col, line.line, col + 1)
    left = re.search(r"[A-Za-z_0-9.]+$", before)
    right = re.match(r"[ \t]*([A-Za-z_0-9.]+)", after)
    if before.endswith(("'", '"')):
        fix = "for string formatting use an f-string or str.format"
    elif left and right and _SIMPLE_OPERAND.match(right.group(1)):
        a, b = left.group(), right.group(1)
        fix = f"for the remainder write np.mod({a}, {b}) (or mod({a}, {b}))"
    else:
        fix = "for the remainder write np.mod(a, b) (or mod(a, b))"
    return warning(
        "W206",
        f"`%` starts a comment here, so Python runs only `{before.strip()}`",
        span,
        "a MatRoL comment, also on `!` lines",
        f"{fix}; a comment after code should not start like an operand",
    )


def _global_name_span(stmt: ast.Global, name: str, lines: list[str], path: str) -> ast.Span:
    """Find `name` in the GLOBAL statement's own text (comments and `...` tails cut)."""
    s = stmt.span
    if s.path != path:  # spliced in from an INCLUDEd file: its text is not at hand
        return s
    word = re.compile(rf"(?<![A-Za-z_0-9]){re.escape(name)}(?![A-Za-z_0-9])")
    for number in range(s.line, min(s.end_line, len(lines)) + 1):
        text = lines[number - 1]
        start = s.col - 1 if number == s.line else 0
        end = s.end_col - 1 if number == s.end_line else len(text)
        text = re.split(r"%|\.\.\.", text[:end])[0]
        if number == s.line:  # skip the keyword itself (GLOBAL global_x is fine)
            start += len("GLOBAL")
        if m := word.search(text, start):
            return ast.Span(s.path, number, m.start() + 1, number, m.end() + 1)
    return s


# ---- the lab gate ----------------------------------------------------------------------

LAB_FORBIDDEN_NAMES = frozenset({
    "open", "exec", "eval", "compile", "__import__", "getattr", "setattr", "delattr",
    "globals", "locals", "vars", "breakpoint", "input",
})  # fmt: skip
"""Python names a graded lab refuses in `!` blocks and MatRoL expressions alike: file
access, code from text, and the reflection that reaches dunders by name."""


def lab_gate(program: ast.Program, escapes: bool) -> list[Diagnostic]:
    """What a graded lab refuses on top of lint (matrol.labs.grade): every `!` block
    where the lab forbids escapes (E114); where it allows them, an `import`, a call of
    `open`, `exec`, `eval` and their kin (LAB_FORBIDDEN_NAMES) or a dunder name or
    attribute (E115), in the escapes and in MatRoL expressions (which compile to Python).
    A filter against mistakes and the obvious, not a boundary: the grader's process
    limits (matrol.labs.sandbox) are that."""
    diags: list[Diagnostic] = []
    for stmt in ast.walk_statements(program.body):
        if isinstance(stmt, ast.Escape):
            if not escapes:
                diags.append(
                    error(
                        "E114",
                        "this lab allows no `!` Python lines",
                        stmt.span,
                        "a `!` line",
                        "write it in MatRoL; the lab's rubric is about MatRoL statements",
                    )
                )
            else:
                diags.extend(_gate_escape(stmt))
            continue
        for expr in ast.walk_expressions(stmt):
            name = expr.id if isinstance(expr, ast.Name) else None
            name = expr.name if isinstance(expr, ast.Attribute) else name
            if name is not None and _gated(name):
                diags.append(_gate_error(f"`{name}`", expr.span))
    return _sorted(diags)


def _gated(name: str) -> bool:
    return name in LAB_FORBIDDEN_NAMES or name.startswith("__")


def _gate_error(what: str, span: ast.Span) -> Diagnostic:
    return error(
        "E115",
        f"{what} is not allowed in a graded lab",
        span,
        "refused by the lab",
        "graded programs may not import, open files, run code from text or use dunders",
    )


def _gate_escape(stmt: ast.Escape) -> list[Diagnostic]:
    try:
        tree = pyast.parse(stmt.code)
    except (SyntaxError, ValueError):
        return []  # E107 says so
    out = []
    for node in pyast.walk(tree):
        what = None
        if isinstance(node, (pyast.Import, pyast.ImportFrom)):
            what = "`import`"
        elif isinstance(node, pyast.Name) and _gated(node.id):
            what = f"`{node.id}`"
        elif isinstance(node, pyast.Attribute) and node.attr.startswith("__"):
            what = f"`.{node.attr}`"
        if what is None:
            continue
        k = min(node.lineno, len(stmt.lines)) - 1
        line = stmt.lines[k]
        offset = node.col_offset
        if isinstance(node, pyast.Attribute) and node.end_lineno == node.lineno:
            offset = node.end_col_offset - len(node.attr)  # at the dunder, not the object
        col = line.col + offset
        span = ast.Span(stmt.span.path, line.line, col, line.line, col + 1)
        out.append(_gate_error(what, span))
    return out
