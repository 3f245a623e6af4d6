"""Poses: matrix round trips, validation, composition, MatRoL offsets, and the crossing
between a program's frames and tool poses."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from matrol.geometry.pose import (
    as_frame,
    as_pose,
    frame_to_pose,
    matrix_to_pose,
    offset_base,
    offset_frame,
    offset_tool,
    pose_compose,
    pose_error,
    pose_inverse,
    pose_to_frame,
    pose_to_matrix,
    quat_norm_error,
    transform_inverse,
)
from matrol.geometry.rotations import quat_normalize, rpy_to_matrix

FRAME1 = [0.5, 0.0, 0.3, 0.707, 0.0, 0.707, 0.0]  # a pose: tool z along +x
num = st.floats(-2.0, 2.0, allow_nan=False)
poses = (
    st.lists(num, min_size=7, max_size=7)
    .filter(lambda v: sum(x * x for x in v[3:]) > 1e-2)
    .map(as_pose)
)
rpy = st.floats(-3.0, 3.0, allow_nan=False)


def same_pose(a, b):
    return np.allclose(pose_to_matrix(a), pose_to_matrix(b), atol=1e-9)


@given(poses)
def test_matrix_round_trip(p):
    T = pose_to_matrix(p)
    assert np.array_equal(T[3], [0, 0, 0, 1])
    back = matrix_to_pose(T)
    assert back[3] >= 0.0
    assert same_pose(back, p)
    assert same_pose(matrix_to_pose(T[:3]), p)


def test_as_pose_normalises_and_keeps_sign():
    p = as_pose(FRAME1)
    assert np.isclose(np.linalg.norm(p[3:]), 1.0)
    assert np.allclose(p[3:], [math.sqrt(0.5), 0, math.sqrt(0.5), 0])
    assert as_pose([0, 0, 0, -2, 0, 0, 0])[3] == -1.0
    src = np.array(FRAME1)
    as_pose(src)[0] = 9.0
    assert src[0] == 0.5  # a new array, never a view


def test_as_pose_accepts_matrices():
    T = pose_to_matrix(as_pose(FRAME1))
    assert same_pose(as_pose(T), FRAME1)
    assert same_pose(as_pose(T[:3].tolist()), FRAME1)


@pytest.mark.parametrize(
    "bad, message",
    [
        ([0, 0, 0, 0, 0, 0, 0], "normalise"),
        ([1, 2, 3], "shape"),
        ([0, 0, 0, 1, 0, 0, float("nan")], "non-finite"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "proper rotation"),
        (np.diag([2.0, 2.0, 2.0, 1.0]), "proper rotation"),
        (np.vstack([np.eye(4)[:3], [0, 0, 1, 1]]), "last row"),
    ],
)
def test_as_pose_rejects(bad, message):
    with pytest.raises(ValueError, match=message):
        as_pose(bad)


def test_matrix_to_pose_tolerates_hand_typed_rotation():
    T = np.eye(4)
    T[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    T[:3, :3] += 1e-4  # four significant digits
    assert np.allclose(matrix_to_pose(T)[3:], [math.sqrt(0.5), 0, math.sqrt(0.5), 0], atol=1e-3)


@given(poses, poses)
def test_compose_and_inverse_are_matrix_algebra(a, b):
    Ta, Tb = pose_to_matrix(a), pose_to_matrix(b)
    assert np.allclose(pose_to_matrix(pose_compose(a, b)), Ta @ Tb)
    assert np.allclose(pose_to_matrix(pose_inverse(a)), np.linalg.inv(Ta))
    assert np.allclose(transform_inverse(Ta), np.linalg.inv(Ta), atol=1e-12)
    assert np.allclose(transform_inverse(Ta) @ Ta, np.eye(4), atol=1e-12)
    assert np.allclose(pose_compose(a, pose_inverse(a)), [0, 0, 0, 1, 0, 0, 0], atol=1e-12)


def test_offset_base_translation_only_moves_in_base_axes():
    p = as_pose(FRAME1)
    out = offset_base(p, [0, 0, 0.1])
    assert np.allclose(out, [0.5, 0, 0.4, *p[3:]])


def test_offset_tool_moves_along_tool_z():
    # FRAME 1: tool z points along base +x, so TDEPART [0 0 0.15] approaches along +x
    out = offset_tool(FRAME1, [0, 0, 0.15])
    assert np.allclose(out[:3], [0.65, 0, 0.3], atol=1e-12)
    assert np.allclose(out[3:], as_pose(FRAME1)[3:])


@given(poses, rpy, rpy, rpy)
def test_six_vector_offsets_rotate_about_base_or_tool_axes(p, r, pi, y):
    d = [0.1, -0.2, 0.3, r, pi, y]
    T = pose_to_matrix(p)
    base = pose_to_matrix(offset_base(p, d))
    assert np.allclose(base[:3, 3], T[:3, 3] + d[:3])
    assert np.allclose(base[:3, :3], rpy_to_matrix(r, pi, y) @ T[:3, :3])
    tool = pose_to_matrix(offset_tool(p, d))
    assert np.allclose(tool[:3, 3], T[:3, 3] + T[:3, :3] @ d[:3])
    assert np.allclose(tool[:3, :3], T[:3, :3] @ rpy_to_matrix(r, pi, y))


def test_offset_rejects_wrong_length():
    with pytest.raises(ValueError, match="offset"):
        offset_base(FRAME1, [1, 2])


def test_pose_error_and_norm_error():
    a = as_pose(FRAME1)
    b = offset_tool(a, [0.03, 0.04, 0.0, 0.0, 0.0, 0.25])
    dist, angle = pose_error(a, b)
    assert np.isclose(dist, 0.05) and np.isclose(angle, 0.25)
    assert pose_error(a, np.r_[a[:3], -a[3:]]) == (0.0, 0.0)
    assert quat_norm_error(FRAME1) < 0.01
    assert np.isclose(quat_norm_error([0, 0, 0, 1.02, 0, 0, 0]), 0.02)
    assert quat_norm_error(as_pose([0, 0, 0, 3, 1, 0, 0])) < 1e-15
    assert np.allclose(as_pose([0, 0, 0, 3, 4, 0, 0])[3:], quat_normalize([3, 4, 0, 0]))


# ---- frames (the program's notation) and poses ---------------------------------------


def test_a_frame_reads_its_quaternion_as_matlabs_quat2dcm():
    """MATLAB's documented example, quat2dcm([1 0 1 0]) = [0 0 -1; 0 1 0; 1 0 0], is the
    rotation block of the frame: the listing's (0.707, 0, 0.707, 0) has tool z along -x."""
    pose = frame_to_pose([0.0, 0.0, 1.1, 1.0, 0.0, 1.0, 0.0])
    R = pose_to_matrix(pose)[:3, :3]
    assert np.allclose(R, [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-12)
    assert np.allclose(pose[:3], [0.0, 0.0, 1.1])


@given(poses)
def test_frames_and_poses_cross_both_ways(p):
    frame = pose_to_frame(p)
    assert frame[3] >= 0.0
    assert same_pose(frame_to_pose(frame), p)
    # Matrices mean the same on both sides of the crossing.
    T = pose_to_matrix(p)
    assert same_pose(frame_to_pose(T), p)
    assert same_pose(frame_to_pose(as_frame(T)), p)


def test_a_frame_keeps_its_written_sign_and_is_normalised():
    frame = as_frame([0.1, 0.2, 0.3, -2.0, 0.0, 2.0, 0.0])
    assert np.allclose(frame, [0.1, 0.2, 0.3, -math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0])
    assert np.allclose(frame_to_pose(frame)[3:], [-math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0])


def test_a_row_or_column_of_seven_is_a_frame():
    """The one conversion of a program value: a 1x7 or 7x1 array (an escape's numpy value,
    lint's folded constant) reads as the 7-vector, on both sides of the crossing."""
    v = np.array([0.1, 0.2, 0.3, 2.0, 0.0, 2.0, 0.0])
    for shaped in (v.reshape(1, 7), v.reshape(7, 1), v.tolist()):
        assert np.array_equal(as_frame(shaped), as_frame(v))
        assert np.array_equal(frame_to_pose(shaped), frame_to_pose(v))
        assert np.array_equal(as_pose(shaped), as_pose(v))
    src = v.reshape(7, 1)
    as_frame(src)[0] = 9.0
    assert src[0, 0] == 0.1  # a new array, never a view


@pytest.mark.parametrize(
    "bad, got",
    [
        ("cube A", "a string"),
        (1.5, "the number 1.5"),
        ([1.0, 2.0, 3.0], "shape (3,)"),
        (np.ones((1, 3)), "shape (3,)"),  # a row is a vector, as MatRoL reads it
        (np.ones((7, 2)), "shape (7, 2)"),
        (None, "NoneType"),
    ],
)
def test_a_value_that_is_no_frame_says_what_it_got(bad, got):
    for convert in (as_frame, frame_to_pose, as_pose):
        with pytest.raises(ValueError) as exc:
            convert(bad)
        assert str(exc.value) == f"a pose is [x y z qw qx qy qz] or a 4x4/3x4 matrix, got {got}"


@given(poses, st.lists(num, min_size=6, max_size=6))
def test_a_frame_offset_is_the_pose_offset(p, d):
    frame = pose_to_frame(p)
    assert same_pose(frame_to_pose(offset_frame(frame, d)), offset_base(p, d))
