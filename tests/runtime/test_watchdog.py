"""The escape watchdog: a `!` block that does not return ends the run at its line.

Bad programs first: a busy loop, one that swallows exceptions, a blocking sleep, a MatRoL
loop bounded only by --max-wall; then the same in a thread (a batch worker's) and Ctrl-C
in an escape, through the command line.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from tests.runs import session


def _ends_in_r005(source: str, line: int, timeout: float = 0.3):
    run = session(source, "dog.mrl", escape_timeout=timeout)
    start = time.perf_counter()
    assert run.execute() == "error"
    wall = time.perf_counter() - start
    report = run.report
    assert (report.error.kind, report.error.code, report.error.line) == ("watchdog", "R005", line)
    assert "without returning; the robot is not controlled while an escape runs" in (
        report.error.message
    )
    return run, wall


def test_a_busy_escape_ends_at_its_line_and_the_arm_brakes():
    run, wall = _ends_in_r005("a = 1\n! while True: pass\n", 2)
    assert wall < 2.0
    assert "the `!` block ran 0.3 s" in run.report.error.message
    assert np.abs(run.backend.qd).max() < 1e-6


def test_the_line_inside_a_multiline_escape_is_named():
    source = "! n = 0\n! while True:\n!     n += 1\n"
    run, _ = _ends_in_r005(source, 2)
    assert run.report.error.col == 3


SWALLOWING = (
    "! while True:\n!     try:\n!         while True: pass\n!     except {}:\n!         pass\n"
)


def test_an_escape_catching_exception_cannot_swallow_it():
    _ends_in_r005(SWALLOWING.format("Exception"), 3)


def test_a_bare_except_is_interrupted_again():
    """`except:` catches an interruption; the watchdog raises again every timeout until
    one lands where the escape cannot catch it (in the except clause, the loop head)."""
    run = session(SWALLOWING.format("BaseException"), "dog.mrl", escape_timeout=0.05)
    start = time.perf_counter()
    assert run.execute() == "error"
    assert time.perf_counter() - start < 20.0
    assert run.report.error.code == "R005" and 1 <= run.report.error.line <= 5


def test_a_blocking_sleep_is_interrupted():
    _, wall = _ends_in_r005("! import time\n! time.sleep(30)\n", 2)
    assert wall < 2.0


def test_mid_motion_the_arm_brakes_after_the_timeout():
    """An escape that hangs while the arm moves (a servo loop's): the arm brakes after."""
    source = (
        "FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]\nSPEED 0.2\nREPEAT\n"
        "  ! if robot.time > 0.5: time_to_hang()\nUNTIL 0\n"
    )
    run = session(source, "dog.mrl", escape_timeout=0.3)
    run.namespace["time_to_hang"] = lambda: [None for _ in iter(int, 1)]
    assert run.execute() == "error" and run.report.error.code == "R005"
    assert np.abs(run.backend.qd).max() < 1e-6


def test_a_watched_run_in_a_worker_thread():
    """A batch worker runs in a thread: the watchdog interrupts that thread instead."""
    result = {}

    def work():
        run = session("! while True: pass\n", "dog.mrl", escape_timeout=0.3)
        result["status"] = run.execute()
        result["code"] = run.report.error.code

    worker = threading.Thread(target=work)
    worker.start()
    worker.join(timeout=10)
    assert not worker.is_alive()
    assert result == {"status": "error", "code": "R005"}


def test_max_wall_bounds_a_matrol_loop():
    run = session("LABEL x\nGOTO x\n", "dog.mrl", max_wall=0.3)
    start = time.perf_counter()
    assert run.execute() == "error"
    assert time.perf_counter() - start < 2.0
    assert (run.report.error.kind, run.report.error.code) == ("limit", "R003")
    assert "wall-time limit of 0.3 s" in run.report.error.message


def test_a_refused_line_is_the_plan_s_error_not_the_watchdog_s(monkeypatch):
    """The plan check of a refused MOVE (the self-motion search, tens of ms, seconds on a
    loaded machine) is matrol's own work: it does not count as the program's tick."""
    from matrol.motion.arm import Arm

    search = Arm._redundant_start

    def slow_search(self, line, q0):  # as on a machine loaded ten times over
        time.sleep(0.4)
        return search(self, line, q0)

    monkeypatch.setattr(Arm, "_redundant_start", slow_search)
    s = session("MOVE [-0.6 0 0.5 0.707 0 0.707 0]\n", escape_timeout=0.2)
    assert s.execute() == "error"
    assert s.report.error.code == "R001" and "takes joint E1 past its limit" in (
        s.report.error.message
    )


def test_a_run_that_returns_in_time_is_left_alone():
    run = session("! import time\n! time.sleep(0.05)\nDELAY 0.1\n", "dog.mrl", escape_timeout=0.5)
    assert run.execute() == "ok"


def test_ctrl_c_in_an_escape_interrupts_the_run(tmp_path):
    prog, report, spinning = tmp_path / "spin.mrl", tmp_path / "r.json", tmp_path / "spinning"
    prog.write_text(f"x = 1\n! open({str(spinning)!r}, 'w').close()\n! while True: pass\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "matrol", "run", str(prog), "--backend", "kinematic",
         "--escape-timeout", "60", "--report", str(report)],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 60  # on a loaded machine the imports alone take seconds
    while not spinning.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert json.loads(report.read_text())["status"] == "interrupted"


def test_the_cli_reports_the_timeout_in_one_diagnostic(tmp_path):
    prog, report = tmp_path / "spin.mrl", tmp_path / "r.json"
    prog.write_text("x = 1\n! while True: pass\n")
    proc = subprocess.run(
        [sys.executable, "-m", "matrol", "run", str(prog), "--backend", "kinematic",
         "--max-time", "1", "--report", str(report)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 1
    assert f"{prog}:2:3: error[R005]: the `!` block ran 2.0 s without returning" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert json.loads(report.read_text())["error"]["kind"] == "watchdog"


@pytest.mark.parametrize("value", ["0", "-1", "nan"])
def test_a_bad_escape_timeout_is_a_usage_error(tmp_path, capsys, value):
    from matrol.cli import main

    prog = tmp_path / "p.mrl"
    prog.write_text("x = 1\n")
    assert main(["run", str(prog), "--backend", "kinematic", "--escape-timeout", value]) == 2
    assert "--escape-timeout must be a time above 0 s" in capsys.readouterr().err
