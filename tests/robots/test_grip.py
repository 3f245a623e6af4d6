"""GRIP on the MuJoCo backend: a closed gripper holds a cube by friction through the
fastest allowed move, and opening lets it go.

Blind picks in scene "placed": the cube's pose is stated (seeded x, y and yaw on the
bench), the grasp frame is the cube's centre with the tool pointing down and the fingers
closing on two opposite faces. "Slip" is the largest change of the cube's position in
the TCP frame from the settled grasp through the lift (20 cm) and the carry (40 cm), both
at SPEED 1 and ACC 1. MATROL_SEEDS sets how many seeds the slow test runs (default 3).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from matrol.geometry.rotations import quat_mul, quat_to_matrix
from matrol.language.parser import parse
from matrol.robots import create_backend
from matrol.robots import scene as sc
from matrol.runtime.runner import Run, RunOptions
from matrol.session.report import of_run

SEEDS = int(os.environ.get("MATROL_SEEDS", "3"))
SLIP_LIMIT_M = 0.005
LIFT_LINES = (12, 13)
"""The program's lift and carry lines, over which the slip is measured."""


def _fmt(values) -> str:
    return " ".join(f"{v:.6f}" for v in values)


def pick_program(seed: int, interpolation: str = "cartesian") -> tuple[str, np.ndarray]:
    """A blind pick, lift, carry and set-down of cube A at a seeded pose on the bench."""
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(0.45, 0.55), rng.uniform(-0.22, -0.18)
    yaw = rng.uniform(-math.pi / 4, math.pi / 4)
    cube = np.array([x, y, sc.BENCH_TOP + sc.CUBE_SIZE / 2, *sc.yaw_quat(yaw)])
    grasp = np.concatenate((cube[:3], quat_mul(cube[3:], [0.0, 0.0, 1.0, 0.0])))
    program = f"""FRAME cube_A = [{_fmt(cube)}]
FRAME 5 = [{_fmt(grasp)}]
SPEED 0.5
GRIP 1
APPRO 5, 0.1
SPEED 0.1
MOVE 5
GRIP 0
DELAY 0.5
SPEED 1
ACC 1
TRAJECTORY {interpolation}; MOVE 5 + [0 0 0.2]
MOVE 5 + [0 0.4 0.2]
SPEED 0.1
TRAJECTORY cartesian
MOVE 5 + [0 0.4 0]
GRIP 1
DELAY 0.5
DEPART 0.1
"""
    return program, cube


def run_pick(seed: int, interpolation: str = "cartesian") -> dict:
    program, cube = pick_program(seed, interpolation)
    backend = create_backend("mujoco", scene="placed", start="bench", poses={"A": cube})
    run = Run(parse(program, "pick.mrl"), backend, RunOptions(max_time=30))
    m, d = backend.mj_model, backend.mj_data
    tcp, body = m.site("tcp").id, m.body("cube_A").id
    measured = {"ref": None, "slip": 0.0, "turn": 0.0, "held": None}
    step = backend.step

    def measuring_step(qd):
        step(qd)
        if run.interpreter.line not in LIFT_LINES:
            return
        R = d.site_xmat[tcp].reshape(3, 3)
        p = R.T @ (d.xpos[body] - d.site_xpos[tcp])
        Rc = R.T @ d.xmat[body].reshape(3, 3)
        if measured["ref"] is None:
            measured["ref"] = (p, Rc)
            measured["held"] = p
        p0, R0 = measured["ref"]
        measured["slip"] = max(measured["slip"], float(np.linalg.norm(p - p0)))
        cos = (np.trace(R0.T @ Rc) - 1.0) / 2.0
        measured["turn"] = max(measured["turn"], math.acos(min(1.0, max(-1.0, cos))))

    backend.step = measuring_step
    status = run.execute()
    report = of_run(run).to_json()
    return {
        "status": status,
        "error": report["error"],
        "slip": measured["slip"],
        "turn_deg": math.degrees(measured["turn"]),
        "held_at": measured["held"],
        "cube_start": cube,
        "cube_end": np.array(report["objects"]["A"]),
        "tcp_end": run.arm.here(),
        "tracking": report["limits"]["max_velocity_tracking_error_rad_s"],
        "report": report,
    }


def _check(result: dict) -> None:
    assert result["status"] == "ok", result["error"]
    assert result["slip"] < SLIP_LIMIT_M, result["slip"]
    assert result["turn_deg"] < 2.0
    # Held at the TCP: the grasp centre.
    np.testing.assert_allclose(result["held_at"], 0.0, atol=1e-3)
    # Opening let it go: it stayed on the bench, upright, where it was set down, while the
    # gripper went up 10 cm.
    end, start = result["cube_end"], result["cube_start"]
    np.testing.assert_allclose(end[:3], start[:3] + [0, 0.4, 0], atol=3e-3)
    up = quat_to_matrix(end[3:])[:, 2]
    assert up[2] > math.cos(math.radians(2.0))
    assert result["tcp_end"][2] == pytest.approx(start[2] + 0.1, abs=2e-3)


def test_a_closed_gripper_holds_a_cube_through_the_fastest_move() -> None:
    result = run_pick(0)
    _check(result)
    report = result["report"]
    assert report["limits"]["joint_limit_violations"] == 0
    assert report["limits"]["max_measured_joint_speed_ratio"] <= 1.0 + 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(SEEDS))
def test_blind_picks_over_seeds(seed: int) -> None:
    _check(run_pick(seed))


@pytest.mark.slow
def test_a_joint_interpolated_lift_holds_too() -> None:
    _check(run_pick(1, "joint"))


@pytest.mark.parametrize(("opening", "gap"), [(1.0, 0.09), (0.5, 0.046), (0.0, 0.002)])
def test_grip_sets_the_finger_opening(opening: float, gap: float) -> None:
    backend = create_backend("mujoco", scene="empty")
    backend.set_gripper(opening)
    for _ in range(800):
        backend.step(np.zeros(7))
    assert backend.gripper == opening
    assert backend.finger_opening() == pytest.approx(gap, abs=1.5e-3)
