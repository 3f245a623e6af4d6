"""The names every program and its `!` escapes see: stdlib builtins, `np`, `robot`.

Matlab-flavoured helpers (sin, norm, zeros, ...; Python's own abs, min, max, sum and
round are left unshadowed, since escapes are Python), frame builders for the three ways
the paper names orientations (quaternion, roll-pitch-yaw, ZYZ Euler), and a
read-only view of the robot. docs/language.md lists them; the vision builtins are bound
into a run's namespace by `matrol.vision.builtins.install`.
"""

from __future__ import annotations

import math

import numpy as np

from matrol.geometry.pose import frame_to_pose, matrix_to_pose, pose_to_frame, pose_to_matrix
from matrol.geometry.rotations import (
    matrix_to_rpy,
    matrix_to_zyz,
    quat_to_matrix,
    rpy_to_quat,
    zyz_to_quat,
)
from matrol.runtime.values import OPERATORS, ProgramAbort, check_size


def _readonly(a: np.ndarray) -> np.ndarray:
    """A read-only snapshot: the backend updates its arrays in place every tick, so a
    view would make `q0 = robot.q` change as the robot moves (MatRoL values are values)."""
    copy = a.copy()
    copy.flags.writeable = False
    return copy


class RobotView:
    """What an escape may read of the robot: `robot.q`, `robot.tcp`, `robot.wrench`, ..."""

    __slots__ = ("_arm", "_index", "_base")

    def __init__(self, arm, index: int = 1, base=None) -> None:
        self._arm = arm
        self._index = index
        self._base = _readonly(np.asarray(WORLD_ORIGIN if base is None else base, float))

    @property
    def index(self) -> int:
        """Which robot of the cell this program drives, 1-based in program order (`matrol
        run A.mrl B.mrl`: A's robot is 1, B's is 2)."""
        return self._index

    @property
    def base(self) -> np.ndarray:
        """The robot's base in the world (the cell's frame) as a frame [x y z qw qx qy
        qz]; the world origin for a robot alone."""
        return pose_to_frame(self._base)

    @property
    def q(self) -> np.ndarray:
        """Joint positions, rad."""
        return _readonly(self._arm.backend.q)

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities, rad/s."""
        return _readonly(self._arm.backend.qd)

    @property
    def tcp(self) -> np.ndarray:
        """Measured TCP frame [x y z qw qx qy qz]."""
        return pose_to_frame(self._arm.here())

    @property
    def target(self) -> np.ndarray:
        """Desired TCP frame the controller tracks now."""
        return pose_to_frame(self._arm.x_d)

    @property
    def wrench(self) -> np.ndarray:
        """Wrist force/torque [fx fy fz tx ty tz], N and Nm, base frame."""
        return _readonly(self._arm.backend.wrench)

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return self._arm.time

    @property
    def gripper(self) -> float:
        return self._arm.backend.gripper

    @property
    def holding(self) -> bool:
        """Whether the fingers hold an object now: both pads touch the same one. Always
        False on a backend that cannot feel it (the kinematic one)."""
        from matrol.robots.backend import GripperSensing

        backend = self._arm.backend
        return isinstance(backend, GripperSensing) and backend.held_object() is not None

    @property
    def grip_width(self) -> float:
        """The distance between the pads, m: measured where the backend senses its
        gripper; else the gap the commanded opening g gives with nothing between the
        fingers, 0.002 + 0.088 g (the MuJoCo gripper's: 90 mm open, 2 mm closed)."""
        from matrol.robots import scene
        from matrol.robots.backend import GripperSensing

        backend = self._arm.backend
        if isinstance(backend, GripperSensing):
            return backend.grip_width()
        return scene.FINGER_OPEN_GAP - (1.0 - backend.gripper) * 2 * scene.FINGER_TRAVEL

    @property
    def name(self) -> str:
        return self._arm.model.name

    def __repr__(self) -> str:
        return f"<robot {self.name} t={self.time:.3f}s>"


WORLD_ORIGIN = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
"""A robot alone stands at the world's origin."""


def frame_converters(index: int, bases) -> dict[str, object]:
    """`from_robot` and `to_robot` for the program of robot `index` (1-based) in a cell
    whose arms stand at `bases` (poses in the world, World.bases)."""
    bases = [WORLD_ORIGIN] if bases is None else bases
    base_matrices = [pose_to_matrix(np.asarray(b, float)) for b in bases]

    def base_of(other) -> np.ndarray:
        """Robot `other`'s base in the world as 4x4 (0: the world itself)."""
        k = int(other) if np.ndim(other) == 0 and float(other) == int(other) else -1
        if not 0 <= k <= len(base_matrices):
            raise ValueError(
                f"robot {other} is not in the cell: its robots are 1 to {len(base_matrices)} "
                "(0 is the world)"
            )
        return np.eye(4) if k == 0 else base_matrices[k - 1]

    def convert(frame, src, dst) -> np.ndarray:
        T = np.linalg.solve(base_of(dst), base_of(src) @ pose_to_matrix(frame_to_pose(frame)))
        return pose_to_frame(matrix_to_pose(T))

    def from_robot(frame, other) -> np.ndarray:
        """A frame given in robot `other`'s base (0: the world), in this robot's base."""
        return convert(frame, other, index)

    def to_robot(frame, other) -> np.ndarray:
        """A frame in this robot's base, in robot `other`'s base (0: the world)."""
        return convert(frame, index, other)

    return {"from_robot": from_robot, "to_robot": to_robot}


def frame_rpy(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> np.ndarray:
    """A frame from a position and roll-pitch-yaw angles (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    return pose_to_frame(np.concatenate(([x, y, z], rpy_to_quat(roll, pitch, yaw))))


def frame_zyz(x: float, y: float, z: float, a: float, b: float, c: float) -> np.ndarray:
    """A frame from a position and ZYZ Euler angles (R = Rz(a) Ry(b) Rz(c))."""
    return pose_to_frame(np.concatenate(([x, y, z], zyz_to_quat(a, b, c))))


def _rotation(frame) -> np.ndarray:
    return quat_to_matrix(frame_to_pose(frame)[3:])


def _rpy(frame) -> np.ndarray:
    return np.array(matrix_to_rpy(_rotation(frame)))


def _zyz(frame) -> np.ndarray:
    return np.array(matrix_to_zyz(_rotation(frame)))


def _frame2T(frame) -> np.ndarray:
    return pose_to_matrix(frame_to_pose(frame))


def _T2frame(T) -> np.ndarray:
    return pose_to_frame(matrix_to_pose(T))


def _error(message, *args) -> None:
    """Matlab's error(msg) or error(fmt, a, b, ...) (printf-style %s %d %g): the program
    ends with that message as its runtime error, at the statement that called it."""
    text = str(message)
    if args:
        try:
            text = text % tuple(a.item() if isinstance(a, np.generic) else a for a in args)
        except (TypeError, ValueError) as exc:
            why = f"error(): the format {text!r} does not fit its arguments ({exc})"
            raise ValueError(why) from None
    raise ProgramAbort(text)


def _filled(value: float, name: str):
    """Matlab's zeros/ones: (n) a vector of n (matrol's reading), (m, n) or ([m n]) an
    m-by-n matrix, a vector when m or n is 1 (MatRoL does not tell rows from columns)."""

    def make(*dims) -> np.ndarray:
        shape = [int(d) for d in np.ravel(np.asarray(dims, dtype=float))]
        if len(shape) == 2 and 1 in shape:
            shape = [shape[0] * shape[1]]
        size = float(np.prod(np.maximum(shape, 0), dtype=float))
        check_size(size, f"{name}({', '.join(map(str, shape))})")
        return np.full(shape, value)

    return make


def _chars(x):
    """A string as Matlab sees it, a row of characters (numpy: a 0-d str scalar)."""
    return list(x) if isinstance(x, str) else x


def _numel(x) -> int:
    return int(np.size(_chars(x)))


def _length(x) -> int:
    x = _chars(x)
    return int(max(np.shape(x), default=1 if np.ndim(x) == 0 else 0))


def _size(x) -> np.ndarray:
    shape = np.shape(_chars(x))
    return np.array(shape if len(shape) >= 2 else (1, shape[0]) if shape else (1, 1))


def _matlab_max(a, b=None):
    """Matlab max: the largest element of one value, or elementwise of two."""
    return _item(np.max(a)) if b is None else _item(np.maximum(a, b))


def _matlab_min(a, b=None):
    return _item(np.min(a)) if b is None else _item(np.minimum(a, b))


def _matlab_round(x):
    """Matlab round: halves away from zero (numpy and Python round them to even)."""
    return _item(np.sign(x) * np.floor(np.abs(x) + 0.5))


def _item(x):
    """A numpy scalar as a Python number (MatRoL scalars are ints and floats)."""
    if isinstance(x, np.generic) or (isinstance(x, np.ndarray) and x.ndim == 0):
        return x.item()
    return x


MATLAB_FUNCTIONS: dict[str, object] = {
    "max": _matlab_max,
    "min": _matlab_min,
    "abs": lambda x: _item(np.abs(x)),
    "sum": lambda x: _item(np.sum(x)),
    "round": _matlab_round,
}
"""Names whose Matlab meaning differs from Python's. A MatRoL expression calling one of
them gets the Matlab function (the compiler writes `__m_fn_max`); a `!` escape, being
Python, keeps Python's."""


BUILTINS: dict[str, object] = {
    "np": np,
    "pi": math.pi,
    "true": True,
    "false": False,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "asin": np.arcsin,
    "acos": np.arccos,
    "atan": np.arctan,
    "atan2": np.arctan2,
    "sqrt": np.sqrt,
    "exp": np.exp,
    "log": np.log,
    "floor": np.floor,
    "ceil": np.ceil,
    "mod": np.mod,
    "sign": np.sign,
    "norm": np.linalg.norm,
    "cross": np.cross,
    "dot": np.dot,
    "zeros": _filled(0.0, "zeros"),
    "ones": _filled(1.0, "ones"),
    "eye": np.eye,
    "numel": _numel,
    "length": _length,
    "size": _size,
    "deg2rad": np.deg2rad,
    "rad2deg": np.rad2deg,
    "frame_rpy": frame_rpy,
    "frame_zyz": frame_zyz,
    "rpy": _rpy,
    "zyz": _zyz,
    "error": _error,
    "frame2T": _frame2T,
    "T2frame": _T2frame,
}


def make_namespace(arm, index: int = 1, bases=None) -> dict:
    """A fresh program namespace: builtins, operators, the robot view, and the frame
    conversions between robots: the program of robot `index` (1-based) in a cell whose
    arms stand at `bases` (World.bases: poses in the world; None: one robot alone)."""
    ns: dict = {"__name__": "__matrol__"}
    ns.update(BUILTINS)
    ns.update(OPERATORS)
    ns.update({f"__m_fn_{name}": fn for name, fn in MATLAB_FUNCTIONS.items()})
    base = None if bases is None else bases[index - 1]
    ns["robot"] = RobotView(arm, index, base)
    ns.update(frame_converters(index, bases))
    return ns
