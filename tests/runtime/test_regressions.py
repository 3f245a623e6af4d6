"""Regression tests for runtime bugs found while writing the conformance suite.

Each test names the bug it pins down; the conformance programs cover the same ground
from the language side (tests/conformance/programs).
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from matrol.language.diagnostics import MatrolError
from matrol.language.parser import parse
from matrol.motion.arm import Arm
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.builtins import make_namespace
from matrol.runtime.interpreter import Interpreter
from matrol.runtime.runner import Run, RunOptions
from matrol.runtime.scheduler import Scheduler, Task
from tests.runs import session


@functools.cache
def _model() -> RobotModel:
    return RobotModel.load()


def _run(source: str) -> Run:
    return Run(parse(source, "regress.mrl"), KinematicBackend(_model()), RunOptions(max_time=5))


def test_invalid_escape_python_is_a_load_diagnostic_not_a_syntaxerror():
    """A `!` block that is not valid Python used to escape Run() as a raw SyntaxError
    (IndentationError); it is now a MatrolError E107 at the offending `!` line."""
    source = "a = 1\n! x = 1\n!   y = 2\n"
    with pytest.raises(MatrolError) as info:
        _run(source)
    (diag,) = info.value.diagnostics
    assert (diag.code, diag.span.line, diag.span.col) == ("E107", 3, 3)
    assert "unexpected indent" in diag.message
    assert info.value.source == source  # so the CLI can show the line and a caret


@pytest.mark.parametrize(
    ("source", "name", "col"),
    [("lambda = 3\nb = lambda + 1\n", "lambda", 5), ("x = robot.class\n", "class", 5)],
)
def test_python_keyword_as_a_name_is_a_load_diagnostic(source, name, col):
    """MatRoL names that Python reserves used to crash compiling the expression with a
    raw SyntaxError; they are now E003 at the name."""
    with pytest.raises(MatrolError) as info:
        _run(source)
    (diag,) = info.value.diagnostics
    assert diag.code == "E003"
    assert f"'{name}'" in diag.message
    assert diag.span.col == col


def test_trajectory_joint_minjerk_moves():
    """TRAJECTORY JOINT MINJERK used to fail every MOVE with "a jerk-limited (MINJERK)
    law needs a finite jerk limit per axis": the arm gave the joint line no jerk limit.
    It now moves, on the Cartesian rise time a_max / j_max, and reaches the frame."""
    run = _run("FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]\nTRAJECTORY JOINT MINJERK\nMOVE 1\n")
    assert run.execute() == "ok", run.error
    tcp = run.arm.here()
    assert abs(tcp[:3] - [0.5, 0.0, 0.8]).max() < 5e-4
    # Slower than the joint trapezoid of the same move (the jerk limit costs time).
    trapezoid = _run("FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]\nTRAJECTORY JOINT\nMOVE 1\n")
    assert trapezoid.execute() == "ok"
    assert run.backend.time > trapezoid.backend.time


def test_execute_keeps_a_callers_tick_hook(tmp_path):
    """Run.execute() used to overwrite scheduler.after_tick with the CSV logger (or
    None), silently dropping a hook a caller had installed (a live view, a probe). The
    hook is now called every tick, next to the log, with the tick's state."""
    run = session("DELAY 0.05\n", "regress.mrl", log=str(tmp_path / "log.csv"))
    calls = []
    run.scheduler.add_hook(lambda state: calls.append((state.tick, state.t)))
    assert run.execute() == "ok"
    assert len(calls) == run.ticks > 40
    assert calls[:2] == [(1, 0.0), (2, 0.001)]
    rows = (tmp_path / "log.csv").read_text().splitlines()
    assert len(rows) == 2 + run.ticks  # the log still writes: comment, header, a row a tick


@pytest.mark.parametrize("closer", ["END IF", "end  if", "ENDIF"])
def test_end_if_closes_a_block_if(closer):
    """`END IF` (two words) never parsed: the LALR parser took END for the END statement
    inside the block. It is now one token, so both spellings close an IF."""
    source = f"a = 0\nIF a > 10 THEN\n  b = 1\nELSE\n  b = 2\n{closer}\nc = 3\n"
    run = _run(source)
    assert run.execute() == "ok"
    assert (run.namespace["b"], run.namespace["c"]) == (2, 3)


def test_end_inside_an_if_block_is_still_the_end_statement():
    """The END statement keeps working inside a block, just before END IF."""
    run = _run("a = 1\nIF a THEN\n  END\nEND IF\nb = 2\n")
    assert run.execute() == "ok"
    assert "b" not in run.namespace


def test_robot_q_is_a_snapshot_not_a_live_view():
    """`q0 = robot.q` used to bind a read-only *view* of the backend's joint array, which
    the backend updates in place: q0 followed the robot, so "where was I" comparisons
    always said "nowhere". robot.q (qd, target, wrench) now return read-only copies."""
    run = _run(
        "FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]\n"
        "q0 = robot.q\n"
        "t0 = robot.target\n"
        "MOVE 1\n"
        "moved = norm(robot.q - q0)\n"
    )
    assert run.execute() == "ok"
    assert run.namespace["moved"] > 0.1
    assert list(run.namespace["q0"]) == list(run.backend.model.q_home)
    assert abs(run.namespace["t0"][:3] - run.arm.x_d[:3]).max() > 0.05
    assert not run.namespace["q0"].flags.writeable  # still not a way to command joints


@pytest.mark.parametrize(
    ("expr", "expected"),
    [
        ("3000000000 * 4000000000", 1.2e19),  # was -6446744073709551616 (int64 wrap)
        ("10^20", 1e20),  # was 7766279631452241920
        ("2^-1", 0.5),  # was "Integers to negative integer powers are not allowed."
        ("2 .^ -2", 0.25),
        ("0^-1", float("inf")),
        ("2^53 + 1", 2.0**53),  # past 2^53 an integer is a double, as in Matlab
        ("2^10", 1024),
        ("7 - 9", -2),
    ],
)
def test_integer_arithmetic_is_matlab_double_arithmetic(expr, expected):
    """Integer scalars went through numpy int64: products and powers past 2^63 wrapped
    around silently and a negative power was an error. They now behave like Matlab's
    doubles (and stay Python ints while exact, so `v(2^1)` still indexes)."""
    run = _run(f"x = {expr}\n")
    assert run.execute() == "ok", run.error
    x = run.namespace["x"]
    assert x == expected
    assert isinstance(x, int) == isinstance(expected, int)


def test_strings_are_rows_of_characters():
    """length('abc'), numel('abc') and size('abc') said 1 and [1 1] (numpy sees a str as
    one scalar) and s(1:2) gave an array of characters; a string is now a 1xN row of
    characters as in Matlab, and a range of it is a string."""
    run = _run("s = 'abcd'\nn = length(s)\nm = numel(s)\nz = size(s)\nt = s(2:3)\nc = s(4)\n")
    assert run.execute() == "ok", run.error
    ns = run.namespace
    assert (ns["n"], ns["m"], list(ns["z"]), ns["t"], ns["c"]) == (4, 4, [1, 4], "bc", "d")


def test_zeros_and_ones_take_matlab_dimensions():
    """zeros(2, 3) and ones(2, 3) failed with "Cannot interpret '3' as a data type"
    (numpy's second argument is a dtype) and zeros([2 3]) with a float shape. Both
    Matlab forms now give a 2x3 matrix; one dimension of 1 gives a vector, and
    zeros(n) stays a vector of n as documented."""
    run = _run("a = zeros(2, 3)\nb = ones([2 3])\nc = ones(1, 4)\nd = zeros(3)\n")
    assert run.execute() == "ok", run.error
    ns = run.namespace
    assert ns["a"].shape == ns["b"].shape == (2, 3)
    assert (ns["a"] == 0).all() and (ns["b"] == 1).all()
    assert list(ns["c"]) == [1, 1, 1, 1]
    assert ns["d"].shape == (3,)


def test_a_stop_mid_move_does_not_jump_the_velocity():
    """Arm.stop() started its brake at the current time, but x_d and xd_d had been
    sampled one tick earlier: the desired pose stalled for a tick and the controller
    changed the TCP velocity by about Kp v dt at once, 20 rad/s^2 from 1 rad/s (the
    limit is 4). The brake now starts at the sample's time: the deceleration stays
    within the Cartesian limits from the first braking tick on."""
    source = "FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]\nSPEED 0.5\nMOVE 1\n"
    run = Run(parse(source, "regress.mrl"), KinematicBackend(_model()), RunOptions(max_time=0.7))
    model = run.backend.model
    twists = []
    run.scheduler.add_hook(
        lambda state: twists.append(model.tcp_jacobian(run.backend.q) @ run.backend.qd)
    )
    assert run.execute() == "error" and run.error.code == "R003"
    v = np.array(twists)
    stop = int(round(0.7 / run.backend.dt))
    assert np.linalg.norm(v[stop, 3:]) > 0.5  # it was turning fast when stopped
    acc = np.diff(v[stop - 5 :], axis=0) / run.backend.dt
    assert np.linalg.norm(acc[:, :3], axis=1).max() < 1.05 * model.a_max
    assert np.linalg.norm(acc[:, 3:], axis=1).max() < 1.05 * model.alpha_max


def test_declaring_a_global_keeps_the_value_another_program_gave_it():
    """With two programs on one clock, a program declaring GLOBAL x after the other
    had set x took the empty default and published it back, erasing x for both: a
    ping-pong over GLOBALs never ended. GLOBAL now binds to the shared value."""

    def task(source):
        arm = Arm(KinematicBackend(RobotModel.load()))
        return Task(Interpreter(parse(source, "t.mrl"), arm, make_namespace(arm)), arm)

    first = task("GLOBAL x\nx = 42\nDELAY 0.01\ny = x\n")
    second = task("GLOBAL x\nz = x\n")
    sched = Scheduler([first, second])
    while not sched.done:
        sched.tick()
    assert second.interpreter.ns["z"] == 42
    assert first.interpreter.ns["y"] == 42


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("FOR i = 1:1e9\n  x = i\nNEXT i\n", "the range 1:1:1e+09 would have 1e+09 elements"),
        ("x = zeros(1e9)\n", "zeros(1000000000) would have 1e+09 elements"),
        ("x = ones(1e5, 1e5)\n", "ones(100000, 100000) would have 1e+10 elements"),
    ],
)
def test_huge_ranges_and_arrays_are_refused_not_allocated(source, message):
    """`FOR i = 1:1e9` built an 8 GB array inside one tick: seconds (or the machine's
    memory) out of reach of --max-time and Ctrl-C. Ranges and zeros/ones are limited
    to 10 million elements, beyond which they are a runtime error."""
    run = _run(source)
    assert run.execute() == "error"
    assert run.error.code == "R001" and run.error.message.startswith(message)
    assert run.wall_time < 2.0


def test_ranges_up_to_the_limit_still_work():
    """A large but sane range is made as before."""
    run = _run("x = 1:100000\nn = numel(x)\ns = x(100000)\n")
    assert run.execute() == "ok"
    assert (run.namespace["n"], run.namespace["s"]) == (100000, 100000)


def test_indexed_assignment_to_an_undefined_name_says_undefined_variable():
    """`x(2) = 1` with no x said "name 'x' is not defined" (Python's words) where every
    other use of an undefined name says "undefined variable 'x'"."""
    run = _run("a = 1\nx(2) = 1\n")
    assert run.execute() == "error"
    assert run.error.message == "undefined variable 'x'"
    assert (run.error.span.line, run.error.span.col) == (2, 1)


def test_builtin_calls_do_not_print_numpy_warnings():
    """sqrt(-1), log(0) and mod(1, 0) printed numpy RuntimeWarnings pointing into
    matrol/runtime/values.py on the console of a run; the operators were silenced
    already, calls now are too (the values are NaN and -Inf as before)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run = _run("a = sqrt(-1)\nb = log(0)\nc = mod(1, 0)\n")
        assert run.execute() == "ok", run.error
    assert np.isnan(run.namespace["a"]) and run.namespace["b"] == -np.inf


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("a = 1\n! exit()\nb = 2\n", "in `!` escape: exit() would end matrol"),
        ("a = 1\n! import sys\n! sys.exit(3)\n", "in `!` escape: exit() would end matrol"),
        ("a = 1\nexit()\n", "exit() would end matrol"),
    ],
)
def test_exit_in_a_program_is_a_runtime_error_not_the_end_of_matrol(source, message):
    """`! exit()` raised SystemExit through Run.execute: `matrol run` ended with exit
    code 0 (or the program's number), no report, no diagnostic. It is now R001 at that
    line, and the run ends like any other error."""
    run = _run(source)
    assert run.execute() == "error"
    assert run.error.code == "R001" and run.error.message.startswith(message)
    assert "b" not in run.namespace
