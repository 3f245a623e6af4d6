"""Quaternion, matrix and angle-set conversions; slerp; the Eq. 7 orientation error."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from matrol.motion.rotations import (
    matrix_to_quat,
    matrix_to_rpy,
    matrix_to_zyz,
    quat_angle,
    quat_conj,
    quat_error,
    quat_from_axis_angle,
    quat_mul,
    quat_normalize,
    quat_to_axis_angle,
    quat_to_matrix,
    rotation_log,
    rpy_to_matrix,
    rpy_to_quat,
    slerp,
    zyz_to_matrix,
    zyz_to_quat,
)

component = st.floats(-1.0, 1.0, allow_nan=False)
quats = (
    st.tuples(component, component, component, component)
    .filter(lambda q: sum(x * x for x in q) > 1e-3)
    .map(lambda q: quat_normalize(np.array(q)))
)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


def same_rotation(a, b, atol=1e-9):
    return np.allclose(a, b, atol=atol) or np.allclose(a, -np.asarray(b), atol=atol)


def Rx(a):
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def Ry(a):
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def Rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


@given(quats)
def test_quat_matrix_round_trip_canonical(q):
    R = quat_to_matrix(q)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    back = matrix_to_quat(R)
    assert back[0] >= 0.0
    assert np.isclose(np.linalg.norm(back), 1.0)
    assert same_rotation(back, q)


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -2, 3)])
def test_matrix_to_quat_at_half_turn(axis):
    # trace = -1: the case that breaks the naive w-first formula
    q = quat_from_axis_angle(axis, math.pi)
    assert same_rotation(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)


@given(quats, quats)
def test_quat_mul_composes_like_matrices(a, b):
    assert np.allclose(quat_to_matrix(quat_mul(a, b)), quat_to_matrix(a) @ quat_to_matrix(b))
    assert np.allclose(quat_mul(a, quat_conj(a)), [1, 0, 0, 0], atol=1e-12)


def test_quat_normalize_rejects_zero():
    with pytest.raises(ValueError, match="normalise"):
        quat_normalize([0, 0, 0, 0])


def test_seed_frame_is_quarter_turn_about_y():
    R = quat_to_matrix(quat_normalize([0.707, 0, 0.707, 0]))
    assert np.allclose(R, Ry(math.pi / 2), atol=1e-12)


@given(quats)
def test_axis_angle_round_trip(q):
    axis, angle = quat_to_axis_angle(q)
    assert 0.0 <= angle <= math.pi
    assert np.isclose(np.linalg.norm(axis), 1.0)
    assert same_rotation(quat_from_axis_angle(axis, angle), q)
    log = rotation_log(quat_to_matrix(q))
    assert np.isclose(np.linalg.norm(log), angle, atol=1e-7)
    # at angle pi, axis and -axis are the same rotation: compare rotations
    assert np.allclose(
        quat_to_matrix(quat_from_axis_angle(log, np.linalg.norm(log))), quat_to_matrix(q)
    )


def test_axis_angle_identity_and_zero_axis():
    axis, angle = quat_to_axis_angle([1, 0, 0, 0])
    assert angle == 0.0 and np.linalg.norm(axis) == 1.0
    assert np.array_equal(quat_from_axis_angle([0, 0, 0], 0.0), [1, 0, 0, 0])
    with pytest.raises(ValueError):
        quat_from_axis_angle([0, 0, 0], 0.1)


@given(quats, quats)
def test_quat_error_is_sin_half_angle_times_axis(q_d, q):
    e = quat_error(q_d, q)
    axis, angle = quat_to_axis_angle(quat_mul(q_d, quat_conj(q)))
    assert np.allclose(e, math.sin(angle / 2) * axis, atol=1e-12)
    # the double cover must not flip the error (Eq. 7 with w >= 0)
    assert np.allclose(quat_error(q_d, -q), e, atol=1e-15)
    assert np.allclose(quat_error(-q_d, q), e, atol=1e-15)
    assert np.isclose(quat_angle(q_d, q), angle)


def test_quat_error_points_from_actual_to_desired_in_base_frame():
    q = quat_from_axis_angle([0, 1, 0], math.pi / 2)
    q_d = quat_mul(quat_from_axis_angle([0, 0, 1], 0.2), q)  # small turn about base z
    assert np.allclose(quat_error(q_d, q), [0, 0, math.sin(0.1)])


@given(angles, st.floats(-math.pi / 2, math.pi / 2), angles)
def test_rpy_definition_and_round_trip(r, p, y):
    R = rpy_to_matrix(r, p, y)
    assert np.allclose(R, Rz(y) @ Ry(p) @ Rx(r))
    assert np.allclose(rpy_to_matrix(*matrix_to_rpy(R)), R, atol=1e-7)
    assert same_rotation(rpy_to_quat(r, p, y), matrix_to_quat(R))


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_rpy_gimbal_lock(pitch):
    R = rpy_to_matrix(0.4, pitch, -1.2)
    roll, p, yaw = matrix_to_rpy(R)
    assert roll == 0.0 and np.isclose(p, pitch)
    assert np.allclose(rpy_to_matrix(roll, p, yaw), R, atol=1e-12)


@given(angles, st.floats(0.0, math.pi), angles)
def test_zyz_definition_and_round_trip(a, b, c):
    R = zyz_to_matrix(a, b, c)
    assert np.allclose(R, Rz(a) @ Ry(b) @ Rz(c))
    a2, b2, c2 = matrix_to_zyz(R)
    assert 0.0 <= b2 <= math.pi
    assert np.allclose(zyz_to_matrix(a2, b2, c2), R, atol=1e-7)
    assert same_rotation(zyz_to_quat(a, b, c), matrix_to_quat(R))


@pytest.mark.parametrize("b", [0.0, math.pi])
def test_zyz_gimbal_lock(b):
    R = zyz_to_matrix(0.7, b, 0.3)
    a2, b2, c2 = matrix_to_zyz(R)
    assert c2 == 0.0 and np.isclose(b2, b)
    assert np.allclose(zyz_to_matrix(a2, b2, c2), R, atol=1e-12)


@given(quats, quats)
def test_slerp_endpoints_and_midpoint(q0, q1):
    assert np.allclose(slerp(q0, q1, 0.0), q0)
    assert same_rotation(slerp(q0, q1, 1.0), q1)
    mid = slerp(q0, q1, 0.5)
    assert np.isclose(np.linalg.norm(mid), 1.0)
    total = quat_angle(q0, q1)
    assert np.isclose(quat_angle(q0, mid), total / 2, atol=1e-7)
    assert np.isclose(quat_angle(mid, q1), total / 2, atol=1e-7)


def test_slerp_takes_shortest_arc():
    q0 = quat_from_axis_angle([0, 0, 1], 0.0)
    q1 = -quat_from_axis_angle([0, 0, 1], 0.5)  # same rotation, far hemisphere
    assert np.isclose(quat_angle(q0, slerp(q0, q1, 0.5)), 0.25)


def test_slerp_nearly_equal_uses_nlerp():
    q0 = quat_from_axis_angle([1, 2, 3], 0.3)
    q1 = quat_mul(quat_from_axis_angle([0, 1, 0], 1e-9), q0)
    out = slerp(q0, q1, 0.5)
    assert np.all(np.isfinite(out)) and np.isclose(np.linalg.norm(out), 1.0)
    assert quat_angle(out, q0) < 1e-8
