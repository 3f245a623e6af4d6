"""Quaternion, matrix and angle-set conversions; slerp; the Eq. 7 orientation error."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from matrol.geometry.rotations import (
    matrix_angle,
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
    rotation_angle,
    rotation_exp,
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


# ---- rotation matrices: angle, log and exp ----------------------------------------------

SMALL_ANGLES = np.logspace(-15, -1, 15)


def _random_rotations(n: int, seed: int = 0) -> list[np.ndarray]:
    """n rotation matrices uniform on SO(3) (normalised Gaussian quaternions)."""
    rng = np.random.default_rng(seed)
    return [quat_to_matrix(q / np.linalg.norm(q)) for q in rng.normal(size=(n, 4))]


def _unit(rng: np.random.Generator) -> np.ndarray:
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def test_small_angles_keep_full_relative_precision():
    """An angle from atan2(sin, cos) is good to a few ulps of itself at any size; acos of
    the trace returned 0 below 1.5e-8 rad and was off by up to 4e-8 rad near 0."""
    rng = np.random.default_rng(1)
    for theta in SMALL_ANGLES:
        u = _unit(rng)
        q = quat_from_axis_angle(u, theta)
        R = quat_to_matrix(q)
        assert abs(rotation_angle(R) - theta) <= 1e-12 * theta
        assert abs(rotation_angle(rotation_exp(theta * u)) - theta) <= 1e-12 * theta
        assert abs(np.linalg.norm(rotation_log(R)) - theta) <= 1e-12 * theta
        assert abs(quat_angle(q, [1.0, 0.0, 0.0, 0.0]) - theta) <= 1e-12 * theta
        # Between two orientations the product rounds each entry to eps of 1, so the
        # bound is absolute: a few ulps of 1 (acos: 4e-8 rad).
        Ra = quat_to_matrix(quat_normalize(rng.normal(size=4)))
        assert abs(matrix_angle(Ra, Ra @ R) - theta) <= 1e-14
        assert abs(matrix_angle(Ra @ R, Ra) - theta) <= 1e-14
    I3 = np.eye(3)
    assert rotation_angle(I3) == 0.0 and matrix_angle(I3, I3) == 0.0
    assert np.array_equal(rotation_log(I3), np.zeros(3))
    assert np.array_equal(rotation_exp(np.zeros(3)), I3)


def test_angles_near_a_half_turn():
    rng = np.random.default_rng(2)
    for d in (1e-3, 1e-6, 1e-9, 0.0):
        u = _unit(rng)
        R = rotation_exp((math.pi - d) * u)
        assert abs(rotation_angle(R) - (math.pi - d)) <= 1e-12
        log = rotation_log(R)
        assert abs(np.linalg.norm(log) - (math.pi - d)) <= 1e-12
        assert np.allclose(rotation_exp(log), R, atol=1e-12)


def test_angle_between_orientations_agrees_everywhere():
    Rs = _random_rotations(200, seed=3)
    for Ra, Rb in zip(Rs[::2], Rs[1::2], strict=True):
        angle = matrix_angle(Ra, Rb)
        assert 0.0 <= angle <= math.pi
        assert abs(angle - rotation_angle(Ra.T @ Rb)) <= 1e-13
        assert abs(angle - rotation_angle(Rb @ Ra.T)) <= 1e-13
        assert abs(angle - quat_angle(matrix_to_quat(Ra), matrix_to_quat(Rb))) <= 1e-13
    assert matrix_angle(Rs[0], Rs[0]) == pytest.approx(0.0, abs=1e-15)


@given(st.tuples(component, component, component).map(np.array))
def test_exp_and_log_are_inverse(w):
    v = 3.0 * w  # |v| up to 5.2 rad: beyond pi, log gives the equivalent short rotation
    R = rotation_exp(v)
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(rotation_exp(rotation_log(R)), R, atol=1e-12)
    if np.linalg.norm(v) < math.pi - 1e-6:
        assert np.allclose(rotation_log(R), v, atol=1e-12)


# The SO(3) helpers that vision/servo.py and vision/detect.py had before geometry.rotations
# became the one module, kept here as the reference the old call sites must still match.


def _old_servo_vee_half(R):
    return 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])


def _old_servo_angle(R):
    c = 0.5 * (float(R[0, 0] + R[1, 1] + R[2, 2]) - 1.0)
    return math.atan2(float(np.linalg.norm(_old_servo_vee_half(R))), c)


def _old_servo_log(R):
    v = _old_servo_vee_half(R)
    sin = float(np.linalg.norm(v))
    angle = _old_servo_angle(R)
    if angle > math.pi - 1e-6:
        M = R + np.eye(3)
        col = M[:, int(np.argmax(np.diag(M)))]
        return angle * col / np.linalg.norm(col)
    if sin < 1e-300:
        return np.zeros(3)
    return (angle / sin) * v


def _old_servo_exp(w):
    angle = float(np.linalg.norm(w))
    if angle < 1e-12:
        return np.eye(3)
    k = w / angle
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _old_detect_angle(Ra, Rb):
    c = 0.5 * (float(np.trace(Ra.T @ Rb)) - 1.0)
    return math.acos(min(1.0, max(-1.0, c)))


def test_old_call_sites_give_the_same_results():
    """servo's rotation_angle/log/exp and detect's rotation_angle(Ra, Rb), replaced by
    rotation_angle, rotation_log, rotation_exp and matrix_angle, within 1e-9 on random
    rotations (the old acos is itself only good to ~1e-8 near 0, which random rotations
    avoid)."""
    rng = np.random.default_rng(4)
    Rs = _random_rotations(1000, seed=5)
    for Ra, Rb in zip(Rs[::2], Rs[1::2], strict=True):
        assert abs(rotation_angle(Ra) - _old_servo_angle(Ra)) <= 1e-9
        assert np.allclose(rotation_log(Ra), _old_servo_log(Ra), rtol=0.0, atol=1e-9)
        assert abs(matrix_angle(Ra, Rb) - _old_detect_angle(Ra, Rb)) <= 1e-9
        w = rng.uniform(-2.0, 2.0, size=3)
        assert np.allclose(rotation_exp(w), _old_servo_exp(w), rtol=0.0, atol=1e-9)
