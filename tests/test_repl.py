"""The REPL, typed into as a person would: through a pseudo-terminal (pexpect), and the
engine (ReplSession) directly for what a screen check cannot pin down."""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from matrol.repl import ReplSession
from matrol.session import RunSpec, UsageError

pexpect = pytest.importorskip("pexpect")

PROMPT = "matrol>"
TCP = re.compile(r"tcp = \[([-+0-9. ]+)\]")


@pytest.fixture
def repl(tmp_path):
    child = pexpect.spawn(
        sys.executable,
        # From the bench posture: the sessions' frames are in front of the robot, tool down.
        ["-m", "matrol", "repl", "--backend", "kinematic", "--start", "bench"]
        + ["--history", str(tmp_path / "h")],
        encoding="utf-8",
        timeout=30,
        dimensions=(40, 120),
        env={"TERM": "xterm", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )
    child.expect(PROMPT)
    yield child
    child.close(force=True)


def _state_tcp(child) -> np.ndarray:
    child.sendline(":state")
    child.expect(TCP)
    values = np.array([float(v) for v in child.match.group(1).split()])
    child.expect(PROMPT)
    return values


def test_a_session_typed_at_the_prompt(repl) -> None:
    repl.sendline("FRAME 1 = [0.5 0 0.8 0.707 0 -0.707 0]")
    repl.expect(PROMPT)
    repl.sendline("MOVE 1")
    repl.expect(PROMPT)
    np.testing.assert_allclose(_state_tcp(repl)[:3], [0.5, 0.0, 0.8], atol=5e-4)

    # A multi-line block: the prompt continues until UNTIL closes it.
    repl.sendline("x = 0")
    repl.expect(PROMPT)
    repl.sendline("REPEAT")
    repl.sendline("x = x + 1")
    repl.sendline("UNTIL x >= 5")
    repl.expect(PROMPT)
    repl.sendline("! print('x is', x * 10)")
    repl.expect("x is 50")
    repl.expect(PROMPT)

    # An error is a diagnostic and the session goes on.
    repl.sendline("y = nothere")
    repl.expect(r"<repl \d+>:1:1: error\[R001\]: undefined variable 'nothere'")
    repl.expect(PROMPT)
    repl.sendline("MOVE [1 2")
    repl.expect(r"error\[E001\]")
    repl.expect(PROMPT)

    # Ctrl-C during a long move brakes the robot short of its goal, at rest.
    repl.sendline("FRAME 2 = [0.3 0.4 0.6 0.707 0 -0.707 0]")
    repl.expect(PROMPT)
    repl.sendline("SPEED 0.05")
    repl.expect(PROMPT)
    repl.sendline("MOVE 2")
    time.sleep(1.5)
    repl.sendintr()
    repl.expect("interrupted: the robot braked to a stop")
    repl.expect(PROMPT)
    first = _state_tcp(repl)
    assert np.linalg.norm(first[:3] - [0.3, 0.4, 0.6]) > 0.05
    assert np.linalg.norm(first[:3] - [0.5, 0.0, 0.8]) > 0.01
    time.sleep(0.3)
    np.testing.assert_allclose(_state_tcp(repl), first, atol=1e-6)  # it stays stopped

    repl.sendline(":quit")
    repl.expect(pexpect.EOF)


def test_the_engine_shares_state_between_inputs() -> None:
    out: list[str] = []
    session = ReplSession(RunSpec(backend="kinematic"), realtime=False, out=out.append)
    session.handle("GLOBAL g")
    session.handle("g = [1 2 3]")
    session.handle("FRAME home = HERE")
    session.handle("! h = g * 2")
    assert list(session.namespace["h"]) == [2, 4, 6]
    assert "home" in session.frames
    session.handle(":frames")
    assert out[-1].startswith("FRAME home = [")
    session.handle(":reset")
    assert "h" not in session.namespace and not session.frames


@pytest.mark.parametrize(
    ("text", "more"),
    [
        ("REPEAT", True),
        ("REPEAT\n x = 1\nUNTIL x", False),
        ("IF a THEN", True),
        ("IF a THEN b = 1", False),
        ("FOR i = 1 TO 3\n x = i", True),
        ("x = [1 2 ...", True),
        ("! for i in range(3):", True),
        ("! for i in range(3):\n!   print(i)\n", False),
        ("! print(1)", False),
        (":load x.mrl", False),
    ],
)
def test_what_continues_a_block(text: str, more: bool) -> None:
    assert ReplSession.needs_more(text) is more


def test_load_makes_procedures_callable(tmp_path) -> None:
    lib = tmp_path / "lib.mrl"
    lib.write_text("LABEL twice\n! z = z * 2\nRETURN\n")
    out: list[str] = []
    session = ReplSession(RunSpec(backend="kinematic"), realtime=False, out=out.append)
    session.handle(f":load {lib}")
    assert out[-1] == f"loaded {lib}: twice"
    session.handle("z = 21")
    session.handle("GOSUB twice")
    assert session.namespace["z"] == 42


LISTING = Path(__file__).resolve().parents[1] / "programs" / "visual_servo.mrl"


@pytest.mark.slow
def test_the_repl_servos_with_the_camera_and_runs_the_listing(tmp_path) -> None:
    """The REPL builds its world as `matrol run` does: on mujoco it has the wrist camera
    and the vision builtins. Typed as the listing's first lines, the servo tracks cube A
    and `:state` shows its error; after `:reset`, `:run` of the listing ends ok."""
    child = pexpect.spawn(
        sys.executable,
        ["-m", "matrol", "repl", "--sim", "--fast", "--seed", "1",
         "--history", str(tmp_path / "h")],
        encoding="utf-8", timeout=240, dimensions=(40, 160),
        env={"TERM": "xterm", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
             "MUJOCO_GL": "egl"},
    )  # fmt: skip
    try:
        child.expect(PROMPT)
        for line in ("GLOBAL ex ey atk_pos atk_rot",  # as the listing: defined before a sighting
                     "FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]", "! atks('A')", "MOVE 1",
                     "! t0 = robot.time"):  # fmt: skip
            child.sendline(line)
            child.expect(PROMPT)
        child.sendline("REPEAT\n! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot)\nUNTIL robot.time > t0 + 2")
        child.expect(PROMPT)
        child.sendline(":state")
        child.expect(r"servo A: (\d+\.\d) mm, (\d+\.\d) deg")
        assert float(child.match.group(1)) < 6.0 and float(child.match.group(2)) < 6.0
        child.expect(PROMPT)
        child.sendline(":reset")
        child.expect(PROMPT)
        child.sendline(f":run {LISTING}")
        child.expect(f"{re.escape(str(LISTING))}: ok")
        child.expect(PROMPT)
        child.sendline(":quit")
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)


@pytest.mark.slow
def test_run_in_the_repl_releases_cube_a_at_frame_2() -> None:
    """`:run programs/visual_servo.mrl` does what `matrol run` does: cube A ends on the
    drop shelf at FRAME 2 (within 1.5 cm, as bench_listing counts a release)."""
    from matrol.geometry.pose import pose_to_frame
    from matrol.outcomes import listing_release

    out: list[str] = []
    repl = ReplSession(RunSpec(seed=1), realtime=False, out=out.append)
    try:
        repl.handle(f":run {LISTING}")
        assert out[-1] == f"{LISTING}: ok", out
        objects = {k: pose_to_frame(p) for k, p in repl.backend.object_poses().items()}
        assert listing_release(objects).ok
    finally:
        repl.close()


def test_a_bad_world_option_is_a_usage_error() -> None:
    with pytest.raises(UsageError, match="--camera-rate"):
        ReplSession(RunSpec(backend="kinematic", camera_rate=0.0), realtime=False)


def test_an_escape_that_does_not_return_is_stopped_and_the_repl_goes_on(tmp_path) -> None:
    """Ctrl-C interrupts a running escape; the escape watchdog ends one that hangs; the
    session survives both."""
    child = pexpect.spawn(
        sys.executable,
        ["-m", "matrol", "repl", "--backend", "kinematic", "--escape-timeout", "6",
         "--history", str(tmp_path / "h")],
        encoding="utf-8", timeout=30, dimensions=(40, 120),
        env={"TERM": "xterm", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )  # fmt: skip
    try:
        child.expect(PROMPT)
        child.sendline("! print('spinning'); exec('while True: pass')")
        child.expect("spinning")
        # prompt_toolkit hands the terminal back (Ctrl-C as a signal again) only once its
        # cursor-position request has timed out, which pexpect never answers
        time.sleep(2.0)
        child.sendintr()
        child.expect("interrupted: the robot braked to a stop")
        child.expect(PROMPT)
        child.sendline("! while True: pass")
        child.expect(r"<repl \d+>:1:3: error\[R005\]: the `!` block ran 6.0 s without returning")
        child.expect(PROMPT)
        child.sendline("! print('still', 6 * 7)")
        child.expect("still 42")
        child.expect(PROMPT)
    finally:
        child.close(force=True)


@pytest.mark.parametrize(
    ("typed", "shown"),
    [
        ("x", "[1 2 3]"),
        ("x(2)", "2"),
        ("x + 1", "[2 3 4]"),
        ("M", "[1 2; 3 4]"),
        ("M(2, 1)", "3"),
        ("s", "'abc'"),
        ("b", "1"),
    ],
)
def test_a_bare_expression_shows_its_value(typed: str, shown: str) -> None:
    out: list[str] = []
    repl = ReplSession(RunSpec(backend="kinematic"), realtime=False, out=out.append)
    for line in ("x = [1 2 3]", "M = [1 2; 3 4]", "s = 'abc'", "b = 3 > 2"):
        repl.handle(line)
    assert out == []  # statements show nothing
    repl.handle(typed)
    assert out == [shown]


def test_here_and_the_robot_view_show_the_tcp_frame() -> None:
    out: list[str] = []
    repl = ReplSession(RunSpec(backend="kinematic"), realtime=False, out=out.append)
    repl.handle("HERE")
    repl.handle("robot.tcp")
    assert out[0] == out[1] and out[0].startswith("[") and len(out[0][1:-1].split()) == 7
    repl.handle("print(1)")  # a call that returns None shows only what it prints
    assert len(out) == 2


@pytest.mark.parametrize(
    ("typed", "message"),
    [
        ("robot(1)", "1:1: error[R001]: a RobotView can be neither called nor indexed"),
        ("y(2)", "1:1: error[R001]: index 2 out of range 1..1"),
        ("nothere", "1:1: error[R001]: undefined variable 'nothere'"),
    ],
)
def test_calling_or_indexing_what_cannot_be_says_so(typed: str, message: str) -> None:
    out: list[str] = []
    repl = ReplSession(RunSpec(backend="kinematic"), realtime=False, out=out.append)
    repl.handle("y = 5")
    repl.handle(typed)
    assert len(out) == 1 and message in out[0]
    assert f"1 | {typed}" in out[0]  # the caret under the input as typed


def test_the_continuation_prompt_and_the_status_line(tmp_path) -> None:
    child = pexpect.spawn(
        sys.executable,
        # From the bench posture: the sessions' frames are in front of the robot, tool down.
        ["-m", "matrol", "repl", "--backend", "kinematic", "--start", "bench"]
        + ["--history", str(tmp_path / "h")],
        encoding="utf-8", timeout=30, dimensions=(40, 160),
        env={"TERM": "xterm", "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)},
    )  # fmt: skip
    try:
        child.expect(PROMPT)
        child.send("REPEAT\r")
        child.expect(r"\n\x1b\[0m {4}\.\.\.")  # the documented `...` prompt, right-aligned
        child.send("UNTIL 1\r")
        child.expect(PROMPT)
        child.sendline("FRAME 1 = HERE + [0 0 -0.1]")
        child.expect(PROMPT)
        child.sendline("SPEED 0.05")
        child.expect(PROMPT)
        child.sendline("MOVE 1")  # 2 s at 5 cm/s: the status line shows meanwhile
        child.expect(r"t +\d+\.\d+ s  <repl \d+>:1  tcp \[")
        child.expect(PROMPT)
    finally:
        child.close(force=True)


def test_bare_expressions_answer_at_the_prompt(repl) -> None:
    """Typed at the prompt: the values show as MatRoL writes them, and calling or
    indexing what cannot be is an error at the input, the session going on."""
    repl.sendline("x = [1 2 3]")
    repl.expect(PROMPT)
    done = r"\x1b\[\?2004l"  # the prompt lets go of the line: what follows is the answer
    frame = r"\[(-?[0-9.]+ ){6}-?[0-9.]+\]\r\n"
    for typed, shown in (("x", r"\[1 2 3\]\r\n"), ("x(2)", r"2\r\n"), ("HERE", frame),
                         ("robot.tcp", frame)):  # fmt: skip
        repl.sendline(typed)
        repl.expect(done + shown)
        repl.expect(PROMPT)
    repl.sendline("robot(1)")
    repl.expect(r"<repl \d+>:1:1: error\[R001\]: a RobotView can be neither called nor indexed")
    repl.expect(PROMPT)
    repl.sendline("! print('on', int(x[2]))")  # Python indexing in an escape
    repl.expect("on 3")
    repl.expect(PROMPT)
