r"""Poses ("frames"): 7-vectors [x y z qw qx qy qz] and 4x4 homogeneous matrices.

A pose is the tool's position p and orientation q (unit quaternion, scalar first) in the
robot base frame, i.e. the homogeneous transform

    T = [[R(q), p], [0 0 0 1]].

Composition is matrix product, T_a T_b: p = p_a + R_a p_b, q = q_a (x) q_b; the inverse
is p = -R^T p_a, q = conj(q_a).

MatRoL offsets (docs/conventions.md):

- `F + d`, base coordinates: p' = p + d[:3]; a 6-vector also turns the tool by
  roll-pitch-yaw about axes parallel to the base, about the tool point:
  R' = R_rpy(d[3:]) R.
- `TDEPART d`, tool coordinates: p' = p + R d[:3] (+z toward the object); a 6-vector
  also turns about the tool's own axes: R' = R R_rpy(d[3:]). This is T T_d.

Poses given by the user are normalised but keep their quaternion's sign; poses computed
here (compose, inverse, offsets, from matrices) have w >= 0.

**Frames and poses.** A MatRoL program's frame value writes its orientation as Matlab's
Aerospace Toolbox reads a quaternion: the rotation block of the frame [p q] is
quat2dcm(q) = R(q)^T (quat2dcm([1 0 1 0]) has tool z along -x, the listing's geometry;
docs/conventions.md). So the pose of a 7-vector frame has the conjugate quaternion.
Everything below the language works with poses; `frame_to_pose` and `pose_to_frame` are
the one crossing. A 4x4 matrix means the same thing on both sides.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from matrol.geometry.rotations import (
    matrix_to_quat,
    quat_angle,
    quat_mul,
    quat_normalize,
    quat_to_matrix,
    rpy_to_quat,
)

Array = NDArray[np.float64]

# Largest |R^T R - I| entry (and |det R - 1|) accepted as a rotation: hand-typed
# matrices with 4 significant digits pass, a scaled or sheared one does not.
ROTATION_TOL = 1e-3


def _pose(p: ArrayLike, q: Array) -> Array:
    """Concatenate a position and a quaternion, the quaternion canonicalised to w >= 0."""
    out = np.empty(7)
    out[:3] = p
    out[3:] = -q if q[0] < 0.0 else q
    return out


def pose_to_matrix(pose: ArrayLike) -> Array:
    """4x4 homogeneous transform of a pose (its quaternion normalised)."""
    pose = np.asarray(pose, dtype=float)
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(pose[3:])
    T[:3, 3] = pose[:3]
    return T


def matrix_to_pose(T: ArrayLike, tol: float = ROTATION_TOL) -> Array:
    """Pose of a 4x4 (or 3x4) homogeneous transform.

    Raises ValueError unless the rotation block is orthonormal with det +1 within `tol`
    (and a 4x4's last row is [0 0 0 1]); small deviations are projected away by the
    quaternion's normalisation.
    """
    T = np.asarray(T, dtype=float)
    if T.shape not in ((4, 4), (3, 4)):
        raise ValueError(f"a homogeneous transform is 4x4 or 3x4, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError("homogeneous transform has non-finite entries")
    if T.shape == (4, 4) and np.max(np.abs(T[3] - (0.0, 0.0, 0.0, 1.0))) > tol:
        raise ValueError(f"last row of a homogeneous transform must be [0 0 0 1], got {T[3]}")
    R = T[:3, :3]
    ortho = float(np.max(np.abs(R.T @ R - np.eye(3))))
    det = float(np.linalg.det(R))
    if ortho > tol or abs(det - 1.0) > tol:
        raise ValueError(
            f"not a proper rotation: max |R^T R - I| = {ortho:.3g}, det R = {det:.6g} "
            f"(tolerance {tol:g}); a reflection or a scaled matrix is not an orientation"
        )
    return _pose(T[:3, 3], matrix_to_quat(R))


def _pose_array(value: object) -> Array:
    """`value` as a float64 7-vector or 4x4/3x4 matrix: the one reading of a program's
    pose value. A single row or column is a vector (MatRoL does not tell them apart), so
    a 1x7 or 7x1 array is a 7-vector. Raises ValueError, saying what it got, otherwise."""
    if isinstance(value, (str, bytes)):
        got = "a string"
    else:
        try:
            v = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            got = type(value).__name__
        else:
            if v.ndim == 2 and 1 in v.shape:
                v = v.reshape(-1)
            if v.shape in ((7,), (4, 4), (3, 4)):
                return v
            if v.ndim:
                got = f"shape {v.shape}"
            elif isinstance(value, (numbers.Real, np.ndarray)):
                got = f"the number {v.item():g}"
            else:
                got = type(value).__name__  # None reads as nan
    raise ValueError(f"a pose is [x y z qw qx qy qz] or a 4x4/3x4 matrix, got {got}")


def _normalized(v: Array) -> Array:
    """A copy of the 7-vector v with its quaternion normalised (sign kept)."""
    if not np.all(np.isfinite(v)):
        raise ValueError(f"pose has non-finite entries: {v}")
    out = v.copy()
    out[3:] = quat_normalize(v[3:])
    return out


def as_pose(value: ArrayLike) -> Array:
    """A pose from a 7-vector (quaternion normalised, sign kept), a 4x4 or a 3x4 matrix.

    Always returns a new float64 array. Raises ValueError for any other shape, non-finite
    entries, a zero quaternion or an improper rotation matrix.
    """
    v = _pose_array(value)
    return matrix_to_pose(v) if v.ndim == 2 else _normalized(v)


def pose_compose(a: ArrayLike, b: ArrayLike) -> Array:
    """a then b, expressed like T_a T_b: b's pose read in a's frame."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return _pose(a[:3] + quat_to_matrix(a[3:]) @ b[:3], quat_normalize(quat_mul(a[3:], b[3:])))


def pose_inverse(a: ArrayLike) -> Array:
    """The inverse transform: pose_compose(a, pose_inverse(a)) is the identity."""
    a = np.asarray(a, dtype=float)
    q = quat_normalize(a[3:])
    q[1:] = -q[1:]
    return _pose(-(quat_to_matrix(q) @ a[:3]), q)


def transform_inverse(T: ArrayLike) -> Array:
    """Inverse of a 4x4 rigid transform [[R, p], [0, 1]]: [[R^T, -R^T p], [0, 1]]."""
    T = np.asarray(T, dtype=float)
    R_t = T[:3, :3].T
    out = np.eye(4)
    out[:3, :3] = R_t
    out[:3, 3] = -(R_t @ T[:3, 3])
    return out


def _offset(d: ArrayLike) -> tuple[Array, Array | None]:
    """Split an offset into translation and (for a 6-vector) the rpy quaternion."""
    d = np.asarray(d, dtype=float).ravel()
    if d.shape == (3,):
        return d, None
    if d.shape == (6,):
        return d[:3], rpy_to_quat(float(d[3]), float(d[4]), float(d[5]))
    raise ValueError(f"an offset is [dx dy dz] or [dx dy dz roll pitch yaw], got {d.size} values")


def offset_base(pose: ArrayLike, d: ArrayLike) -> Array:
    """MatRoL `F + d`: translate in base coordinates; rpy about base-parallel axes."""
    pose = np.asarray(pose, dtype=float)
    t, q_rpy = _offset(d)
    q = quat_normalize(pose[3:])
    return _pose(pose[:3] + t, q if q_rpy is None else quat_normalize(quat_mul(q_rpy, q)))


def offset_tool(pose: ArrayLike, d: ArrayLike) -> Array:
    """MatRoL `TDEPART d`: translate by R d (tool coordinates); rpy about tool axes."""
    pose = np.asarray(pose, dtype=float)
    t, q_rpy = _offset(d)
    q = quat_normalize(pose[3:])
    p = pose[:3] + quat_to_matrix(q) @ t
    return _pose(p, q if q_rpy is None else quat_normalize(quat_mul(q, q_rpy)))


def pose_error(a: ArrayLike, b: ArrayLike) -> tuple[float, float]:
    """(position distance in m, rotation angle in rad between the orientations)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return float(np.linalg.norm(a[:3] - b[:3])), quat_angle(
        quat_normalize(a[3:]), quat_normalize(b[3:])
    )


def quat_norm_error(pose: ArrayLike) -> float:
    """| |q| - 1 | of a pose's quaternion as written (lint warns above 0.01)."""
    q = np.asarray(pose, dtype=float)[3:7]
    return abs(math.sqrt(float(q @ q)) - 1.0)


def frame_to_pose(value: object) -> Array:
    """The tool pose a MatRoL frame value stands for: a 7-vector [p q] (or a 1x7 or 7x1
    array) becomes [p conj(q)] (q normalised, its sign kept), a 4x4 or 3x4 matrix is read
    as it is. Every program value in pose position (MOVE and APPRO targets, frame2T,
    `F + d`, lint's reach check, `FRAME cube_X`) comes in here or through `as_frame`.

    Raises ValueError as `as_pose` does, for a string or any other value too."""
    v = _pose_array(value)
    if v.ndim == 2:
        return matrix_to_pose(v)
    pose = _normalized(v)
    pose[4:] = -pose[4:]
    return pose


def pose_to_frame(pose: ArrayLike) -> Array:
    """The MatRoL frame [p conj(q)] of a tool pose [p q], with qw >= 0."""
    pose = np.asarray(pose, dtype=float)
    q = pose[3:].copy()
    q[1:] = -q[1:]
    return _pose(pose[:3], q)


def as_frame(value: object) -> Array:
    """A program value as FRAME stores it, the one conversion of a value to a frame: a
    7-vector (or 1x7, 7x1) normalised (sign kept), a 4x4 or 3x4 matrix converted to
    [x y z qw qx qy qz]. Raises ValueError as `frame_to_pose` does."""
    v = _pose_array(value)
    return pose_to_frame(matrix_to_pose(v)) if v.ndim == 2 else _normalized(v)


def offset_frame(frame: ArrayLike, d: ArrayLike) -> Array:
    """MatRoL `F + d` on a frame value: `offset_base` on its pose, a frame again."""
    return pose_to_frame(offset_base(frame_to_pose(frame), d))
