r"""The MuJoCo backend: the PA10 of matrol.robots.scene under physics, one tick at a time.

Servo. The arm's joints are integrating velocity servos (matrol.robots.scene: MuJoCo
intvelocity actuators, tau = kp (r - q) - kv qdot with r' = qdot_cmd, the PA10's own
velocity loop with integral action), within each drive's speed and torque limits:
`step(qd_cmd)` writes the command and advances the physics by the control period, in
n = ceil(dt / 1 ms) equal substeps. The report gives the worst tracking error
max_{t,i} |qdot_i - qdot_cmd,i| seen at the end of a period, with its joint and time.

Wrist force/torque. MuJoCo's force and torque sensors at the ft site (the tool's welded
root body, at the flange) read the force f_p and the torque t_p that the arm's last link
exerts on the tool, in the site frame. Newton-Euler for the tool (mass m, centre of mass
c, inertia I_c about c, all in that frame) with an accelerometer at c, which reads
a_s = a_c - g, and the root body's angular velocity w and acceleration alpha gives the
environment's force and torque on the tool,

    f_env = m a_s + f_fingers - f_p,
    t_env(o) = c x (m a_s) + I_c alpha + w x I_c w + c_f x f_fingers - t_p,

where f_fingers = m_f (qdd_right - qdd_left) y is the fingers' own acceleration along
their slides (acting at their height c_f on the axis). A free tool therefore reads zero,
moving or not (mN even at accelerations no program reaches); a held cube is environment:
its weight shows, as on a real sensor after tool calibration. The torque is moved to the
TCP, t_env(tcp) = t_env(o) - p_tcp x f_env, and both are rotated to the base frame:
`wrench` = [f_env; t_env(tcp)]. After mj_step the sensors, like the contacts, belong to
the state the step started from: the wrench lags the state by one physics step.

Protective stop. When the wrist force, low-passed with STOP_FILTER_TAU, exceeds
`max_force` (default 60 N) the backend zeroes the commanded joint velocities, sets the
servos' references to the measured joints (so that they hold the arm where it is rather
than press on) and raises SafetyStop: the runner reports it at the program line. The
filter makes it a limit on sustained force: a tap on a surface spikes for 1-3 ms (about
90 N at the 2 cm/s of a force-controlled approach).

Force control gain. `force_gain` is the Kf of Eq. 4 that the Arm gives its controller,
xdot = ... + Kf (f - f_d), in (m/s)/N on the force rows and (rad/s)/Nm on the torque
rows. Pressing on a rigid surface, the integrating servos make the contact force grow as
f' = K v with K the arm's stiffness at the TCP (about 6e4 N/m), so the force error decays
at the rate K Kf: 120 1/s with Kf = 2e-3, settled in about 30 ms; the loop turns
oscillatory near Kf = 4e-3 and unstable near 8e-3 (docs/scene.md).

The gripper: `set_gripper(1)` opens, `set_gripper(0)` closes; both fingers are one
force-limited position servo, so closing on a cube squeezes it with GRIP_FORCE a pad.

Several arms in one model (scene "pair", matrol.robots.mujoco_world). Every per-arm part
(joints, actuators, sensors, tool bodies, pads, camera) is found by name under the arm's
prefix in the scene (scene.PAIR_PREFIXES), and the arm's state arrays are views of its own
slices of MjData, so nothing assumes that its joints come first. Such an arm is built on
the world's MjData (`data=`) and never steps the physics itself: the world applies every
arm's command (`_command`), steps once, lets each arm read its sensors (`_sense`) and then
check its limits (`_monitor`). Its wrench, object poses and camera pose are in its own
base frame (`base`, the arm's pose in the world).
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np
from numpy.typing import ArrayLike, NDArray

from matrol.robots import scene as sc
from matrol.robots.backend import SafetyStop
from matrol.robots.model import RobotModel

Array = NDArray[np.float64]

DEFAULT_MAX_FORCE = 60.0
"""N: the protective stop's limit on the wrist force."""

FORCE_GAIN = np.array([2e-3, 2e-3, 2e-3, 0.02, 0.02, 0.02])
"""Kf: (m/s)/N on the force rows, (rad/s)/Nm on the torque rows (docs/scene.md)."""

STOP_FILTER_TAU = 0.01
"""s: the protective stop watches the wrist force through a first-order low-pass filter
of this time constant (16 Hz): it is a limit on sustained force, not on the 1-3 ms
spikes of a tap (a 2 cm/s touch peaks near 90 N for 2 ms)."""

VIEW_FPS = 30.0

BENCH_SCENES = ("placed", "word")
BENCH_HINT = (
    "the arm started at home, the tool up; a program that works tool-down on the bench "
    "starts at the bench posture: say `% matrol run: --start bench` among its first "
    "comments, or run it with --start bench (docs/conventions.md, where the arm starts)"
)
"""The hint of a protective stop in a bench scene when the arm started at home: from
there a tool-down line reaches the bench in the other elbow branch, the forearm low, and
presses on the bench or the cubes (docs/conventions.md, "Why a bench posture")."""


def check_view() -> None:
    """ValueError, in words, unless MuJoCo's viewer can open a window here."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise ValueError(
            "--view needs a display, and there is none here (DISPLAY and WAYLAND_DISPLAY "
            "are unset); run without --view, or under a desktop session or xvfb-run"
        )


class MujocoBackend:
    """Implements matrol.robots.backend.Backend on a scene from matrol.robots.scene."""

    name = "mujoco"

    def __init__(
        self,
        model: RobotModel,
        scene: sc.Scene,
        rate_hz: float = 1000.0,
        *,
        max_force: float = DEFAULT_MAX_FORCE,
        view: bool = False,
        q0: ArrayLike | None = None,
        prefix: str = "",
        data: object | None = None,
        base: ArrayLike | None = None,
    ) -> None:
        """The arm under `prefix` in `scene` (its names: prefix + pa10.xml's). `data`: the
        MjData of a world this arm shares (then the world steps it, and `view` is the
        world's); else the backend makes and steps its own. `base`: the arm's base pose in
        the world [x y z qw qx qy qz] (default: the world's origin)."""
        import mujoco

        if not rate_hz > 0.0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        if not max_force > 0.0:
            raise ValueError(f"the wrist force limit must be positive, got {max_force}")
        if view:
            check_view()
        self._mj = mujoco
        self.model = model
        self.scene = scene
        self.dt = 1.0 / rate_hz
        self.substeps = max(1, math.ceil(self.dt / sc.PHYSICS_DT_MAX - 1e-9))
        m = self.mj_model = scene.model
        m.opt.timestep = self.dt / self.substeps
        self.shared = data is not None
        """Whether this arm is one of a world's (which steps it), not a backend of its own."""
        d = self.mj_data = mujoco.MjData(m) if data is None else data
        self.max_force = float(max_force)
        self.force_gain: Array = FORCE_GAIN.copy()
        self.prefix = prefix
        p = prefix
        self._base_quat = np.array([1.0, 0.0, 0.0, 0.0])  # world <- base
        self._base_pos = np.zeros(3)
        if base is not None:
            b = np.asarray(base, dtype=float)
            self._base_pos[:], self._base_quat[:] = b[:3], b[3:] / np.linalg.norm(b[3:])
        self._turned = not np.allclose(self._base_quat, [1.0, 0.0, 0.0, 0.0])
        self._base_R = np.zeros(9)  # base <- world is its transpose
        mujoco.mju_quat2Mat(self._base_R, self._base_quat)

        n = model.nq
        qadr = _consecutive(m.jnt_qposadr, (m.joint(p + j).id for j in model.joint_names),
                            "joints")  # fmt: skip
        vadr = _consecutive(m.jnt_dofadr, (m.joint(p + j).id for j in model.joint_names),
                            "joints")  # fmt: skip
        act = _consecutive(None, (m.actuator(f"{p}a{i + 1}").id for i in range(n)), "actuators")
        actadr = _consecutive(m.actuator_actadr, range(act, act + n), "servo states")
        # State: views into MjData, so they are current after every mj_step.
        self.q: Array = d.qpos[qadr : qadr + n]
        self.qd: Array = d.qvel[vadr : vadr + n]
        self._ctrl: Array = d.ctrl[act : act + n]
        self._act: Array = d.act[actadr : actadr + n]  # the servos' integrated references
        self._grip = int(m.actuator(p + sc.GRIPPER_ACTUATOR).id)
        self.gripper = 1.0
        self.wrench: Array = np.zeros(6)
        self.time = 0.0
        self._steps = 0

        adr = {s: int(m.sensor_adr[m.sensor(p + s).id]) for s in
               (sc.FORCE_SENSOR, sc.TORQUE_SENSOR, sc.ACCEL_SENSOR)}  # fmt: skip
        sd = d.sensordata
        self._f_p = sd[adr[sc.FORCE_SENSOR] : adr[sc.FORCE_SENSOR] + 3]
        self._t_p = sd[adr[sc.TORQUE_SENSOR] : adr[sc.TORQUE_SENSOR] + 3]
        self._acc = sd[adr[sc.ACCEL_SENSOR] : adr[sc.ACCEL_SENSOR] + 3]
        self._R_ft = d.site_xmat[m.site(p + sc.FT_SITE).id]
        self._tool_mass = scene.tool_mass
        self._tool_com = scene.tool_com.copy()
        self._tcp_in_ft = scene.tcp_in_ft.copy()
        self._f = np.zeros(3)
        self._u3 = np.zeros(3)
        self._w3 = np.zeros(3)
        root = int(m.body(p + sc.WRIST_BODY).id)
        self._cvel_rot = d.cvel[root, :3]  # angular velocity, world frame
        self._cacc_rot = d.cacc[root, :3]  # angular acceleration, world frame
        self._qacc = d.qacc
        self._dof_left, self._dof_right = (
            int(m.jnt_dofadr[m.joint(p + j).id]) for j in sc.FINGER_JOINTS
        )
        self._finger_qadr = [int(m.jnt_qposadr[m.joint(p + j).id]) for j in sc.FINGER_JOINTS]
        finger = int(m.body(p + sc.FINGER_BODIES[0]).id)
        self._finger_mass = float(m.body_mass[finger])
        self._finger_z = float(m.body_ipos[finger][2])
        self._tool_inertia = _tool_inertia(m, root, scene.tool_com).ravel()
        self._raw = np.zeros(6)
        self._f_lp = np.zeros(3)
        self._alpha = 1.0 - math.exp(-m.opt.timestep / STOP_FILTER_TAU)
        self._t = np.zeros(3)
        self._v3 = np.zeros(3)
        self._err = np.zeros(n)

        self.cube_bodies = {c.key: int(m.body(f"cube_{c.key}").id) for c in scene.cubes}
        """{cube key: body id} of the scene's cubes (shared by every arm of a world)."""
        self._cube_qadr = {
            c.key: int(m.jnt_qposadr[m.joint(f"cube_{c.key}").id]) for c in scene.cubes
        }
        # Gripper sensing: the pads' geoms, and which cube (key) each geom belongs to.
        self._pads = tuple(int(m.geom(p + j + "_pad").id) for j in sc.FINGER_JOINTS)
        self.geom_cube = {int(g): k for k, b in self.cube_bodies.items()
                          for g in np.flatnonzero(m.geom_bodyid == b)}  # fmt: skip
        """{geom id: cube key} of every cube's geoms."""
        self._camera = int(m.camera(p + sc.CAMERA).id)
        self._renderer = None
        self._render_option = None

        # Monitors for the report.
        self.peak_force = 0.0
        self.peak_raw_force = 0.0
        self.peak_tracking_error = 0.0
        self._peak_tracking_joint = -1
        self._peak_tracking_time = 0.0
        self.peak_speed_ratio = 0.0
        self.arm_contact_ticks = 0
        self._first_arm_contact: dict | None = None
        # The arm: the bodies of the tree that carries the tool, less the tool itself.
        self.tool_bodies = [root, *(int(m.body(p + b).id) for b in sc.FINGER_BODIES)]
        """The tool's bodies: the wrist sensor body (sensor, palm, camera) and the fingers."""
        tree = m.body_rootid[root]
        arm = sorted(
            b for b in range(m.nbody) if m.body_rootid[b] == tree and b not in self.tool_bodies
        )
        if arm != list(range(arm[0], arm[-1] + 1)):
            raise ValueError("the scene must number the arm's bodies consecutively")
        self.arm_bodies = arm
        """The arm's own bodies (its base and links), the tool's excluded."""
        self._arm_geom = np.isin(m.geom_bodyid, arm)
        # Contact forces on the arm's bodies (MuJoCo fills cfrc_ext with the sensors).
        self._arm_ext = d.cfrc_ext[arm[0] : arm[-1] + 1]
        self._inv_qd_max = 1.0 / model.qd_max
        self._viewer = _Viewer(m, d) if view and not self.shared else None
        self.reset(model.q_home if q0 is None else q0)

    # --- Backend ------------------------------------------------------------------------

    def reset(self, q: ArrayLike) -> None:
        """Put the arm at `q` at rest, time 0, the cubes where the scene has them. An arm of
        a world: only this arm moves (the world resets the whole; MujocoWorld.reset)."""
        mujoco = self._mj
        q = np.asarray(q, dtype=float)
        if q.shape != self.q.shape:
            raise ValueError(f"expected {self.q.shape[0]} joint positions, got shape {q.shape}")
        m, d = self.mj_model, self.mj_data
        if not self.shared:
            mujoco.mj_resetData(m, d)
            self.place_cubes()
        self.place(q)
        self._on_bench_from_home = self.scene.name in BENCH_SCENES and bool(
            np.array_equal(q, self.model.q_home)
        )
        mujoco.mj_forward(m, d)
        self.settle_sensors()
        if not self.shared:
            self.time = 0.0
            self._steps = 0

    def place(self, q: Array) -> None:
        """The arm's joints at `q` and at rest, its servos holding there, the gripper open."""
        d = self.mj_data
        self.q[:] = q
        self.qd[:] = 0.0
        self._act[:] = q  # the servos' references start where the arm is
        self._ctrl[:] = 0.0
        for a in self._finger_qadr:
            d.qpos[a] = 0.0
        self.set_gripper(1.0)

    def place_cubes(self) -> None:
        """Every cube at its pose in the scene (in the world)."""
        d = self.mj_data
        for cube in self.scene.cubes:
            a = self._cube_qadr[cube.key]
            d.qpos[a : a + 7] = cube.pose

    def settle_sensors(self) -> None:
        """After mj_forward: the wrench and the stop's filter start from this reading."""
        self._read_wrench()
        self.wrench[:] = self._raw
        self._f_lp[:] = self._raw[:3]
        self._to_base()

    def step(self, qd_cmd: Array) -> None:
        if self.shared:
            raise RuntimeError(
                "an arm of a MuJoCo world is stepped by its world (MujocoWorld.step), "
                "with every arm's command at once"
            )
        mujoco = self._mj
        m, d = self.mj_model, self.mj_data
        self._ctrl[:] = qd_cmd
        for _ in range(self.substeps):
            mujoco.mj_step(m, d)
            self._sense()
        self._steps += 1
        self.time = self._steps * self.dt
        self._monitor(qd_cmd)

    def _command(self, qd_cmd: Array) -> None:
        """The world's step, before the physics: this arm's commanded joint velocities."""
        self._ctrl[:] = qd_cmd

    def _monitor(self, qd_cmd: Array) -> None:
        """After the period's physics (time advanced): the wrench into the base frame, the
        report's peaks, the arm-contact count, the viewer, and the protective stop, which
        raises SafetyStop."""
        self._to_base()
        w, lp = self.wrench, self._f_lp
        raw = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        if raw > self.peak_raw_force:
            self.peak_raw_force = raw
        force = math.sqrt(lp[0] * lp[0] + lp[1] * lp[1] + lp[2] * lp[2])
        if force > self.peak_force:
            self.peak_force = force
        err = self._err
        np.subtract(self.qd, qd_cmd, out=err)
        np.abs(err, out=err)
        worst = float(err.max())
        if worst > self.peak_tracking_error:
            self.peak_tracking_error = worst
            self._peak_tracking_joint = int(err.argmax())
            self._peak_tracking_time = self.time
        np.abs(self.qd, out=err)
        err *= self._inv_qd_max
        ratio = float(err.max())
        if ratio > self.peak_speed_ratio:
            self.peak_speed_ratio = ratio
        if self._arm_ext.any():
            self._arm_contact()
        if self._viewer is not None:
            self._viewer.sync(self.time)
        if force > self.max_force:
            self.halt()
            stop = SafetyStop(f"wrist force {force:.0f} N passed the {self.max_force:g} N limit")
            if self._on_bench_from_home:  # the trap of a tool-down program left at home
                stop.hint = BENCH_HINT
            raise stop

    def halt(self) -> None:
        """Stop at once: no more commanded motion, and the servos' references moved back to
        where the arm is, so they hold it there instead of pressing on."""
        self._ctrl[:] = 0.0
        self._act[:] = self.q

    def set_gripper(self, opening: float) -> None:
        self.gripper = min(max(float(opening), 0.0), 1.0)
        self.mj_data.ctrl[self._grip] = (1.0 - self.gripper) * 2 * sc.FINGER_TRAVEL

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def report_fields(self) -> dict:
        joint = self._peak_tracking_joint
        return {
            "scene": self.scene.parameters(),
            "limits": {
                "max_wrist_force_n": self.peak_force,
                "max_wrist_force_raw_n": self.peak_raw_force,
                "wrist_force_limit_n": self.max_force,
                "max_velocity_tracking_error_rad_s": self.peak_tracking_error,
                "max_velocity_tracking_error_joint": (
                    self.model.joint_names[joint] if joint >= 0 else None
                ),
                "max_velocity_tracking_error_time_s": self._peak_tracking_time,
                "max_measured_joint_speed_ratio": self.peak_speed_ratio,
                "arm_contact_ticks": self.arm_contact_ticks,
                "first_arm_contact": self._first_arm_contact,
            },
            "physics": {
                "timestep_s": float(self.mj_model.opt.timestep),
                "substeps": self.substeps,
            },  # fmt: skip
        }

    # --- sensing -----------------------------------------------------------------------

    def _read_wrench(self) -> None:
        """_raw <- the environment's wrench on the tool from this substep's sensor values
        (module docstring): [f_env; t_env(tcp)] in the base frame."""
        mujoco = self._mj
        f, t, v, u, raw, R = self._f, self._t, self._v3, self._u3, self._raw, self._R_ft
        np.multiply(self._acc, self._tool_mass, out=f)  # m a_c
        mujoco.mju_cross(t, self._tool_com, f)  # c x m a_c
        # The tool's rotation: I_c alpha + w x I_c w, in the site frame.
        mujoco.mju_mulMatTVec3(u, R, self._cacc_rot)
        mujoco.mju_mulMatVec3(v, self._tool_inertia, u)
        t += v
        mujoco.mju_mulMatTVec3(u, R, self._cvel_rot)
        mujoco.mju_mulMatVec3(v, self._tool_inertia, u)
        mujoco.mju_cross(self._w3, u, v)
        t += self._w3
        # The fingers' own acceleration along their slides (opposite axes, +-y).
        qacc = self._qacc
        fy = self._finger_mass * (qacc[self._dof_right] - qacc[self._dof_left])
        f[1] += fy
        t[0] -= self._finger_z * fy
        f -= self._f_p
        t -= self._t_p
        mujoco.mju_cross(v, self._tcp_in_ft, f)
        t -= v
        mujoco.mju_mulMatVec3(v, R, f)
        raw[:3] = v
        mujoco.mju_mulMatVec3(v, R, t)
        raw[3:] = v

    def _sense(self) -> None:
        """After a substep: wrench <- this substep's reading, and one step of the stop's
        low-pass filter on the force, f_lp += a (f - f_lp)."""
        self._read_wrench()
        w, lp, df = self.wrench, self._f_lp, self._f
        w[:] = self._raw
        np.subtract(w[:3], lp, out=df)
        df *= self._alpha
        lp += df

    def _to_base(self) -> None:
        """The wrench, computed in the world frame, into the arm's base frame (an arm whose
        base is turned: scene "pair"); once a period, after the last substep."""
        if not self._turned:
            return
        w, v, R = self.wrench, self._v3, self._base_R
        self._mj.mju_mulMatTVec3(v, R, w[:3])
        w[:3] = v
        self._mj.mju_mulMatTVec3(v, R, w[3:])
        w[3:] = v

    def _arm_contact(self) -> None:
        """An arm link (not the tool, whose contacts the wrist sensor sees) felt a contact
        force this period: a collision the protective stop cannot feel. Counted, and the
        first one named."""
        self.arm_contact_ticks += 1
        if self._first_arm_contact is not None:
            return
        m, d = self.mj_model, self.mj_data
        for g1, g2 in d.contact.geom:
            if self._arm_geom[g1] or self._arm_geom[g2]:
                self._first_arm_contact = {
                    "time_s": self.time,
                    "geoms": [m.geom(int(g1)).name, m.geom(int(g2)).name],
                }
                return

    def finger_opening(self) -> float:
        """Measured distance between the pads, m."""
        d = self.mj_data
        closure = sum(d.qpos[a] for a in self._finger_qadr)
        return sc.FINGER_OPEN_GAP - float(closure)

    def grip_width(self) -> float:
        """Measured distance between the pads, m (GripperSensing; = finger_opening())."""
        return self.finger_opening()

    def held_object(self) -> str | None:
        """The cube the fingers hold now (GripperSensing): the one that both pads touch
        (a contact of each pad with a geom of that cube, penetration >= 0), else None."""
        d = self.mj_data
        if d.ncon == 0:
            return None
        left, right = self._pads
        cube_of = self.geom_cube
        touched: list[set[str]] = [set(), set()]
        for g1, g2, dist in zip(d.contact.geom1, d.contact.geom2, d.contact.dist, strict=True):
            if dist > 0.0:
                continue
            for pad, other in ((int(g1), int(g2)), (int(g2), int(g1))):
                key = cube_of.get(other)
                if key is not None and pad in (left, right):
                    touched[pad == right].add(key)
        both = touched[0] & touched[1]
        return min(both) if both else None

    def object_poses(self) -> dict[str, Array]:
        """Ground truth: {cube key: [x y z qw qx qy qz]} of every cube now, in the arm's base
        frame."""
        d = self.mj_data
        return {k: self.in_base(d.xpos[b], d.xquat[b]) for k, b in self.cube_bodies.items()}

    def in_base(self, pos: Array, quat: Array) -> Array:
        """A world pose (position, quaternion) as a pose [x y z qw qx qy qz] in the arm's
        base frame."""
        if not self._turned and not self._base_pos.any():
            return np.concatenate((pos, quat))
        mujoco = self._mj
        out = np.empty(7)
        inv = np.empty(4)
        mujoco.mju_negQuat(inv, self._base_quat)
        mujoco.mju_rotVecQuat(out[:3], np.asarray(pos, float) - self._base_pos, inv)
        mujoco.mju_mulQuat(out[3:], inv, np.asarray(quat, float))
        return out

    # --- the wrist camera ----------------------------------------------------------------

    @property
    def camera_size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return sc.CAMERA_WIDTH, sc.CAMERA_HEIGHT

    def camera_matrix(self) -> Array:
        """OpenCV intrinsics K: fx = fy = (H/2) / tan(fovy/2) and the principal point at
        the image centre, ((W-1)/2, (H-1)/2) in OpenCV's pixel coordinates (pixel centres
        at integers; MuJoCo's W/2 is at a pixel edge). No distortion: MuJoCo renders an
        ideal pinhole. Measured: ArUco corners land within 0.2 px of the projection."""
        w, h = self.camera_size
        f = (h / 2) / math.tan(math.radians(sc.CAMERA_FOVY_DEG) / 2)
        return np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])

    def camera_in_tool(self) -> Array:
        """4x4 pose of the OpenCV camera frame (x right, y down, z forward) in the TCP frame."""
        return self.scene.camera_in_tool.copy()

    def camera_pose(self) -> Array:
        """4x4 pose of the OpenCV camera frame in the base frame, now."""
        d = self.mj_data
        T = np.eye(4)
        R_base = self._base_R.reshape(3, 3).T  # base <- world
        T[:3, :3] = R_base @ d.cam_xmat[self._camera].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        T[:3, 3] = R_base @ (d.cam_xpos[self._camera] - self._base_pos)
        return T

    def render_wrist_camera(self, out: NDArray[np.uint8] | None = None) -> NDArray[np.uint8]:
        """The wrist camera's view now, (H, W, 3) RGB uint8. The renderer (EGL offscreen
        where MUJOCO_GL=egl) is created on the first call, so runs without vision never
        pay for it. Sites (the TCP marker) are hidden: they are drawing aids, not objects."""
        mujoco = self._mj
        if self._renderer is None:
            w, h = self.camera_size
            self._renderer = mujoco.Renderer(self.mj_model, h, w)
            self._render_option = mujoco.MjvOption()
            self._render_option.sitegroup[:] = 0
        self._renderer.update_scene(self.mj_data, self._camera, self._render_option)
        return self._renderer.render(out=out)


def _consecutive(adr, ids, what: str) -> int:
    """The first of the addresses `adr[id]` (or the ids themselves, `adr` None) of one arm's
    elements, which must follow each other: the arm's state is a view of one slice."""
    ids = [int(i) for i in ids]
    first = ids if adr is None else [int(adr[i]) for i in ids]
    if first != list(range(first[0], first[0] + len(first))):
        raise ValueError(f"the scene must number each arm's {what} consecutively")
    return first[0]


def _tool_inertia(m, root: int, com: Array) -> Array:
    """Rotational inertia (3x3) of the tool about its centre of mass `com`, in the root
    body's frame (= the ft site frame), fingers open: each body's inertia rotated from
    its principal axes, plus m (|r|^2 I - r r^T) for its offset r from com."""
    import mujoco

    total = np.zeros((3, 3))
    R = np.zeros(9)
    for b in range(m.nbody):
        if b != root and m.body_parentid[b] != root:
            continue
        mujoco.mju_quat2Mat(R, m.body_iquat[b])
        Rb = R.reshape(3, 3)
        if b != root:  # a finger: its frame is the root's, moved along its slide only
            mujoco.mju_quat2Mat(R, m.body_quat[b])
            Rb = R.reshape(3, 3) @ Rb
        r = (m.body_pos[b] if b != root else 0.0) + m.body_ipos[b] - com
        total += Rb @ np.diag(m.body_inertia[b]) @ Rb.T
        total += m.body_mass[b] * (float(r @ r) * np.eye(3) - np.outer(r, r))
    return total


class _Viewer:
    """MuJoCo's passive viewer, synced at VIEW_FPS of simulated time and paced to the
    wall clock, so a run shown on screen moves at real speed."""

    def __init__(self, m, d) -> None:
        import mujoco.viewer

        self._handle = mujoco.viewer.launch_passive(m, d)
        self._period = 1.0 / VIEW_FPS
        self._next = 0.0
        self._start = time.perf_counter()

    def sync(self, sim_time: float) -> None:
        if sim_time < self._next or not self._handle.is_running():
            return
        self._next = sim_time + self._period
        self._handle.sync()
        lag = sim_time - (time.perf_counter() - self._start)
        if lag > 0.0:
            time.sleep(lag)

    def close(self) -> None:
        self._handle.close()
