"""The MatRoL conformance suite: one small program per case, its expectation in its header.

Every `programs/*.mrl` is loaded and run on the kinematic backend; the `% expect:`
comment lines say what must come out. Each file may hold several of them:

    % expect: globals a=6 b=[1 2 3] s='text' ok=true     final variable values
    % expect: pose 0.5 0 0.8 0.7071 0 -0.7071 0 tol 0.0005 final TCP [x y z qw qx qy qz]
    % expect: frame 2 0.5 0.1 0.8 0.7071 0 -0.7071 0       a FRAME's stored value
    % expect: joint 3 0.3 tol 0.002                       final joint angle (1-based)
    % expect: gripper 0                                   final gripper opening
    % expect: time 0.25 tol 0.002                         simulated time at the end, s
    % expect: ticks 10                                    control ticks run
    % expect: error R001 at 4:1 "undefined variable 'x'"  runtime error, exact message
    % expect: error R001 at 2:1 ~"out of reach"           ... or a part of the message
    % expect: syntax E001 at 2:7                          load error (parse, `!` Python)
    % max-time: 0.5                                       the run's limit (default 10 s)

Values in `globals` are MatRoL-style constants: numbers, `[1 2; 3 4]` (a 1-element
matrix equals a scalar, as in Matlab), quoted strings, true/false; `tol X` at the end of
a line sets its tolerance (default 1e-9). A pose compares positions in metres and
quaternions component-wise up to sign. Every case that expects a runtime error is also
checked to end at rest (joint velocities ~0) with the report saying "error".
"""

from __future__ import annotations

import functools
import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from matrol.language.diagnostics import MatrolError
from matrol.language.loader import load_program
from matrol.robots import start_posture
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.runner import Run, RunOptions
from matrol.session.report import of_run

PROGRAMS = Path(__file__).parent / "programs"
CASES = sorted(PROGRAMS.glob("*.mrl"))
DEFAULT_MAX_TIME = 10.0
DEFAULT_TOL = 1e-9
REST_QD = 0.01
"""rad/s, 1% of the slowest joint's limit: "brought to rest" after an error. The brake
ends in a settle to 0.1 mm, which leaves a few mrad/s of convergence, not a motion."""


@functools.cache
def _model() -> RobotModel:
    return RobotModel.load()


# ---- the header -------------------------------------------------------------------------


@dataclass
class Expectation:
    kind: str
    args: list[str]
    tol: float | None
    line: int
    text: str


@dataclass
class Case:
    path: Path
    expectations: list[Expectation] = field(default_factory=list)
    max_time: float = DEFAULT_MAX_TIME

    def of(self, kind: str) -> list[Expectation]:
        return [e for e in self.expectations if e.kind == kind]


_EXPECT = re.compile(r"^\s*%\s*expect:\s*(\w+)\s*(.*?)\s*$", re.IGNORECASE)
_MAX_TIME = re.compile(r"^\s*%\s*max-time:\s*(\S+)\s*$", re.IGNORECASE)
_TOL = re.compile(r"\s+tol\s+(\S+)$")
KINDS = {"globals", "pose", "frame", "joint", "gripper", "time", "ticks", "error", "syntax"}


def read_case(path: Path) -> Case:
    case = Case(path)
    for number, text in enumerate(path.read_text().splitlines(), start=1):
        if m := _MAX_TIME.match(text):
            case.max_time = float(m.group(1))
            continue
        m = _EXPECT.match(text)
        if not m:
            continue
        kind, rest = m.group(1).lower(), m.group(2)
        if kind not in KINDS:
            raise ValueError(f"{path.name}:{number}: unknown expectation {kind!r}")
        tol = None
        if t := _TOL.search(rest):
            tol, rest = float(t.group(1)), rest[: t.start()]
        case.expectations.append(Expectation(kind, _split(rest), tol, number, text.strip()))
    if not case.expectations:
        raise ValueError(f"{path.name}: no `% expect:` line")
    return case


def _split(rest: str) -> list[str]:
    """Words, keeping `[...]` groups and quoted strings whole."""
    out, i, n = [], 0, len(rest)
    while i < n:
        c = rest[i]
        if c.isspace():
            i += 1
            continue
        j = i
        depth, quote = 0, None
        while j < n:
            ch = rest[j]
            if quote:
                if ch == quote:
                    quote = None
            elif ch in "'\"":
                quote = ch
            elif ch == "[":
                depth += 1
            elif ch == "]":
                depth -= 1
            elif ch.isspace() and depth == 0:
                break
            j += 1
        out.append(rest[i:j])
        i = j
    return out


def parse_value(text: str) -> object:
    """A MatRoL-style constant from an expectation: number, [matrix], 'string', bool."""
    if text in ("true", "false"):
        return text == "true"
    if text[:1] in "'\"":
        return shlex.split(text)[0]
    if text.startswith("["):
        inner = text[1:-1].strip()
        if not inner:
            return np.zeros(0)
        rows = [[float(x) for x in row.replace(",", " ").split()] for row in inner.split(";")]
        return np.array(rows[0] if len(rows) == 1 else rows, dtype=float)
    return float(text)


def values_match(actual: object, expected: object, tol: float) -> bool:
    if isinstance(expected, bool):
        return isinstance(actual, (bool, np.bool_)) and bool(actual) == expected
    if isinstance(expected, str):
        return isinstance(actual, str) and actual == expected
    if isinstance(actual, (str, type(None), bool, np.bool_)):
        return False
    try:
        a = np.asarray(actual, dtype=float)
    except (TypeError, ValueError):
        return False
    e = np.asarray(expected, dtype=float)
    if a.size == 1 and e.size == 1:  # Matlab: a 1x1 matrix is a scalar
        a, e = a.reshape(()), e.reshape(())
    return a.shape == e.shape and bool(np.all(np.abs(a - e) <= tol))


def _floats(args: list[str], n: int, what: str) -> np.ndarray:
    if len(args) != n:
        raise ValueError(f"{what} needs {n} numbers, got {args}")
    return np.array([float(a) for a in args])


def pose_close(actual: np.ndarray, expected: np.ndarray, tol: float) -> bool:
    dp = np.abs(actual[:3] - expected[:3]).max()
    q = expected[3:] / np.linalg.norm(expected[3:])
    dq = min(np.abs(actual[3:] - q).max(), np.abs(actual[3:] + q).max())
    return bool(dp <= tol and dq <= tol)


# ---- running a case ---------------------------------------------------------------------


def case_backend(program, scene: str | None = None):
    """The kinematic backend, or MuJoCo's `scene`, with the arm where the program's
    `% matrol run: --start NAME` line says (else home), as `matrol run` starts it."""
    from matrol.robots import create_backend
    from matrol.session.build import stated_scene_options

    start = stated_scene_options(program).get("start")
    if scene is None:
        return KinematicBackend(_model(), q0=start_posture(_model(), start, {}, "kinematic"))
    return create_backend("mujoco", scene=scene, start=start)


def run_case(case: Case) -> tuple[Run | None, MatrolError | None]:
    """Load and run the case; a MatrolError at load (parse, INCLUDE, `!` Python) is
    returned instead of a Run."""
    try:
        program = load_program(case.path)
        run = Run(program, case_backend(program), RunOptions(max_time=case.max_time))
    except MatrolError as exc:
        return None, exc
    run.execute()
    return run, None


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_conformance(path: Path):
    """The program at `path` ends as its `% expect:` header says."""
    case = read_case(path)
    run, load_error = run_case(case)

    if syntax := case.of("syntax"):
        assert load_error is not None, f"{path.name}: expected a load error, it ran"
        (exp,) = syntax
        _check_diagnostic(load_error.diagnostics[0], exp)
        assert load_error.source is not None  # so it renders with the line and a caret
        return
    assert load_error is None, load_error.render()
    report = of_run(run).to_json()

    errors = case.of("error")
    if errors:
        (exp,) = errors
        assert run.status == "error", f"expected an error, status {run.status}"
        _check_diagnostic(run.error, exp)
        err = report["error"]
        assert (err["code"], err["line"], err["col"], err["message"]) == (
            run.error.code,
            run.error.span.line,
            run.error.span.col,
            run.error.message,
        )
        assert report["status"] == "error"
        peak = float(np.abs(run.backend.qd).max())
        assert peak < REST_QD, f"not brought to rest: max |qd| = {peak} rad/s"
        assert not run.arm.busy
    else:
        assert run.status == "ok", run.error.render(load_program(path).source)
        assert report["status"] == "ok" and report["error"] is None

    for exp in case.expectations:
        _check(run, report, exp)


def _check_diagnostic(diag, exp: Expectation) -> None:
    """`CODE at LINE:COL ["exact message" | ~"part of it"]`."""
    code, at, where, *message = exp.args
    assert at == "at" and len(message) <= 1, f"malformed: {exp.text}"
    line, col = (int(x) for x in where.split(":"))
    got = f"{diag.code} at {diag.span.line}:{diag.span.col} {diag.message!r}"
    assert (diag.code, diag.span.line, diag.span.col) == (code, line, col), got
    if message:
        (text,) = message
        if text.startswith("~"):
            assert shlex.split(text[1:])[0] in diag.message, got
        else:
            assert diag.message == shlex.split(text)[0], got


def _check(run: Run, report: dict, exp: Expectation) -> None:
    tol = DEFAULT_TOL if exp.tol is None else exp.tol
    args = exp.args
    if exp.kind == "globals":
        for item in args:
            name, _, text = item.partition("=")
            assert name in run.namespace, f"{name} was never set"
            actual = run.namespace[name]
            expected = parse_value(text)
            assert values_match(actual, expected, tol), f"{name} = {actual!r}, expected {text}"
            if name in run.interpreter.global_names:  # and the report says the same
                assert name in report["globals"]
    elif exp.kind == "pose":
        expected = _floats(args, 7, "pose")
        actual = np.array(report["final"]["tcp"])
        assert pose_close(actual, expected, tol), f"final TCP {np.round(actual, 5)}"
    elif exp.kind == "frame":
        key, *numbers = args
        expected = _floats(numbers, 7, "frame")
        actual = np.array(report["frames"][key])
        assert pose_close(actual, expected, tol), f"frame {key} = {np.round(actual, 5)}"
    elif exp.kind == "joint":
        j, value = int(args[0]), float(args[1])
        actual = report["final"]["q"][j - 1]
        assert abs(actual - value) <= tol, f"q{j} = {actual}"
    elif exp.kind == "gripper":
        assert abs(report["final"]["gripper"] - float(args[0])) <= tol
    elif exp.kind == "time":
        assert abs(report["sim_time_s"] - float(args[0])) <= tol, report["sim_time_s"]
    elif exp.kind == "ticks":
        assert report["ticks"] == int(args[0]), report["ticks"]


# ---- the suite itself -------------------------------------------------------------------


def test_the_suite_is_large_enough_and_every_header_parses():
    """At least 40 cases (issue 2), each with a readable expectation."""
    assert len(CASES) >= 40
    for path in CASES:
        read_case(path)


def test_value_comparison_can_fail():
    """The comparison the cases rely on tells values apart (it is not vacuous)."""
    assert values_match(np.array([1.0, 2.0]), parse_value("[1 2]"), 1e-9)
    assert not values_match(np.array([1.0, 2.0]), parse_value("[1 3]"), 1e-9)
    assert not values_match(np.array([1.0, 2.0]), parse_value("[1 2 3]"), 1e-9)
    assert not values_match(np.array([[1.0, 2.0]]).T, parse_value("[1 2]"), 1e-9)
    assert values_match(np.array([-1.0]), parse_value("-1"), 1e-9)
    assert not values_match("abc", parse_value("'abd'"), 1e-9)
    assert not values_match(1, parse_value("true"), 1e-9)
    assert not values_match(True, parse_value("1"), 1e-9)
    assert pose_close(np.array([0, 0, 0, -1.0, 0, 0, 0]), np.array([0, 0, 0, 1.0, 0, 0, 0]), 1e-9)
    assert not pose_close(
        np.array([0, 0, 1e-3, 1.0, 0, 0, 0]), np.zeros(3).tolist() + [1, 0, 0, 0], 5e-4
    )
