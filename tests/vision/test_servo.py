"""The servo law, Eq. 6 as PBVS (matrol.vision.servo), on exact measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vision_harness import MOUNT

from matrol.geometry.pose import transform_inverse as inverse
from matrol.geometry.rotations import rotation_exp, rotation_log
from matrol.vision.builtins import ServoConfig
from matrol.vision.servo import PBVS, desired_marker_in_camera, fraction, pose_errors


def _T(w, p) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rotation_exp(np.asarray(w, float))
    T[:3, 3] = p
    return T


vec = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)


@given(vec, vec, st.floats(0.0, 1.0))
@settings(max_examples=50, deadline=None)
def test_fraction_scales_angle_and_translation(w, p, s):
    E = _T(w * 2.5, p)
    F = fraction(E, s)
    assert np.allclose(F[:3, 3], s * p)
    assert np.allclose(rotation_log(F[:3, :3]), s * rotation_log(E[:3, :3]), atol=1e-9)
    assert np.allclose(fraction(E, 1.0), E, atol=1e-9)


def test_rotation_log_near_pi():
    R = rotation_exp(np.array([0.0, math.pi - 1e-7, 0.0]))
    assert np.allclose(np.abs(rotation_log(R)), [0.0, math.pi - 1e-7, 0.0], atol=1e-6)


@given(vec, vec, vec, vec)
@settings(max_examples=30, deadline=None)
def test_fixed_point_does_not_depend_on_the_mount(w1, p1, w2, p2):
    """T_c = T_d asks for no motion, whatever the camera mount is believed to be."""
    T_d = _T(w1, p1 * 0.3 + [0, 0, 0.5])
    mount = _T(w2 * 0.3, p2 * 0.1)
    servo = PBVS(T_d, mount, 0.5, 30.0)
    assert np.allclose(servo.correction(T_d), np.eye(4), atol=1e-12)


def _world_loop(mount_true, mount_nominal, gain, frames, start_offset):
    """The discrete law the follower's rate reproduces (matrol.motion.follow): an ideal
    arm moving K_g of the way to each frame's goal D, with an exact camera."""
    cfg = ServoConfig()
    G = cfg.grip_in_marker()
    marker = _T([0.0, 0.0, 0.3], [-0.65, 0.1, 0.905])  # marker in the base frame
    goal = marker @ G  # the TCP pose wanted
    T_d = desired_marker_in_camera(G, mount_nominal)
    servo = PBVS(T_d, mount_nominal, gain, 30.0)
    tcp = goal @ start_offset
    errors = []
    for _ in range(frames):
        T_c = inverse(tcp @ mount_true) @ marker
        D = servo.step(T_c, tcp).goal
        tcp = tcp @ fraction(inverse(tcp) @ D, gain)
        errors.append(pose_errors(inverse(goal) @ tcp))
    return np.array(errors), goal, tcp


def test_error_decays_by_one_minus_gain_per_frame():
    off = _T([0.05, -0.1, 0.2], [0.03, -0.02, -0.05])
    errors, _, _ = _world_loop(MOUNT, MOUNT, 0.4, 12, off)
    p0, o0 = pose_errors(off)
    for k, (p, o) in enumerate(errors, start=1):
        assert p == pytest.approx(p0 * 0.6**k, rel=1e-6, abs=1e-12)
        assert o == pytest.approx(o0 * 0.6**k, rel=1e-6, abs=1e-12)


def test_a_wrong_mount_still_converges_near_the_goal():
    """5 mm and 2 deg of mount error: the loop still converges, to a pose off by about
    the mount error (the camera's view is right, the TCP behind it is not)."""
    error = _T([0.0, math.radians(2.0), 0.0], [0.005, 0.0, 0.0])
    off = _T([0.1, 0.2, -0.3], [0.05, 0.04, -0.08])
    errors, goal, tcp = _world_loop(MOUNT @ error, MOUNT, 0.5, 60, off)
    p, o = errors[-1]
    assert abs(p - errors[-2][0]) < 1e-9  # settled
    assert p < 0.012 and o < math.radians(2.5)


def test_the_goal_does_not_depend_on_where_the_tcp_is():
    """With an exact camera and mount, every measurement gives the same goal D, the true
    one, from wherever it is taken: the reference follows a constant for a resting cube."""
    cfg = ServoConfig()
    G = cfg.grip_in_marker()
    marker = _T([0.0, 0.0, 0.3], [-0.65, 0.1, 0.905])
    goal = marker @ G
    servo = PBVS(desired_marker_in_camera(G, MOUNT), MOUNT, 0.5, 30.0)
    for off in (_T([0.05, -0.1, 0.2], [0.03, -0.02, -0.05]), _T([0.0, 0.4, 0.0], [0, 0, 0.5])):
        tcp = goal @ off
        T_c = inverse(tcp @ MOUNT) @ marker
        step = servo.step(T_c, tcp)
        assert np.allclose(step.goal, goal, atol=1e-12)
        p, o = pose_errors(off)
        assert step.ex == pytest.approx(p) and step.ey == pytest.approx(o)


def test_the_rate_is_the_gain_per_frame_in_continuous_time():
    assert PBVS(np.eye(4), np.eye(4), 0.5, 30.0).rate == pytest.approx(30.0 * math.log(2.0))
    assert PBVS(np.eye(4), np.eye(4), 0.3, 60.0).rate == pytest.approx(-60.0 * math.log(0.7))


def test_gain_must_be_a_fraction():
    with pytest.raises(ValueError, match="K_g"):
        PBVS(np.eye(4), np.eye(4), 1.5, 30.0)


def test_level_goal_view():
    """Level approach (incline 0): pre-grasp 0.15 m back from the cube centre, tool z
    into the face: the marker is 0.204 m ahead of the camera and 45 mm below its axis,
    upright, facing it."""
    T_d = desired_marker_in_camera(ServoConfig(incline=0.0).grip_in_marker(), MOUNT)
    assert np.allclose(T_d[:3, :3], np.diag([1.0, -1.0, -1.0]))
    assert np.allclose(T_d[:3, 3], [0.0, 0.045, 0.204])


def test_incline_points_the_tool_down_into_the_face():
    cfg = ServoConfig(incline=math.radians(15.0))
    G = cfg.grasp_in_marker()
    # Marker y is up on a side face: tool z has a downward (-y) component of sin 15.
    assert G[1, 2] == pytest.approx(-math.sin(math.radians(15.0)))
    assert np.allclose(G[:3, 3], [0.0, 0.0, -0.025])  # still the cube centre
