"""atks / vsm_Rot / vsm_config in a run: a synthetic camera on the kinematic arm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_harness import MOUNT, SERVO_ONLY, cube_pose, model, synthetic_run

from matrol.geometry.pose import pose_error, pose_to_frame
from matrol.geometry.rotations import rotation_exp
from matrol.language.parser import parse
from matrol.robots.kinematic import KinematicBackend
from matrol.runtime.runner import Run

ONE_DEG = math.radians(1.0)


@pytest.mark.parametrize("x, y, yaw", [(-0.62, 0.1, 0.4), (-0.69, -0.2, -0.6)])
def test_servo_reaches_the_grasp_approach_pose(x, y, yaw):
    # 3.5 s: near (-0.69, -0.2) the arm is close to a singularity, and the follower slows
    # there to keep the joints within their limits (2.7 s to 5 mm / 6 deg; docs/vision.md).
    run, session = synthetic_run(SERVO_ONLY.format(duration=3.5), cube_pose(x, y, yaw))
    assert run.execute() == "ok", run.error
    [ep] = session.report()
    assert ep["pattern"] == "A"
    assert ep["t_5mm_6deg"] is not None and ep["t_1mm_1deg"] is not None
    assert ep["t_5mm_6deg"] <= ep["t_1mm_1deg"] < 3.5
    assert ep["final_pos_err_m"] < 5e-4
    assert ep["final_ori_err_rad"] < 0.5 * ONE_DEG
    ns = run.namespace
    assert ns["atk_seen"] is True and ns["atk_pos"].shape == (3,)
    assert ns["ex"] < 1e-3 and ns["ey"] < ONE_DEG
    # xc is a program value: a frame, as HERE gives it, not the controller's pose.
    p, o = pose_error(ns["xc"], pose_to_frame(run.arm.here()))
    assert p < 1e-3 and o < ONE_DEG


def test_the_listing_loop_exits_on_its_thresholds():
    src = """
GLOBAL ex ey atk_pos atk_rot
FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]';
! atks('A');
move 1;
REPEAT
     ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot);
UNTIL (ex < 0.005) && (ey < 0.06);
TDEPART [0 0 0.15];
"""
    run, session = synthetic_run(src, cube_pose(-0.65, 0.0, 0.3))
    assert run.execute() == "ok", run.error
    [ep] = session.report()
    assert ep["t_end"] < run.backend.time - 0.5  # closed when TDEPART took over
    assert ep["final_pos_err_m"] < 0.01 and ep["final_ori_err_rad"] < 0.1
    ns = run.namespace
    assert ns["ex"] < 0.005 and ns["ey"] < 0.06


def test_hidden_pattern_times_out_at_the_escape_line():
    src = SERVO_ONLY.format(duration=10)
    run, session = synthetic_run(src, cube_pose(-0.65, 0.0, 0.0), hidden=True)
    assert run.execute() == "error"
    msg = run.error.message
    assert "'A'" in msg and "not seen" in msg and "timeout" in msg
    line = next(i for i, t in enumerate(src.splitlines(), start=1) if "vsm_Rot" in t)
    assert run.error.span.line == line
    [ep] = session.report()
    assert ep["t_end"] - ep["t_start"] == pytest.approx(2.0, abs=0.01)
    assert ep["t_5mm_6deg"] is None


def test_vsm_rot_without_atks_is_an_error():
    src = "! [xc,ex,ey] = vsm_Rot([], []);\n"
    run, _ = synthetic_run(src, cube_pose(-0.65, 0.0, 0.0))
    assert run.execute() == "error"
    assert "atks" in run.error.message


def test_atks_rejects_a_letterless_pattern():
    run, _ = synthetic_run("! atks('?');\n", cube_pose(-0.65, 0.0, 0.0))
    assert run.execute() == "error"
    assert "no marker for '?'" in run.error.message


def test_one_correction_per_camera_frame():
    """vsm_Rot is called every tick; it changes the target only on a new frame."""
    src = SERVO_ONLY.format(duration=1.0).replace(
        "! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot);",
        "! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot); calls = calls + 1\n"
        "  ! changes = changes + (not np.array_equal(xc, last)); last = xc",
    )
    src = src.replace("move 1;", "move 1;\n! calls = 0; changes = 0; last = 0")
    run, session = synthetic_run(src, cube_pose(-0.65, 0.0, 0.0))
    assert run.execute() == "ok", run.error
    ns = run.namespace
    assert ns["calls"] > 900  # one per tick
    assert 25 <= ns["changes"] <= 32  # one per frame at 30 Hz


def test_vsm_config_reads_and_sets():
    src = "! c0 = vsm_config(); c1 = vsm_config(Kg=0.3, timeout=1.5, incline=0.1)\n"
    run, session = synthetic_run(src, cube_pose(-0.65, 0.0, 0.0))
    assert run.execute() == "ok", run.error
    assert run.namespace["c0"]["Kg"] == 0.5
    assert run.namespace["c1"]["Kg"] == 0.3 and session.config.timeout == 1.5
    for bad in ("vsm_config(Kg=0)", "vsm_config(speed=1)", "vsm_config(T_d=[1, 2])"):
        run, _ = synthetic_run(f"! {bad}\n", cube_pose(-0.65, 0.0, 0.0))
        assert run.execute() == "error"
        assert "vsm_config" in run.error.message


def test_camera_mount_error_is_absorbed():
    """The camera 5 mm and 2 deg off its nominal mount, the program not told: the servo
    still converges, within about the mount error of the goal (gripper tolerance)."""
    err = np.eye(4)
    err[:3, :3] = rotation_exp(np.array([math.radians(1.2), math.radians(-1.6), 0.0]))
    err[:3, 3] = [0.003, -0.004, 0.0]
    run, session = synthetic_run(
        SERVO_ONLY.format(duration=2.5), cube_pose(-0.65, 0.05, 0.3), true_mount=MOUNT @ err
    )
    assert run.execute() == "ok", run.error
    [ep] = session.report()
    assert ep["final_pos_err_m"] < 0.012
    assert ep["final_ori_err_rad"] < 2.5 * ONE_DEG
    assert ep["t_5mm_6deg"] is None or ep["t_5mm_6deg"] < 2.5


def test_a_backend_without_a_camera_explains():
    from matrol.vision.session import attach

    run = Run(parse("! atks('A');\n", "t.mrl"), KinematicBackend(model()))
    assert attach(run) is None
    assert run.execute() == "error"
    assert "no camera" in run.error.message
