"""The robot link end to end: `matrol robot-server` in a process of its own, a program run
through `--backend udp://...`, and a lossy proxy between them (tests/links/proxy.py)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from matrol.geometry.pose import frame_to_pose, pose_error
from matrol.session import RunSpec, build_run
from tests.links.support import RATE, environment, session_ends, start_proxy, start_server
from tests.runs import session

PROGRAM = """FRAME a = [0.5 0.1 0.6 0 0 1 0]
FRAME b = [0.45 -0.1 0.55 0 0 1 0]
SPEED 0.5
MOVE a
MOVE b
DELAY 0.1
"""


@pytest.fixture(scope="module")
def in_process_tcp():
    s = session(PROGRAM, rate=RATE)
    assert s.execute() == "ok"
    return s.report.final["tcp"]


def _run(address: str, source: str = PROGRAM, **spec):
    s = build_run(RunSpec(program="link.mrl", source=source, backend=f"udp://{address}", **spec))
    s.execute()
    return s.report


def _same_place(report, tcp) -> None:
    dp, angle = pose_error(frame_to_pose(report.final["tcp"]), frame_to_pose(tcp))
    assert dp < 1e-3 and angle < math.radians(0.5), (dp, math.degrees(angle))


@pytest.fixture
def server():
    p, address = start_server("--backend", "kinematic")
    yield p, address
    p.stop()


def test_a_program_over_the_link_ends_where_it_does_in_process(server, in_process_tcp):
    proc, address = server
    report = _run(address)
    assert report.status == "ok", report.error
    _same_place(report, in_process_tcp)
    link = report.link
    assert report.backend == "udp" and link["address"] == f"udp://{address}"
    assert link["states"] > 0.9 * report.sim_time_s * RATE and not link["rejected"]
    time.sleep(0.3)
    (end,) = session_ends(proc)
    assert end["ended"] == "the client said BYE" and end["faults"] == 0
    assert end["on_time"] > 0.9 * end["periods"]


@pytest.mark.parametrize(
    "faults, counted",
    [
        (["--loss", "0.01"], None),
        (["--loss", "0.05"], "missing"),
        (["--loss", "0.2"], "missing"),
        (["--dup", "0.1"], "duplicate"),
        (["--reorder", "0.05"], "stale"),
        (["--burst-after", "80", "--burst", "19"], "missing"),
        (["--delay", "2", "--jitter", "0.5"], None),
    ],
    ids=["loss1", "loss5", "loss20", "dup10", "reorder", "burst19", "delay2ms"],
)
def test_the_program_survives_faults_below_the_stop(server, in_process_tcp, faults, counted):
    proc, address = server
    proxy, front = start_proxy(address, *faults)
    try:
        report = _run(front)
        time.sleep(0.2)  # the proxy passes the client's BYE on
    finally:
        proxy.kill()
    assert report.status == "ok", report.error
    _same_place(report, in_process_tcp)
    time.sleep(0.3)
    (end,) = session_ends(proc)
    assert end["faults"] == 0, (end, report.link, proc.lines)
    if counted in ("duplicate", "stale"):  # none applied twice, none applied late
        assert end["rejected"].get(counted, 0) + report.link[counted] > 0
    elif counted:
        assert end[counted] > 0


@pytest.mark.parametrize(
    "faults",
    [
        ["--burst-after", "80", "--burst", "21"],
        ["--delay", "10", "--jitter", "2"],
        ["--delay", "50", "--jitter", "5"],
    ],  # fmt: skip
    ids=["burst21", "delay10ms", "delay50ms"],
)
def test_faults_beyond_the_watchdog_stop_the_arm_and_end_the_run(server, faults):
    proc, address = server
    proxy, front = start_proxy(address, *faults)
    try:
        report = _run(front, "FRAME a = [0.5 0.1 0.6 0 0 1 0]\nSPEED 0.2\nMOVE a\n")
    finally:
        proxy.kill()
    assert report.status == "error"
    assert report.error.code in ("R002", "R006"), report.error
    time.sleep(0.3)
    ends = session_ends(proc)
    assert ends and ends[-1]["faults"] + ends[-1]["late"] > 0


def test_noise_and_forgeries_sent_to_the_server_change_nothing(server, in_process_tcp):
    import socket
    import threading

    proc, address = server
    host, port = address.split(":")
    stop = threading.Event()

    def attack():
        rng = np.random.default_rng(1)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        while not stop.is_set():
            for size in (5, 56, 112, 113, 600):  # noise, a HELLO's size, a COMMAND's, ...
                junk = bytearray(rng.integers(0, 256, size, dtype=np.uint8).tobytes())
                junk[:4] = b"MR\x01\x04" if size == 112 else junk[:4]
                s.sendto(bytes(junk), (host, int(port)))
            time.sleep(0.005)

    t = threading.Thread(target=attack, daemon=True)
    t.start()
    try:
        report = _run(address)
    finally:
        stop.set()
        t.join()
    assert report.status == "ok", report.error
    _same_place(report, in_process_tcp)
    time.sleep(0.3)
    (end,) = session_ends(proc)
    assert sum(end["rejected"].values()) > 0 and end["faults"] == 0


def test_the_server_stops_the_arm_when_its_client_is_killed(server, tmp_path):
    proc, address = server
    prog = tmp_path / "long.mrl"
    prog.write_text("FRAME a = [0.5 0.3 0.5 0 0 1 0]\nSPEED 0.1\nMOVE a\n")
    client = subprocess.Popen(
        [sys.executable, "-m", "matrol", "run", str(prog), "--backend", f"udp://{address}",
         "--quiet"], env=environment(), stderr=subprocess.PIPE,
    )  # fmt: skip
    deadline = time.monotonic() + 20
    while not any("session" in line for line in proc.lines) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # moving
    client.send_signal(signal.SIGKILL)
    client.wait()
    deadline = time.monotonic() + 5
    while not session_ends(proc) and time.monotonic() < deadline:
        time.sleep(0.05)
    (end,) = session_ends(proc)
    assert end["ended"] == "no valid command for 250 ms"  # 20 periods at 100 Hz, then 5
    assert end["faults"] == 1
    # the velocity decays to zero over the 20 periods; the kinematic arm has no braking
    assert end["stop_periods"] is not None and end["stop_periods"] <= 21


def test_the_client_errs_within_50_ms_when_the_server_is_killed():
    proc, address = start_server("--backend", "kinematic", rate=1000.0)  # the real rate
    s = build_run(RunSpec(program="link.mrl", source="FRAME a = [0.5 0.3 0.5 0 0 1 0]\n"
                          "SPEED 0.1\nMOVE a\n", backend=f"udp://{address}"))  # fmt: skip
    killed = []

    def kill_at_half_a_second(state) -> None:
        if state.t > 0.5 and not killed:
            os.kill(proc.proc.pid, signal.SIGKILL)
            killed.append(time.perf_counter())

    s.scheduler.add_hook(kill_at_half_a_second)
    s.execute()
    noticed = time.perf_counter() - killed[0]
    report = s.report
    assert report.status == "error" and report.error.code == "R006"
    assert report.error.kind == "link" and report.error.line == 3
    assert "no STATE for 50 ms" in report.error.message
    assert 0.045 < noticed < 0.25, noticed


def test_a_latched_fault_must_be_cleared_by_the_next_client(server):
    proc, address = server
    proxy, front = start_proxy(address, "--burst-after", "50", "--burst", "25")
    try:
        first = _run(front, "FRAME a = [0.5 0.1 0.6 0 0 1 0]\nSPEED 0.2\nMOVE a\n")
    finally:
        proxy.kill()
    assert first.status == "error" and "latched a fault" in first.error.message
    time.sleep(0.3)
    from matrol.session import UsageError

    with pytest.raises(UsageError, match="latched fault.*--clear-fault"):
        _run(address, "DELAY 0.05\n")
    time.sleep(0.3)
    cleared = _run(address, "DELAY 0.05\n", clear_fault=True)
    assert cleared.status == "ok", (cleared.error, proc.lines[-4:])


def test_an_idle_client_keeps_its_session_between_programs(server):
    """The REPL's case: a program, a pause at the prompt (the arm parked), another."""
    from matrol.repl import ReplSession

    proc, address = server
    said = []
    repl = ReplSession(RunSpec(backend=f"udp://{address}"), realtime=True, out=said.append)
    try:
        time.sleep(1.0)  # at the prompt before the first input
        assert repl.handle("MOVE [0.5 0.1 0.6 0 0 1 0]") and not said
        time.sleep(1.5)
        assert repl.handle("TDEPART [0 0 -0.05]") and not said
        assert repl.run.status == "ok"
    finally:
        repl.close()
    time.sleep(0.3)
    (end,) = session_ends(proc)
    assert end["ended"] == "the client said BYE" and end["faults"] == 0
