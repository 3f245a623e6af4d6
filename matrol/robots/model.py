r"""Robot kinematics from one MJCF file: forward kinematics, the TCP Jacobian, IK.

The MJCF (matrol/robots/models/NAME.xml) is the single source of truth: pinocchio builds
the kinematic tree from it here, MuJoCo simulates the same file. Forward kinematics is the
product of the joint transforms down the chain to the site "tcp",

    T_tcp(q) = T_1(q_1) T_2(q_2) ... T_n(q_n) T_{n,tcp} = [[R, p], [0, 1]],

and the TCP Jacobian (pinocchio LOCAL_WORLD_ALIGNED) maps joint rates to the linear
velocity of the TCP point and the angular velocity, both in base coordinates:

    [v; w] = J(q) qdot,   J in R^{6 x n}.

Manipulability (Yoshikawa) is sqrt(det(J J^T)): zero exactly at singular configurations.

Inverse kinematics is damped least squares on the pose error (position difference and
rotation vector log(R_d R^T), both in the base frame),

    dq = J^T (J J^T + lambda^2 I)^{-1} e,   q <- clip(q + dq, q_min + m, q_max - m),

with lambda^2 growing with |e| (Levenberg-Marquardt style) and random restarts.

Robot parameters besides the tree come from the MJCF too: the keyframe "home" (q_home,
where every backend and scene starts), the other keyframes (postures, named starts such
as "bench") and <custom><numeric> entries:

    qd_max     joint speed limits, rad/s, shape (n,)
    v_max      Cartesian speed of the TCP, m/s       (SPEED 1 means this)
    w_max      angular speed of the tool, rad/s      (SPEED 1 means this)
    a_max      Cartesian acceleration, m/s^2         (ACC 1 means this)
    alpha_max  angular acceleration, rad/s^2         (ACC 1 means this)
    j_max      Cartesian jerk, m/s^3, for jerk-limited profiles

SPEED and ACC in a program are fractions of these, which keeps programs portable.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from matrol.resources import model_path

if TYPE_CHECKING:
    import pinocchio

Array = NDArray[np.float64]

TCP_SITE = "tcp"
HOME_KEY = "home"
IK_LIMIT_MARGIN = 0.01
"""rad: IK solutions stay this far inside the joint limits, beyond the controller's own
0.005 rad margin, so that a joint move to one ends where the IK said."""
_NUMERIC_SCALARS = ("v_max", "w_max", "a_max", "alpha_max", "j_max")


@dataclass(frozen=True)
class IKResult:
    q: Array
    """Best joint vector found (within the limits)."""
    ok: bool
    """Whether the pose is reached to the tolerances."""
    pos_err: float
    """|p_d - p| in m at q."""
    ori_err: float
    """Rotation angle between the desired and the reached orientation, rad."""


def _read_numerics(path: Path) -> dict[str, Array]:
    """The <custom><numeric name=... data=...> entries of an MJCF file."""
    root = ET.parse(path).getroot()
    return {
        el.get("name"): np.array([float(x) for x in el.get("data", "").split()])
        for el in root.iterfind("./custom/numeric")
    }


def _keyframe_names(path: Path) -> list[str]:
    """The names of an MJCF file's <keyframe><key> entries."""
    return [el.get("name") for el in ET.parse(path).getroot().iterfind("./keyframe/key")]


class RobotModel:
    """Kinematics of one arm (pinocchio), with a per-tick cache for the controller.

    `update(q)` refreshes `tcp_pos`, `tcp_rot` and `jacobian` in place; the other methods
    work on a second pinocchio Data, so calling them never disturbs that cache.
    """

    def __init__(self, mjcf_path: Path, name: str | None = None) -> None:
        import pinocchio as pin

        self._pin = pin
        self.mjcf_path = Path(mjcf_path)
        self.name = name or self.mjcf_path.stem
        self._model: pinocchio.Model = pin.buildModelFromMJCF(str(self.mjcf_path))
        if not self._model.existFrame(TCP_SITE):
            raise ValueError(f"{self.mjcf_path}: no site named {TCP_SITE!r}")
        self._tcp = self._model.getFrameId(TCP_SITE)
        self.nq: int = self._model.nq
        self.joint_names: list[str] = list(self._model.names)[1:]
        self.q_min: Array = self._model.lowerPositionLimit.copy()
        self.q_max: Array = self._model.upperPositionLimit.copy()
        self._ik_lo = self.q_min + IK_LIMIT_MARGIN
        self._ik_hi = self.q_max - IK_LIMIT_MARGIN

        numerics = _read_numerics(self.mjcf_path)
        missing = [k for k in ("qd_max", *_NUMERIC_SCALARS) if k not in numerics]
        if missing:
            raise ValueError(f"{self.mjcf_path}: missing <custom><numeric> {missing}")
        self.qd_max: Array = numerics["qd_max"]
        if self.qd_max.shape != (self.nq,):
            raise ValueError(f"{self.mjcf_path}: qd_max needs {self.nq} values")
        self.v_max, self.w_max, self.a_max, self.alpha_max, self.j_max = (
            float(numerics[k][0]) for k in _NUMERIC_SCALARS
        )
        if HOME_KEY not in self._model.referenceConfigurations:
            raise ValueError(f"{self.mjcf_path}: no keyframe named {HOME_KEY!r}")
        self.q_home: Array = np.array(self._model.referenceConfigurations[HOME_KEY])
        # pinocchio adds a "qpos0" of its own: the postures are the MJCF's keyframes only.
        keys = {e.key(): np.array(e.data()) for e in self._model.referenceConfigurations}
        self.postures: dict[str, Array] = {
            name: keys[name] for name in _keyframe_names(self.mjcf_path) if name != HOME_KEY
        }
        """The model's named start postures besides home (its other keyframes: "bench")."""

        self._data = self._model.createData()  # the hot-path cache (update)
        self._aux = self._model.createData()  # everything else
        self.jacobian: Array = np.zeros((6, self.nq))
        # Views into pinocchio's own storage of the TCP placement (tcp_rot is column-major):
        # update() refreshes them without a copy (tests/robots/test_model.py checks it).
        placement = self._data.oMf[self._tcp]
        self.tcp_pos: Array = placement.translation
        self.tcp_rot: Array = placement.rotation
        self.update(self.q_home)

    @classmethod
    def load(cls, name: str = "pa10") -> RobotModel:
        """The robot model shipped as matrol/robots/models/NAME.xml."""
        return cls(model_path(name), name)

    # --- hot path -------------------------------------------------------------------

    def update(self, q: Array) -> None:
        """FK and the TCP Jacobian at q (float64 array, shape (n,)), cached in place."""
        # computeFrameJacobian runs forward kinematics and also sets oMf[tcp].
        self.jacobian[:] = self._pin.computeFrameJacobian(
            self._model, self._data, q, self._tcp, self._pin.LOCAL_WORLD_ALIGNED
        )

    # --- convenience (allocates) ---------------------------------------------------

    def _placement(self, q: ArrayLike) -> pinocchio.SE3:
        q = np.asarray(q, dtype=float)
        self._pin.framesForwardKinematics(self._model, self._aux, q)
        return self._aux.oMf[self._tcp]

    def fk(self, q: ArrayLike) -> tuple[Array, Array]:
        """TCP position (3,) and rotation matrix (3, 3) in the base frame."""
        T = self._placement(q)
        return T.translation.copy(), np.array(T.rotation)

    def tcp_pose(self, q: ArrayLike) -> Array:
        """TCP pose [x y z qw qx qy qz], quaternion scalar first with w >= 0."""
        xyzquat = self._pin.SE3ToXYZQUAT(self._placement(q))  # [x y z qx qy qz qw]
        pose = np.concatenate((xyzquat[:3], xyzquat[6:], xyzquat[3:6]))
        if pose[3] < 0.0:
            pose[3:] = -pose[3:]
        return pose

    def tcp_jacobian(self, q: ArrayLike) -> Array:
        """The TCP Jacobian (6, n), rows [v; w] in the base frame, at q."""
        q = np.asarray(q, dtype=float)
        return self._pin.computeFrameJacobian(
            self._model, self._aux, q, self._tcp, self._pin.LOCAL_WORLD_ALIGNED
        )

    def manipulability(self, q: ArrayLike) -> float:
        """Yoshikawa's measure sqrt(det(J J^T)) at q; 0 at a singularity."""
        J = self.tcp_jacobian(q)
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    def random_q(self, rng: np.random.Generator, margin: float = 0.0) -> Array:
        """A uniformly random joint vector, `margin` rad inside the limits."""
        return rng.uniform(self.q_min + margin, self.q_max - margin)

    # --- inverse kinematics ------------------------------------------------------------

    def _pose_error(self, q: Array, p_d: Array, R_d: Array, e: Array) -> None:
        """e <- [p_d - p; log(R_d R^T)] at q (base frame), FK into self._aux."""
        T = self._placement(q)
        e[:3] = p_d - T.translation
        e[3:] = self._pin.log3(R_d @ T.rotation.T)

    def _dls(
        self, q: Array, p_d: Array, R_d: Array, tol_pos: float, tol_rot: float, max_iter: int
    ) -> tuple[Array, float, float]:
        e = np.empty(6)
        eye = np.eye(6)
        for _ in range(max_iter):
            self._pose_error(q, p_d, R_d, e)
            pos_err, ori_err = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if pos_err < tol_pos and ori_err < tol_rot:
                break
            J = self.tcp_jacobian(q)
            # Damping grows with the error: large careful steps far away, Gauss-Newton near.
            lam2 = 1e-6 + 1e-2 * float(e @ e)
            dq = J.T @ np.linalg.solve(J @ J.T + lam2 * eye, e)
            # Keep steps within the linearisation's reach.
            step = float(np.max(np.abs(dq)))
            if step > 0.5:
                dq *= 0.5 / step
            q = np.clip(q + dq, self._ik_lo, self._ik_hi)
        else:
            self._pose_error(q, p_d, R_d, e)
            pos_err, ori_err = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        return q, pos_err, ori_err

    def ik(
        self,
        pose: ArrayLike,
        q0: ArrayLike | None = None,
        *,
        tol_pos: float = 1e-5,
        tol_rot: float = 1e-4,
        max_iter: int = 100,
        restarts: int = 10,
        seed: int = 0,
    ) -> IKResult:
        """Joint vector reaching `pose` [x y z qw qx qy qz] (quaternion normalised here).

        Starts from q0 (default q_home), so a reachable pose gets the solution nearest
        the start; if that fails, up to `restarts` random starts (seeded: deterministic).
        Returns the best attempt, ok=False if none meets the tolerances.
        """
        pose = np.asarray(pose, dtype=float)
        p_d = pose[:3].copy()
        qw, qx, qy, qz = pose[3:] / np.linalg.norm(pose[3:])
        R_d = self._pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()
        start = self.q_home if q0 is None else np.asarray(q0, dtype=float)
        q = np.clip(start, self._ik_lo, self._ik_hi)
        rng = np.random.default_rng(seed)
        best: IKResult | None = None
        for attempt in range(restarts + 1):
            if attempt:
                q = self.random_q(rng)
            q, pos_err, ori_err = self._dls(q, p_d, R_d, tol_pos, tol_rot, max_iter)
            ok = pos_err < tol_pos and ori_err < tol_rot
            result = IKResult(q, ok, pos_err, ori_err)
            if ok:
                return result
            if best is None or pos_err + ori_err < best.pos_err + best.ori_err:
                best = result
        assert best is not None
        return best
