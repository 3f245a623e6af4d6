"""FORCE on the MuJoCo backend: pressing with a set force, compliance, the protective stop.

The bench of scene "placed" (top at 0.30 m) is the surface; the tool points down, so its
fingertips, 2 cm beyond the TCP, touch when the TCP is at 0.32 m.
"""

from __future__ import annotations

import numpy as np
import pytest

from matrol.language.parser import parse
from matrol.robots import create_backend
from matrol.robots import scene as sc
from matrol.robots.backend import SafetyStop
from matrol.runtime.runner import Run, RunOptions
from matrol.session.report import of_run

SURFACE_TCP_Z = sc.BENCH_TOP + sc.FINGER_TIP_BEYOND_TCP
DOWN = "0 0 1 0"  # tool z along -z


def _run(program: str, max_time: float = 10.0, **options) -> tuple[Run, dict]:
    backend = create_backend(
        "mujoco", scene="placed", start="bench", poses={"A": [0.8, 0.35, 0.325]}, **options
    )
    run = Run(parse(program, "force.mrl"), backend, RunOptions(max_time=max_time))
    run.execute()
    return run, of_run(run).to_json()


def _push(force_line: str, depth: float = 0.05) -> str:
    """Above the bench, then a MOVE to `depth` below the fingertips' contact height."""
    return f"""SPEED 0.5
MOVE [0.5 0 {SURFACE_TCP_Z + 0.03:.4f} {DOWN}]
SPEED 0.05
{force_line}
MOVE [0.5 0 {SURFACE_TCP_Z - depth:.4f} {DOWN}]
DELAY 1
"""


def test_pressing_down_with_10_newtons_holds_the_tcp_at_the_surface() -> None:
    """Acceptance: FORCE 1, [0 0 -10] and a target 5 cm into the bench end with 10 N of
    contact force (within 3 N) and the TCP at the surface."""
    run, report = _run(_push("FORCE 1, [0 0 -10]"))
    assert report["status"] == "ok", report["error"]
    f = run.backend.wrench
    assert f[2] == pytest.approx(10.0, abs=3.0)  # the bench pushes up on the tool
    assert f[2] == pytest.approx(10.0, abs=0.2)  # in fact: settled
    assert abs(f[0]) < 1.0 and abs(f[1]) < 1.0
    z = run.arm.here()[2]
    assert z == pytest.approx(SURFACE_TCP_Z, abs=1e-3)
    assert report["limits"]["max_wrist_force_n"] < 30.0  # the touch, filtered
    assert report["limits"]["joint_limit_violations"] == 0


def test_without_force_control_the_protective_stop_fires() -> None:
    run, report = _run(_push("FORCE 0"))
    assert report["status"] == "error"
    err = report["error"]
    assert err["kind"] == "safety" and err["code"] == "R002"
    assert err["line"] == 5  # the MOVE into the bench
    assert "wrist force" in err["message"] and "passed the 60 N limit" in err["message"]
    assert 60.0 < report["limits"]["max_wrist_force_n"] < 80.0
    backend = run.backend
    np.testing.assert_array_equal(backend.mj_data.ctrl[:7], 0.0)  # motion stopped
    assert run.arm.here()[2] > SURFACE_TCP_Z - 1e-3  # nothing pushed through the bench
    # The servos hold the arm where it stopped and do not press on: the force falls back
    # (the stop repeats while its filtered value is still above the limit).
    stops = 0
    for _ in range(200):
        try:
            backend.step(np.zeros(7))
        except SafetyStop:
            stops += 1
    assert stops < 10
    assert np.abs(backend.qd).max() < 1e-3
    assert run.arm.here()[2] > SURFACE_TCP_Z - 1e-3
    assert np.linalg.norm(backend.wrench[:3]) < 20.0


def test_max_force_sets_the_limit() -> None:
    run, report = _run(_push("FORCE 1, [0 0 -30]"), max_force=20.0)
    assert report["status"] == "error" and report["error"]["kind"] == "safety"
    assert "passed the 20 N limit" in report["error"]["message"]
    assert report["limits"]["wrist_force_limit_n"] == 20.0


def test_force_sign_convention_in_free_space() -> None:
    """FORCE 1, [0 0 -10] means "press down with 10 N": with nothing to push on, the tool
    moves down at Kf f_d, whatever the trajectory asks along z."""
    program = f"""MOVE [0.5 0 0.5 {DOWN}]
FORCE 1, [0 0 -10]
MOVE [0.5 0 0.6 {DOWN}]
"""
    run, report = _run(program)
    assert report["status"] == "ok"
    backend = run.backend
    J = backend.model.tcp_jacobian(backend.q)
    v = J @ backend.qd
    assert v[2] == pytest.approx(-10.0 * backend.force_gain[2], rel=0.02)
    assert abs(v[0]) < 1e-3 and abs(v[1]) < 1e-3


def test_zero_force_target_is_compliance() -> None:
    """The listing's FORCE 1, [0 0 0 0 0]: the pose is still tracked, and the arm yields to
    contact. A target 2 mm into the bench presses with about Kp e / Kf = 20 N instead of
    tripping the stop."""
    run, report = _run(_push("FORCE 1, [0 0 0 0 0]", depth=0.002), max_time=6.0)
    assert report["status"] == "ok", report["error"]
    kp, kf = run.arm.controller.kp[2], run.backend.force_gain[2]
    expected = kp * 0.002 / kf
    assert run.backend.wrench[2] == pytest.approx(expected, rel=0.1)
    assert run.arm.here()[2] == pytest.approx(SURFACE_TCP_Z, abs=1e-3)
