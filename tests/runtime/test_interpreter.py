"""The interpreter's tick semantics, the scheduler, and what a Run leaves behind.

- a program is a coroutine stepped once per control tick: straight-line code runs
  within one tick, a backward jump ends the tick (one loop iteration per tick), a
  motion blocks until the arm is idle, and a statement budget bounds a tick;
- GOSUB/RETURN keep a stack (nesting, recursion);
- two programs on one Scheduler, each with its own arm and backend, share GLOBALs;
- the report JSON (issue 2's fields) and the CSV log.
"""

from __future__ import annotations

import csv
import functools
import json

import numpy as np
import pytest

from matrol.language.parser import parse
from matrol.motion.arm import Arm
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime import interpreter as interpreter_module
from matrol.runtime.builtins import make_namespace
from matrol.runtime.interpreter import Interpreter
from matrol.runtime.scheduler import Scheduler, Task
from matrol.session import Session
from tests.runs import session

F1 = "[0.5 0 0.8 0.7071 0 -0.7071 0]"


@functools.cache
def _model() -> RobotModel:
    return RobotModel.load()


def make_run(source: str, **options) -> Session:
    options.setdefault("max_time", 10.0)
    return session(source, "interp.mrl", **options)


def ticks_until(run: Session, condition, limit: int = 100_000) -> int:
    """Step the scheduler until condition() holds; return how many ticks it took."""
    for n in range(1, limit + 1):
        run.scheduler.tick()
        if condition():
            return n
    raise AssertionError("condition never held")


# ---- one tick at a time ------------------------------------------------------------------


def test_straight_line_code_runs_within_one_tick():
    """Assignments, IFs and forward GOTOs without motion all run in the first tick."""
    run = make_run("a = 1\nIF a THEN b = 2\nGOTO x\nb = 99\nLABEL x\nc = a + b\n")
    run.scheduler.tick()
    assert run.scheduler.done
    assert (run.namespace["b"], run.namespace["c"]) == (2, 3)
    assert run.ticks == 1


@pytest.mark.parametrize(
    "loop",
    [
        "REPEAT\n  n = n + 1\nUNTIL n >= 50\n",
        "LABEL top\nn = n + 1\nIF n < 50 THEN GOTO top\n",
        "FOR i = 1 TO 50\n  n = n + 1\nNEXT i\n",
        "FOR i = 1:50\n  n = n + 1\nNEXT\n",
    ],
    ids=["repeat", "goto", "for-to", "for-in"],
)
def test_a_loop_without_motion_advances_one_iteration_per_tick(loop):
    """Each backward jump ends the tick: the counter goes up by exactly one a tick and
    simulated time passes (50 iterations take 50 ticks, not one)."""
    run = make_run("n = 0\n" + loop)
    seen = []
    for _ in range(60):
        run.scheduler.tick()
        seen.append(run.namespace["n"])
        if run.scheduler.done:
            break
    assert seen == list(range(1, 51))
    assert run.backend.time == pytest.approx(50 * run.backend.dt)


def test_a_motion_blocks_the_program_until_the_arm_is_idle():
    """The statement after a MOVE runs in the first tick after the arm went idle."""
    run = make_run(f"FRAME 1 = {F1}\nMOVE 1\ndone = 1\n")
    n = ticks_until(run, lambda: not run.arm.busy)
    assert "done" not in run.namespace and n > 500  # it moved for a while
    run.scheduler.tick()
    assert run.namespace["done"] == 1


def test_delay_blocks_for_its_time_to_the_tick():
    """DELAY 0.1 at 1 kHz: the next statement runs after exactly 100 ticks."""
    run = make_run("t0 = robot.time\nDELAY 0.1\nt1 = robot.time\n")
    n = ticks_until(run, lambda: "t1" in run.namespace)
    assert n == 101  # 100 ticks of waiting, then the tick that runs t1 = ...
    assert run.namespace["t1"] - run.namespace["t0"] == pytest.approx(0.1)


def test_the_statement_budget_bounds_one_tick(monkeypatch):
    """Straight-line code longer than the budget is cut into ticks of `budget`
    statements (the budget is read when the coroutine starts)."""
    monkeypatch.setattr(interpreter_module, "STATEMENT_BUDGET", 5)
    run = make_run("x = 0\n" + "x = x + 1\n" * 12)
    counts = []
    while not run.scheduler.done:
        run.scheduler.tick()
        counts.append(run.namespace["x"])
    assert counts == [4, 9, 12]  # 5 statements a tick, the first one being x = 0


def test_the_real_statement_budget_is_ten_thousand():
    """With the shipped budget, a 10 050-statement straight program needs two ticks."""
    budget = interpreter_module.STATEMENT_BUDGET
    assert budget == 10_000
    run = make_run("x = 0\n" + "x = x + 1\n" * (budget + 49))
    run.scheduler.tick()
    assert run.namespace["x"] == budget - 1
    run.scheduler.tick()
    assert run.scheduler.done and run.namespace["x"] == budget + 49


# ---- GOSUB / RETURN ----------------------------------------------------------------------


def test_gosub_return_stack_nests_and_recurses():
    """GOSUB pushes its return point and RETURN pops it: nested calls come back in
    order and a subroutine may call itself (depth 30)."""
    source = """
order = []
depth = 0
GOSUB a
order = [order 9]
GOSUB down
STOP
LABEL a
order = [order 1]
GOSUB b
order = [order 3]
RETURN
LABEL b
order = [order 2]
RETURN
LABEL down
depth = depth + 1
IF depth < 30 THEN GOSUB down
RETURN
"""
    run = make_run(source)
    assert run.execute() == "ok", run.error
    assert list(run.namespace["order"]) == [1, 2, 3, 9]
    assert run.namespace["depth"] == 30
    assert run.interpreter._stack == []  # every call returned


def test_return_with_an_empty_stack_is_a_runtime_error():
    """A RETURN reached without a GOSUB stops the run with R001 at the RETURN."""
    run = make_run("a = 1\nRETURN\n")
    assert run.execute() == "error"
    assert (run.error.code, run.error.span.line) == ("R001", 2)


# ---- two programs, one clock -------------------------------------------------------------


def _task(source: str, name: str) -> Task:
    """A program with its own arm and backend (and its own model: no shared cache)."""
    arm = Arm(KinematicBackend(RobotModel.load()))
    interp = Interpreter(parse(source, name), arm, make_namespace(arm))
    return Task(interp, arm)


def test_two_programs_on_one_scheduler_share_their_globals():
    """Program B sets a GLOBAL after a DELAY; program A, waiting on it in a REPEAT,
    sees it in the next tick. A non-GLOBAL variable of the same name is not shared,
    and both arms tick on the one clock."""
    a = _task(
        "GLOBAL flag\nflag = 0\nlocal = 1\nREPEAT\n  seen = robot.time\nUNTIL flag == 1\nGRIP 0\n",
        "a.mrl",
    )
    b = _task("GLOBAL flag\nlocal = 2\nDELAY 0.05\nflag = 1\nset_at = robot.time\n", "b.mrl")
    sched = Scheduler([a, b])
    while not sched.done:
        sched.tick()
        assert sched.ticks < 1000
    na, nb = a.interpreter.ns, b.interpreter.ns
    assert na["flag"] == nb["flag"] == 1
    assert (na["local"], nb["local"]) == (1, 2)
    # A's last look at the clock came one tick after B's write at the same time.
    assert na["seen"] == pytest.approx(nb["set_at"] + a.arm.backend.dt)
    assert a.arm.backend.gripper == 0.0 and b.arm.backend.gripper == 1.0
    assert a.arm.time == b.arm.time == pytest.approx(sched.ticks * a.arm.backend.dt)


def test_shared_globals_flow_both_ways():
    """A ping-pong over two GLOBALs: each program waits for the other's turn."""
    ping = _task(
        "GLOBAL turn, count\nturn = 0\ncount = 0\n"
        "REPEAT\n  IF turn == 0 THEN\n    count = count + 1\n    turn = 1\n  ENDIF\n"
        "UNTIL count >= 5\n",
        "ping.mrl",
    )
    pong = _task(
        "GLOBAL turn, count, seen\nseen = 0\nDELAY 0.002\n"
        "REPEAT\n  IF turn == 1 THEN\n    seen = seen + 1\n    turn = 0\n  ENDIF\n"
        "UNTIL seen >= 5\n",
        "pong.mrl",
    )
    sched = Scheduler([ping, pong])
    while not sched.done:
        sched.tick()
        assert sched.ticks < 1000
    assert ping.interpreter.ns["count"] == 5
    assert pong.interpreter.ns["seen"] == 5
    assert pong.interpreter.ns["count"] == 5  # pong sees ping's counter too


# ---- the report --------------------------------------------------------------------------

REPORT_KEYS = {
    "program", "status", "error", "backend", "robot", "seed", "sim_time_s", "wall_time_s",
    "ticks", "control_rate_hz", "final", "frames", "globals", "limits",
}  # fmt: skip


def test_report_of_a_good_run_has_issue_2s_fields():
    """Every field of issue 2, with the types and values of this run, and JSON-clean."""
    run = make_run(
        f"GLOBAL a, v, s\nFRAME 1 = {F1}\nFRAME tool = 1 + [0 0 -0.1]\na = 3\nv = [1 2]\n"
        "s = 'x'\nMOVE 1\nGRIP 0\n",
        seed=7,
    )
    assert run.execute() == "ok"
    report = json.loads(json.dumps(run.report.to_json()))  # survives JSON
    assert report.keys() >= REPORT_KEYS
    assert report["program"] == "interp.mrl"
    assert (report["status"], report["error"]) == ("ok", None)
    assert (report["backend"], report["robot"], report["seed"]) == ("kinematic", "pa10", 7)
    assert report["ticks"] == run.ticks > 500
    assert report["sim_time_s"] == pytest.approx(report["ticks"] / 1000)
    assert report["wall_time_s"] > 0 and report["control_rate_hz"] == pytest.approx(1000)
    final = report["final"]
    assert len(final["q"]) == 7 and len(final["tcp"]) == 7 and final["gripper"] == 0
    assert np.allclose(final["tcp"][:3], [0.5, 0, 0.8], atol=5e-4)
    assert set(report["frames"]) == {"1", "tool"}
    assert len(report["frames"]["1"]) == 7 and all(
        isinstance(x, float) for x in report["frames"]["1"]
    )
    assert report["globals"] == {"a": 3, "v": [1.0, 2.0], "s": "x"}
    limits = report["limits"]
    assert limits["joint_limit_violations"] == 0
    assert 0 < limits["max_joint_speed_ratio"] <= 1.0


def test_report_of_a_failed_run_carries_the_error():
    """A runtime error fills "error" with its kind, code, message and position."""
    run = make_run("a = 1\n  b = nothing + 1\n")
    assert run.execute() == "error"
    report = json.loads(json.dumps(run.report.to_json()))
    assert report["status"] == "error"
    assert report["error"] == {
        "kind": "runtime",
        "code": "R001",
        "message": "undefined variable 'nothing'",
        "path": "interp.mrl",
        "line": 2,
        "col": 3,
        "hint": "",
    }


def test_report_of_a_time_limit_says_limit():
    """--max-time exceeded: kind "limit", code R003, at the line that was running."""
    run = make_run("LABEL x\nGOTO x\n", max_time=0.05)
    assert run.execute() == "error"
    err = run.report.to_json()["error"]
    assert (err["kind"], err["code"], err["line"]) == ("limit", "R003", 2)
    assert 0.051 <= run.report.sim_time_s < 0.06  # the limit, plus the stop's ticks


def test_globals_set_from_the_spec_are_reported():
    """RunSpec.set (the CLI's --set) gives GLOBALs their values before the program starts."""
    run = make_run("GLOBAL a b\nb = a * 2\n", set={"a": "3"})
    assert run.execute() == "ok"
    assert run.report.globals == {"a": 3, "b": 6}


# ---- the CSV log -------------------------------------------------------------------------

LOG_HEADER = (
    ["t", "file", "line"]
    + [f"q{i}" for i in range(1, 8)]
    + [f"qd{i}" for i in range(1, 8)]
    + [f"tcp_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    + [f"des_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    + ["fx", "fy", "fz", "tx", "ty", "tz", "gripper", "servo_pos_err", "servo_ori_err"]
)


@pytest.mark.parametrize("every", [1, 7, 10])
def test_csv_log_has_the_columns_and_one_row_every_n_ticks(tmp_path, every):
    """After the comment naming the robot, the header is t, file, line, q1..q7, qd1..qd7,
    tcp_*, des_*, fx..tz, gripper and the servo errors (empty: nothing servoed); there are
    ticks // N rows, N ticks apart. A row is the state at the start of its tick (when
    the desired pose was sampled), so the first row of N = 1 is t = 0 at home."""
    path = tmp_path / "run.csv"
    run = make_run(
        f"FRAME 1 = {F1}\nSPEED 0.8\nMOVE 1\nGRIP 0\nDELAY 0.01\n",
        log=str(path),
        log_every=every,
    )
    assert run.execute() == "ok"
    with path.open(newline="") as f:
        assert f.readline().startswith("# matrol log: robot=pa10 backend=kinematic")
        rows = list(csv.reader(f))
    assert rows[0] == LOG_HEADER
    body = rows[1:]
    assert len(body) == run.ticks // every
    assert all(len(r) == len(LOG_HEADER) for r in body)
    dt = run.backend.dt
    t = np.array([float(r[0]) for r in body])
    assert np.allclose(np.diff(t), every * dt)
    assert t[0] == pytest.approx((every - 1) * dt)
    assert {r[1] for r in body} == {"interp.mrl"}
    lines = {int(r[2]) for r in body}
    assert {3, 5} <= lines  # the MOVE and the DELAY lines appear
    assert {r[-1] for r in body} == {""}
    if every == 1:
        q0 = np.array([float(x) for x in body[0][3:10]])
        assert np.allclose(q0, run.backend.model.q_home)
        assert t[-1] == pytest.approx(run.backend.time - dt)
    assert float(body[-1][-3]) == 0.0  # closed by GRIP 0 before the DELAY
    tcp = np.array([[float(x) for x in r[17:20]] for r in body])
    des = np.array([[float(x) for x in r[24:27]] for r in body])
    assert tcp[-1] == pytest.approx([0.5, 0.0, 0.8], abs=5e-4)  # it logged the motion
    assert des[-1] == pytest.approx([0.5, 0.0, 0.8], abs=1e-6)
    assert np.ptp(tcp[:, 2]) > 0.05


def test_csv_log_continues_through_the_brake(tmp_path):
    """After an error the smooth stop is logged too: rows up to the end of the brake."""
    path = tmp_path / "stop.csv"
    run = make_run(f"FRAME 1 = {F1}\nMOVE 1\n", log=str(path), max_time=0.3)
    assert run.execute() == "error"
    with path.open(newline="") as f:
        rows = list(csv.reader(f))[2:]
    assert len(rows) == run.ticks
    assert float(rows[-1][0]) > 0.31  # the brake ran after the limit
    qd_last = np.array([float(x) for x in rows[-1][10:17]])
    assert np.abs(qd_last).max() < 0.01


def test_shown_values_leave_rounding_out_of_vectors_and_matrices():
    """The REPL's and the debugger's answers: an element below 1e-12 of a vector or
    matrix is rounding left over and shows as 0 (HERE at home, tool up, is exactly
    [0.1 0 1.2 1 0 0 0] up to it); a scalar shows as it is."""
    from matrol.runtime.values import show_value

    here = np.array([0.1, 0.0, 1.2, 1.0, -0.0, -2.7755575615628914e-17, -0.0])
    assert show_value(here) == "[0.1 0 1.2 1 0 0 0]"
    assert show_value(np.array([[1.0, 3e-13], [-1e-12, 2.5e-7]])) == "[1 0; -1e-12 2.5e-07]"
    assert show_value(2.7755575615628914e-17) == "2.77556e-17"
    assert show_value(np.array([True, False])) == "[1 0]"
