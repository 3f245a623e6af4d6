r"""Rotations: unit quaternions (scalar first), rotation matrices, RPY and ZYZ angles.

A quaternion is q = [w, x, y, z] = [cos(theta/2), sin(theta/2) u] for a rotation by
theta about the unit axis u. The Hamilton product

    a (x) b = [aw bw - av . bv,  aw bv + bw av + av x bv]

composes rotations like matrices: R(a (x) b) = R(a) R(b). q and -q are the same rotation
(double cover); a canonical quaternion has w >= 0.

Orientation error (Nemec 2010, Eq. 7): with q_e = q_d (x) conj(q) taken with w >= 0,

    e_o = vec(q_e) = sin(theta_e / 2) u_e,

the rotation that takes the actual orientation q to the desired one q_d, expressed in
the base frame. Fixing the hemisphere first makes e_o the same for q and -q.

Angle sets: roll-pitch-yaw R = Rz(yaw) Ry(pitch) Rx(roll) (rotations about the fixed
x, y, z axes in that order); ZYZ Euler R = Rz(a) Ry(b) Rz(c). Both are singular (gimbal
lock) where the first and last rotation axes align: there only their sum (or difference)
is defined, and the last angle is returned as 0.

Slerp along the shortest arc: slerp(q0, q1, s) = q0 (x) (conj(q0) (x) q1)^s with q1
negated when q0 . q1 < 0.

Rotation matrices: the angle theta of R and the angle between two orientations come
from atan2 of (sin theta, cos theta), never from acos of the trace, which loses every angle
below 1.5e-8 rad; rotation_log R = theta u and rotation_exp (Rodrigues) are the matrix
logarithm and exponential as rotation vectors. This module is matrol's one home for SO(3)
maths: motion, vision and the language all call it.

The scalar functions work on plain floats (one `tolist()` per argument): they run per
control tick, where numpy's per-call overhead on 4-vectors dominates.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

# Below this |sin| the first and last angle of an RPY/ZYZ triple are not separable.
# sqrt(machine eps): the general formula loses eps/|sin| there, the locked one |sin|.
_GIMBAL_EPS = 1.5e-8
# Above this cosine of the half angle slerp's sin(theta) in the denominator loses
# precision; normalised linear interpolation is then exact to O(theta^3).
_SLERP_NLERP_DOT = 0.9995


def _floats(v: ArrayLike) -> list[float]:
    """The entries of v as Python floats (fast path for float64 arrays)."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]


def quat_mul(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product a (x) b: the rotation b followed, in the base frame, by a."""
    aw, ax, ay, az = _floats(a)
    bw, bx, by, bz = _floats(b)
    return np.array(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        )
    )


def quat_conj(q: ArrayLike) -> Array:
    """Conjugate [w, -v]: the inverse rotation of a unit quaternion."""
    w, x, y, z = _floats(q)
    return np.array((w, -x, -y, -z))


def quat_normalize(q: ArrayLike) -> Array:
    """q / |q|, sign kept. Raises ValueError for a zero (or non-finite) quaternion."""
    w, x, y, z = _floats(q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"cannot normalise quaternion {[w, x, y, z]}: norm is {n}")
    return np.array((w / n, x / n, y / n, z / n))


def _matrix(w: float, x: float, y: float, z: float) -> Array:
    """R(q) of a nonzero quaternion given as floats (normalised on the way)."""
    s = 2.0 / (w * w + x * x + y * y + z * z)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return np.array(
        (
            (1.0 - yy - zz, xy - wz, xz + wy),
            (xy + wz, 1.0 - xx - zz, yz - wx),
            (xz - wy, yz + wx, 1.0 - xx - yy),
        )
    )


def quat_to_matrix(q: ArrayLike) -> Array:
    """Rotation matrix of a quaternion (normalised first, so any nonzero q is accepted)."""
    w, x, y, z = _floats(q)
    if not w * w + x * x + y * y + z * z > 0.0:
        raise ValueError(f"cannot convert a zero quaternion {[w, x, y, z]} to a matrix")
    return _matrix(w, x, y, z)


def _quat(R: ArrayLike) -> tuple[float, float, float, float]:
    """The unit quaternion (w >= 0) of a rotation matrix as floats, by Shepperd's method.

    The component with the largest magnitude is computed from the diagonal and the other
    three from off-diagonal sums/differences divided by it, so no division by a small
    number happens anywhere (robust at 180 degrees too).
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = _floats(R)
    trace = r00 + r11 + r22
    if trace >= r00 and trace >= r11 and trace >= r22:
        w = 0.5 * math.sqrt(max(1.0 + trace, 0.0))
        f = 0.25 / w
        q = (w, (r21 - r12) * f, (r02 - r20) * f, (r10 - r01) * f)
    elif r00 >= r11 and r00 >= r22:
        x = 0.5 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))
        f = 0.25 / x
        q = ((r21 - r12) * f, x, (r01 + r10) * f, (r02 + r20) * f)
    elif r11 >= r22:
        y = 0.5 * math.sqrt(max(1.0 - r00 + r11 - r22, 0.0))
        f = 0.25 / y
        q = ((r02 - r20) * f, (r01 + r10) * f, y, (r12 + r21) * f)
    else:
        z = 0.5 * math.sqrt(max(1.0 - r00 - r11 + r22, 0.0))
        f = 0.25 / z
        q = ((r10 - r01) * f, (r02 + r20) * f, (r12 + r21) * f, z)
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return w / n, x / n, y / n, z / n


def matrix_to_quat(R: ArrayLike) -> Array:
    """Quaternion (w >= 0, unit) of a rotation matrix, by Shepperd's method (`_quat`)."""
    return np.array(_quat(R))


def _relative(a: ArrayLike, b: ArrayLike) -> tuple[float, float, float, float]:
    """a (x) conj(b) in plain floats: the rotation from b to a, in the base frame."""
    aw, ax, ay, az = _floats(a)
    bw, bx, by, bz = _floats(b)
    return (
        aw * bw + ax * bx + ay * by + az * bz,
        -aw * bx + ax * bw - ay * bz + az * by,
        -aw * by + ax * bz + ay * bw - az * bx,
        -aw * bz - ax * by + ay * bx + az * bw,
    )


def quat_error(q_d: ArrayLike, q: ArrayLike) -> Array:
    """Orientation error of Eq. 7: vec(q_d (x) conj(q)) with w >= 0, base frame, shape (3,)."""
    w, x, y, z = _relative(q_d, q)
    if w < 0.0:
        return np.array((-x, -y, -z))
    return np.array((x, y, z))


def quat_from_axis_angle(axis: ArrayLike, angle: float) -> Array:
    """Quaternion of a rotation by `angle` about `axis` (normalised here).

    A zero axis is accepted only with a zero angle (identity).
    """
    x, y, z = _floats(axis)
    n = math.hypot(x, y, z)
    if n == 0.0:
        if angle == 0.0:
            return np.array((1.0, 0.0, 0.0, 0.0))
        raise ValueError(f"rotation by {angle} rad about a zero axis is undefined")
    s = math.sin(0.5 * angle) / n
    return np.array((math.cos(0.5 * angle), s * x, s * y, s * z))


def quat_to_axis_angle(q: ArrayLike) -> tuple[Array, float]:
    """(unit axis, angle in [0, pi]) of a quaternion; the axis is x for the identity."""
    w, x, y, z = _floats(q)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.hypot(x, y, z)
    if s == 0.0:
        return np.array((1.0, 0.0, 0.0)), 0.0
    # atan2 keeps full precision at both small angles and angles near pi.
    return np.array((x / s, y / s, z / s)), 2.0 * math.atan2(s, w)


def quat_angle(a: ArrayLike, b: ArrayLike) -> float:
    """Rotation angle in [0, pi] between orientations a and b (sign of either ignored)."""
    w, x, y, z = _relative(a, b)
    return 2.0 * math.atan2(math.hypot(x, y, z), abs(w))


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> Array:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        (
            (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr),
        )
    )


def matrix_to_rpy(R: ArrayLike) -> tuple[float, float, float]:
    """(roll, pitch, yaw) with pitch in [-pi/2, pi/2]; roll = 0 at gimbal lock."""
    (r00, r01, _), (r10, r11, _), (r20, r21, r22) = _floats(R)
    cp = math.hypot(r00, r10)
    pitch = math.atan2(-r20, cp)
    if cp < _GIMBAL_EPS:
        # pitch = +-pi/2: R depends on yaw -+ roll only; both signs give yaw this way.
        return 0.0, pitch, math.atan2(-r01, r11)
    return math.atan2(r21, r22), pitch, math.atan2(r10, r00)


def zyz_to_matrix(a: float, b: float, c: float) -> Array:
    """R = Rz(a) Ry(b) Rz(c)."""
    ca, sa = math.cos(a), math.sin(a)
    cb, sb = math.cos(b), math.sin(b)
    cc, sc = math.cos(c), math.sin(c)
    return np.array(
        (
            (ca * cb * cc - sa * sc, -ca * cb * sc - sa * cc, ca * sb),
            (sa * cb * cc + ca * sc, -sa * cb * sc + ca * cc, sa * sb),
            (-sb * cc, sb * sc, cb),
        )
    )


def matrix_to_zyz(R: ArrayLike) -> tuple[float, float, float]:
    """(a, b, c) with b in [0, pi]; c = 0 at gimbal lock (b = 0 or pi)."""
    (r00, _, r02), (r10, r11, r12), (r20, r21, r22) = _floats(R)
    sb = math.hypot(r02, r12)
    b = math.atan2(sb, r22)
    if sb < _GIMBAL_EPS:
        # b = 0: R = Rz(a + c); b = pi: R = Rz(a - c) Ry(pi). With c = 0 read a off.
        if r22 > 0.0:
            return math.atan2(r10, r00), b, 0.0
        return math.atan2(-r10, r11), b, 0.0
    return math.atan2(r12, r02), b, math.atan2(r21, -r20)


def rpy_to_quat(roll: float, pitch: float, yaw: float) -> Array:
    """Quaternion (w >= 0) of Rz(yaw) Ry(pitch) Rx(roll)."""
    return matrix_to_quat(rpy_to_matrix(roll, pitch, yaw))


def zyz_to_quat(a: float, b: float, c: float) -> Array:
    """Quaternion (w >= 0) of Rz(a) Ry(b) Rz(c)."""
    return matrix_to_quat(zyz_to_matrix(a, b, c))


def slerp(q0: ArrayLike, q1: ArrayLike, s: float) -> Array:
    """Spherical linear interpolation, shortest arc; s = 0 gives q0, s = 1 gives +-q1.

    The result is in q0's hemisphere (not canonicalised), so it is continuous in s.
    """
    aw, ax, ay, az = _floats(q0)
    bw, bx, by, bz = _floats(q1)
    d = aw * bw + ax * bx + ay * by + az * bz
    if d < 0.0:
        d, bw, bx, by, bz = -d, -bw, -bx, -by, -bz
    if d > _SLERP_NLERP_DOT:
        k0, k1 = 1.0 - s, s
    else:
        theta = math.acos(d)
        inv = 1.0 / math.sin(theta)
        k0, k1 = math.sin((1.0 - s) * theta) * inv, math.sin(s * theta) * inv
    w, x, y, z = k0 * aw + k1 * bw, k0 * ax + k1 * bx, k0 * ay + k1 * by, k0 * az + k1 * bz
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return np.array((w / n, x / n, y / n, z / n))


def rotation_angle(R: ArrayLike) -> float:
    """Rotation angle in [0, pi] of a rotation matrix,

        theta = atan2(|(R - R^T)^vee| / 2, (trace R - 1) / 2)   (sin theta, cos theta),

    accurate to a few ulps of theta at every angle. acos((trace R - 1) / 2) is not: near
    theta = 0 its argument rounds to 1 - k eps, so it returns 0 below 1.5e-8 rad and loses
    eps / theta relative precision above (near pi it loses the same through sin theta).
    """
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = _floats(R)
    return math.atan2(math.hypot(r21 - r12, r02 - r20, r10 - r01), r00 + r11 + r22 - 1.0)


def matrix_angle(Ra: ArrayLike, Rb: ArrayLike) -> float:
    """Rotation angle in [0, pi] between orientations Ra and Rb: `rotation_angle` of
    Ra^T Rb (the same as of Rb Ra^T), without forming the product.

    With a_k, b_k the k-th rows of Ra and Rb, trace(Ra^T Rb) = sum_k a_k . b_k and
    (Ra^T Rb - Rb^T Ra)^vee = -sum_k a_k x b_k.
    """
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = _floats(Ra)
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = _floats(Rb)
    c = (
        a00 * b00 + a01 * b01 + a02 * b02
        + a10 * b10 + a11 * b11 + a12 * b12
        + a20 * b20 + a21 * b21 + a22 * b22
        - 1.0
    )  # fmt: skip
    x = a01 * b02 - a02 * b01 + a11 * b12 - a12 * b11 + a21 * b22 - a22 * b21
    y = a02 * b00 - a00 * b02 + a12 * b10 - a10 * b12 + a22 * b20 - a20 * b22
    z = a00 * b01 - a01 * b00 + a10 * b11 - a11 * b10 + a20 * b21 - a21 * b20
    return math.atan2(math.hypot(x, y, z), c)


def rotation_log(R: ArrayLike) -> Array:
    """Rotation vector theta u (theta in [0, pi]) of a rotation matrix, shape (3,).

    From the quaternion q = [cos(theta/2), sin(theta/2) u] (w >= 0, Shepperd's method):
    theta = 2 atan2(|v|, w), precise at 0 and at pi; at pi either sign of u is returned.
    """
    w, x, y, z = _quat(R)
    s = math.hypot(x, y, z)
    if s == 0.0:
        return np.zeros(3)
    k = 2.0 * math.atan2(s, w) / s
    return np.array((k * x, k * y, k * z))


def rotation_exp(v: ArrayLike) -> Array:
    """Rotation matrix of the rotation vector v = theta u (Rodrigues' formula, exp [v]x),
    through the quaternion [cos(theta/2), sin(theta/2) / theta v]; v = 0 gives I."""
    x, y, z = _floats(v)
    theta = math.hypot(x, y, z)
    half = 0.5 * theta
    s = math.sin(half) / theta if theta > 0.0 else 0.5
    return _matrix(math.cos(half), s * x, s * y, s * z)
