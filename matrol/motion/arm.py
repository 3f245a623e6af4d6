"""One robot as a program drives it: the motion in progress, the settings, one tick.

The paper's Simulink scheme has a trajectory generator feeding the Quaternion Task
Controller, which feeds the PA10's velocity servo. `Arm.tick()` is that chain for
one control period: sample the active trajectory (x_d, xdot_d), run the controller
(Eq. 2-7), and step the backend with the joint velocities. `Arm.compute()` is the chain
without the last step, for a world of several arms that advances once with all their
commands (the scheduler).

Motions start from the measured TCP pose. After a trajectory ends the arm holds its
goal and stays busy until the TCP has settled on it (or a settle timeout passes), so
a MOVE ends where it was sent. `stop()` brakes from the current desired motion along
its direction within the Cartesian limits, then holds: the smooth stop used on
errors and interrupts.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from matrol.geometry.pose import as_pose, pose_to_frame
from matrol.geometry.rotations import matrix_to_quat, quat_angle, quat_to_matrix, rotation_log
from matrol.motion.controller import TaskController
from matrol.motion.follow import JOINT_CHECK_TICKS, Follower
from matrol.motion.timing import TimingLaw, make_timing
from matrol.motion.trajectory import (
    Brake,
    CartesianLimits,
    CartesianLine,
    JointLine,
)
from matrol.robots.backend import Backend, ForceSensing

Array = NDArray[np.float64]

SETTLE_POS_M = 1e-4
SETTLE_ANGLE_RAD = math.radians(0.02)
SETTLE_TIMEOUT_S = 0.5
BLOCKED_POS_M = 5e-3
BLOCKED_ANGLE_RAD = math.radians(2.0)
"""Still this far from its goal after the settle timeout, a motion counts as blocked."""
NULLMOVE_TOL_RAD = 1e-3
NULLMOVE_TIMEOUT_S = 20.0
"""How long a NULLMOVE may take beyond its ramp to converge (a posture may never)."""
NULLMOVE_GAIN = 3.0
"""1/s: a NULLMOVE joint closes its error with this time constant (before speed limits)."""

PATH_SAMPLES = 8
"""Points of a Cartesian MOVE at which the joint speeds it needs are checked."""
SELF_MOTION = True
"""Whether a straight line refused for a joint limit may first move the arm through its
self-motion (the TCP fixed) to a posture it can start from (benchmarks/bench_plan.py)."""
HALF_TURN_OTHER_ARC = True
"""Whether a straight line through a half turn refused one way round may turn the other
(trajectory.CartesianLine's other_way, as short; benchmarks/bench_plan.py)."""
SELF_MOTION_STEP = 0.05
"""rad (joint-space norm) between the postures tried along the self-motion."""
SELF_MOTION_REACH = 4.0
"""rad: the longest self-motion tried each way (the curve is a loop of about 2 pi)."""
SELF_MOTION_MARGIN = 0.02
"""rad: the postures tried stay this far inside the joint limits."""
SELF_MOTION_LINE_MARGIN = 0.05
"""rad: a line planned from a self-motion posture keeps every joint this far inside its
limits at CONFIRM_SAMPLES points (the controller keeps 0.005 rad, and the line's peak
can fall between two points)."""
CONFIRM_SAMPLES = 64
"""Points at which the best self-motion postures' lines are confirmed. The check's
resolved rates, integrated in a few steps, drift along the self-motion otherwise than
the controller's at 1 kHz: confirmed at 16 points, 3 of 54 rescued random lines ended
blocked at a joint limit (bench_plan), at 64 none did."""
SELF_MOTION_GAIN = 20.0
"""1/s: the null-space gain that keeps the arm on the planned self-motion."""
SELF_MOTION_SETTLE_S = 0.2
"""s the self-motion's end is held before the line starts."""
JOINT_SPEED_MARGIN = 0.9
"""A planned move uses at most this fraction of any joint's speed limit."""


class MotionError(Exception):
    """A motion that cannot be done (unreachable target, bad argument)."""


class Arm:
    """The robot a program commands; see the module docstring for the tick."""

    def __init__(self, backend: Backend, controller: TaskController | None = None) -> None:
        self.backend = backend
        self.model = model = backend.model
        # A backend with a force sensor supplies its force-control gain Kf (Eq. 4).
        kf = backend.force_gain if isinstance(backend, ForceSensing) else None
        self.controller = controller or TaskController(model, backend.dt, kf=kf)
        self.limits = CartesianLimits(model.v_max, model.w_max, model.a_max, model.alpha_max,
                                      model.j_max)  # fmt: skip
        n = model.nq
        self.qdd_max: Array = model.qd_max * (model.a_max / model.v_max)
        # Joint jerk for TRAJECTORY JOINT MINJERK: the Cartesian rise time a_max / j_max.
        self.qddd_max: Array = self.qdd_max * (model.j_max / model.a_max)
        self.speed = 0.5
        self.acc = 0.5
        self.interpolation = "cartesian"
        self.timing = "trapezoid"
        self.force_on = False
        self.f_d: Array = np.zeros(6)

        self.x_d: Array = np.zeros(7)
        self.xd_d: Array = np.zeros(6)
        self.q_d: Array = np.zeros(n)
        self.qd_d: Array = np.zeros(n)
        self.qd_cmd: Array = np.zeros(n)
        self._cart = None  # active Cartesian trajectory
        self._follower = Follower()
        self._following = False  # x_d follows the servo's goals (follow)
        self._joint: JointLine | None = None  # active joint trajectory
        self._t0 = 0.0
        self._settle_until = -1.0  # busy settling until this time (or settled earlier)
        self._null_joint: int | None = None
        self._null_target: Array | None = None
        self._null_until = -1.0
        self._null_law: TimingLaw | None = None  # a single joint's ramp to its target
        self._null_from = 0.0
        self._null_delta = 0.0
        self.last_grip: tuple | None = None
        """The last GRIP command: (time, span of its statement or None, opening)."""
        self.failure: str | None = None
        """Why the last motion ended without doing what it was asked (read by the
        interpreter once the motion is over, which reports it at the statement)."""
        self.q_tick: Array = np.zeros(n)
        """Joint positions at the start of the last tick (what x_d was sampled against)."""
        self.qd_tick: Array = np.zeros(n)

        # Limit monitor (the report's "limits").
        self.joint_limit_violations = 0
        self.max_joint_speed_ratio = 0.0
        self._q_lo = (model.q_min - 1e-9).tolist()
        self._q_hi = (model.q_max + 1e-9).tolist()
        self._inv_qd_max = (1.0 / model.qd_max).tolist()
        self.hold_here()

    # --- state ----------------------------------------------------------------------

    @property
    def time(self) -> float:
        return self.backend.time

    def here(self) -> Array:
        """The measured TCP pose [x y z qw qx qy qz]."""
        return self.model.tcp_pose(self.backend.q)

    @property
    def moving(self) -> bool:
        """The arm is on its way somewhere: a motion in progress or following a servo's
        goals (what the scheduler's stall watch counts as a program getting on)."""
        return self._following or self.busy

    @property
    def busy(self) -> bool:
        """A motion, a settle or a null-space move is still in progress."""
        return (
            self._cart is not None
            or self._joint is not None
            or self._settle_until >= 0.0
            or self._null_until >= 0.0
        )

    # --- commands ---------------------------------------------------------------------

    def hold_here(self) -> None:
        self._cart = self._joint = None
        self._following = False
        self._settle_until = -1.0
        self.x_d[:] = self.here()
        self.xd_d[:] = 0.0

    def move(self, goal: Array) -> None:
        """MOVE/APPRO/DEPART: to `goal` by the selected interpolation and timing law."""
        goal = as_pose(goal)
        start = self.here()
        result = self.model.ik(goal, q0=self.backend.q)
        if not result.ok:
            raise MotionError(
                f"target {_fmt_pose(goal)} is out of reach (the closest pose found is "
                f"{result.pos_err * 1000:.1f} mm and {math.degrees(result.ori_err):.1f} deg away)"
                + self._mirror_hint(goal)
            )
        self._settle_until = -1.0
        self._t0 = self.backend.time
        if self.interpolation == "joint":
            self._cart = None
            self._joint = JointLine(self.backend.q, result.q, self.timing, self.speed, self.acc,
                                    self.model.qd_max, self.qdd_max, self.qddd_max)  # fmt: skip
            self.x_d[:] = goal
        else:
            self._joint = None
            line, path, slow = self._plan_line(start, goal)
            if slow > 1.0:  # the joints cannot follow: the same line, slower, stays in time
                line = CartesianLine(start, goal, self.timing, self.speed / slow,
                                     self.acc / slow, self.limits, line.other_way)  # fmt: skip
            self._cart = line if path is None else SelfMotionThenLine(self, path, line)

    def _plan_line(self, start: Array, goal: Array) -> tuple[CartesianLine, Array | None, float]:
        """The straight line from start to goal as the arm can follow it: (line, the
        self-motion path to take first or None, the line's slow-down factor). Tried in
        turn: the line from this posture; for a half turn, its other arc (as short); then
        each of them after a self-motion (the redundancy, TCP fixed) to a posture it can
        start from. MotionError, with the first refusal's reason, if none keeps the
        joints inside their limits."""
        lines = [CartesianLine(start, goal, self.timing, self.speed, self.acc, self.limits)]
        if lines[0].half_turn and HALF_TURN_OTHER_ARC:
            lines.append(CartesianLine(start, goal, self.timing, self.speed, self.acc,
                                       self.limits, other_way=True))  # fmt: skip
        q0 = self.backend.q.copy()
        refusal = None
        for line in lines:
            try:
                return line, None, self._follow_line(line)
            except MotionError as exc:
                refusal = refusal or exc
        for line in lines:
            path, slow = self._redundant_start(line, q0)
            if path is not None:
                return line, path, slow
        raise MotionError(str(refusal) + self._mirror_hint(goal)) from None

    def _mirror_hint(self, goal: Array) -> str:
        """ "" or a sentence naming the mirrored frame (the conjugate quaternion) when the
        robot can reach it and do the line there: the rotation a ROS or Eigen reader meant
        (MatRoL reads [qw qx qy qz] as Matlab's quat2dcm does). Only on a refusal."""
        w = abs(float(goal[3]))
        if w > 1 - 1e-9 or w < 1e-9:  # no turn, or a half turn: its own mirror
            return ""
        mirror = np.array(goal, dtype=float)
        mirror[4:] = -mirror[4:]  # the pose of the frame written [qw -qx -qy -qz]
        if not self.model.ik(mirror, q0=self.backend.q).ok:
            return ""
        if self.interpolation != "joint":
            q0 = self.backend.q.copy()
            line = CartesianLine(self.here(), mirror, self.timing, self.speed, self.acc,
                                 self.limits)  # fmt: skip
            if self._check_line(line, q0)[1] is not None and (
                self._redundant_start(line, q0)[0] is None
            ):
                return ""
        return (
            "; if the quaternion was written as ROS or Eigen write one, the frame meant is "
            f"{_fmt_pose(mirror)}, and that one works (MatRoL reads [qw qx qy qz] as Matlab's "
            "quat2dcm does, the mirror image: their rotation is the conjugate [qw -qx -qy -qz])"
        )

    def _follow_line(self, line: CartesianLine) -> float:
        """How many times too fast for the joint speed limits `line` is at its peak.

        Along the straight line the TCP twist is s_dot tau, tau = [p1 - p0; theta u]. The
        joints are followed along the path by resolved rates (q += Jbar e, the weighted
        minimum-norm motion the controller makes, without its slow null-space term), and at
        each of PATH_SAMPLES points Jbar tau s_dot_peak is compared with qd_max. Above 1: slow down
        by that factor. A line that takes a joint past its limit cannot be followed at all
        (the controller would stop there, far from the goal): MotionError, before moving."""
        slow, outside, _ = self._check_line(line, self.backend.q)
        if outside is not None:
            model = self.model
            j, qj, frac = outside
            raise MotionError(
                f"the straight line to {_fmt_pose(line.goal)} takes joint "
                f"{model.joint_names[j]} past its limit ({math.degrees(qj):.1f} deg needed "
                f"{100 * frac:.0f}% of the way, the limit is "
                f"{math.degrees(model.q_min[j] if qj < 0 else model.q_max[j]):.1f}, and "
                + (
                    "neither way round the half turn nor "
                    if line.half_turn and HALF_TURN_OTHER_ARC
                    else "no "
                )
                + "self-motion of the arm avoids it); TRAJECTORY JOINT gets there, or MOVE "
                "through a frame in between"
            )
        return slow

    def _check_line(
        self, line: CartesianLine, q_start: Array, margin: float = 0.0, samples: int = PATH_SAMPLES
    ) -> tuple[float, tuple[int, float, float] | None, float]:
        """_follow_line's measure from the posture q_start at `samples` points: (how many
        times too fast, None, the least distance of a joint to its limit met, rad), or
        (0, (joint, angle it would need, fraction of the way), 0) for a line that takes a
        joint past its limit less `margin` (rad)."""
        duration = line.duration
        if duration <= 0.0:
            return 0.0, None, math.inf
        timing = line.timing
        peak_sd = max(timing.sample(duration * k / 40)[1] for k in range(41))
        x_d, xd_d, err = np.zeros(7), np.zeros(6), np.zeros(6)
        model = self.model
        q = np.array(q_start, dtype=float)
        worst = 0.0
        lo, hi = model.q_min + margin, model.q_max - margin
        least = math.inf
        for k in range(1, samples + 1):
            t = duration * (k - 0.5) / samples  # mid-interval: s_dot > 0 there
            line.sample(t, x_d, xd_d)
            for _ in range(2):
                p, R = model.fk(q)
                err[:3] = x_d[:3] - p
                err[3:] = rotation_log(quat_to_matrix(x_d[3:]) @ R.T)
                q += self.controller.joint_rates(model.tcp_jacobian(q), err)
            outside = (q < lo) | (q > hi)
            if outside.any():
                j = int(np.argmax(outside))
                return 0.0, (j, float(q[j]), (k - 0.5) / samples), 0.0
            least = min(least, float(np.min(q - model.q_min)), float(np.min(model.q_max - q)))
            tau = xd_d / timing.sample(t)[1]
            rates = self.controller.joint_rates(model.tcp_jacobian(q), tau)
            worst = max(worst, float(np.max(np.abs(rates) / model.qd_max)))
        return worst * peak_sd / JOINT_SPEED_MARGIN, None, least

    def _redundant_start(self, line: CartesianLine, q0: Array) -> tuple[Array | None, float]:
        """The PA10 has one joint more than a pose needs: its postures with the TCP at
        line.start form a curve (the elbow swinging about the shoulder-wrist line). Walk
        it both ways from q0 (self_motion_walk) and return the path to the posture from
        which the line keeps the joints farthest inside their limits (the nearer one when
        two keep them as far, to the centimetre-radian), with that line's slow-down
        factor; (None, 0) if the line leaves a limit from every posture."""
        found = []  # a first pass at every other posture, PATH_SAMPLES points each
        for walk in (self_motion_walk(self.model, self.controller, q0, s) for s in (1.0, -1.0)):
            for k in range(2, len(walk), 2):
                _, outside, least = self._check_line(line, walk[k], SELF_MOTION_LINE_MARGIN)
                if outside is None:
                    found.append(((round(least, 2), -k), walk[: k + 1]))
        found.sort(key=lambda item: item[0], reverse=True)
        for _, path in found[:4]:  # the best confirmed at twice the points
            slow, outside, _ = self._check_line(
                line, path[-1], SELF_MOTION_LINE_MARGIN, CONFIRM_SAMPLES
            )
            if outside is None:
                return np.array(path), slow
        return None, 0.0

    def set_target(self, pose: Array) -> None:
        """Track `pose` from now on (a servo setpoint: no trajectory, no settling)."""
        self._cart = self._joint = None
        self._following = False
        self._settle_until = -1.0
        self.x_d[:] = as_pose(pose)
        self.xd_d[:] = 0.0

    def follow(self, pose: Array, rate: float) -> None:
        """Make `pose` the goal of a smooth online motion (a servo's goal, updated each
        camera frame): x_d moves toward it at `rate` (lambda, 1/s) within SPEED and ACC
        (matrol.motion.follow), starting from the current x_d, xd_d, and slower where the
        joints would need more than JOINT_SPEED_FRACTION of their speed limits (and
        JOINT_ACC_FRACTION of ACC's joint accelerations). No settling: the arm is not busy
        while it follows."""
        f, m = self._follower, self.model
        if not self._following:
            self._cart = self._joint = None
            self._settle_until = -1.0
            f.start(self.backend.time, self.x_d, self.xd_d)
            self._following = True
            self._follow_ticks = 0
            self._follow_twist = np.zeros(6)
        f.set_limits(self.speed * m.v_max, self.speed * m.w_max, self.acc * m.a_max,
                     self.acc * m.alpha_max)  # fmt: skip
        f.set_rate(rate)
        f.set_goal(as_pose(pose))

    def null_move(self, joint: int | None, target: float | Array | None) -> None:
        """NULLMOVE: self-motion of `joint` (0-based) to `target`, or toward a posture, or
        back to the paper's default (joint 1 kept near 0) when target is None."""
        self.hold_current_goal()
        if target is None:
            self.controller.reset_null()
            self._null_until = -1.0
            return
        q = self.backend.q
        self._null_joint = joint
        self._null_target = np.broadcast_to(np.asarray(target, float), (self.model.nq,)).copy()
        if joint is None:
            self.controller.set_null_target(None, target, NULLMOVE_GAIN)
            self._null_law = None
        else:
            # The joint ramps to its target on the selected timing law, within its
            # speed and acceleration limits scaled by SPEED and ACC.
            self._null_from = float(q[joint])
            self._null_delta = float(target) - self._null_from
            self._null_law = make_timing(
                self.timing,
                abs(self._null_delta),
                self.model.qd_max[joint] * self.speed,
                self.qdd_max[joint] * self.acc,
                self.qdd_max[joint] * self.acc * self.model.j_max / self.model.a_max,
            )
            self.controller.set_null_target(joint, self._null_from, NULLMOVE_GAIN, exact=True)
        self._t0 = self.backend.time
        ramp = self._null_law.duration if self._null_law is not None else 0.0
        self._null_until = self._t0 + ramp + NULLMOVE_TIMEOUT_S

    def hold_current_goal(self) -> None:
        """Hold the pose the arm is at (keeps x_d where the last motion put it)."""
        if self._cart is None and self._joint is None:
            return
        self.hold_here()

    def stop(self) -> None:
        """Brake smoothly to rest from the motion in progress, then hold."""
        # Brake time 0 is when x_d and xd_d were true: the last tick sampled them, then
        # stepped the backend by dt. Starting the brake at `time` instead repeated that
        # sample, x_d stalled for a tick and the controller jumped the velocity by about
        # Kp v dt (20-40 rad/s^2 at 1 rad/s, far above the deceleration limits).
        sampled = self.backend.time - self.backend.dt
        if self._joint is not None:
            self.model.update(self.backend.q)
            self.x_d[:] = self.here()
            np.dot(self.model.jacobian, self.backend.qd, out=self.xd_d)
            self._joint = None
            sampled = self.backend.time  # measured now
        self._null_until = -1.0
        self._null_law = None
        self._settle_until = -1.0
        self._cart = Brake(self.x_d, self.xd_d, self.limits.a_max, self.limits.alpha_max)
        self._t0 = sampled

    def set_force(self, on: bool, wrench: Array | None) -> None:
        self.force_on = bool(on)
        self.f_d[:] = 0.0
        if wrench is not None:
            # FORCE gives the wrench the tool should apply ([0 0 -10]: press down with
            # 10 N); the controller's f_d is what the sensor then reads, the environment's
            # reaction on the tool (Backend.wrench): its negative.
            self.f_d[: len(wrench)] = wrench
            np.negative(self.f_d, out=self.f_d)

    def grip(self, opening: float, span=None) -> None:
        """Command the gripper (1 open, 0 closed). The command is kept as `last_grip`,
        (time, span, opening clamped to [0, 1]): the GRIP statement's `span` (a
        matrol.language.ast.Span, or None), for what watches grasps (session/grasps.py)."""
        self.backend.set_gripper(float(opening))
        self.last_grip = (self.time, span, self.backend.gripper)

    # --- the tick -------------------------------------------------------------------

    def tick(self) -> None:
        """One control period for an arm alone: trajectory -> controller -> backend."""
        self.backend.step(self.compute())

    def compute(self) -> Array:
        """This tick's command, trajectory -> controller, left in `qd_cmd` (preallocated,
        returned) without stepping the backend: in a world of several arms every arm's
        command is computed first, then the world advances once (matrol.robots.backend.
        World)."""
        backend = self.backend
        q = backend.q
        now = backend.time
        self.q_tick[:] = q
        self.qd_tick[:] = backend.qd
        if self._joint is not None:
            self._following = False
            t = now - self._t0
            self._joint.sample_joint(t, self.q_d, self.qd_d)
            qd = self.controller.compute_joint(q, self.q_d, self.qd_d)
            # x_d is the joint trajectory's pose tick by tick, not its goal (the log's and
            # the live view's desired pose; the settle after the move holds the last one).
            self.model.update(self.q_d)
            self.x_d[:3] = self.model.tcp_pos
            self.x_d[3:] = matrix_to_quat(self.model.tcp_rot)
            if t >= self._joint.duration:
                self._joint = None
                self._settle_until = now + SETTLE_TIMEOUT_S
        else:
            if self._cart is not None:
                self._following = False
                t = now - self._t0
                self._cart.sample(t, self.x_d, self.xd_d)
                if t >= self._cart.duration:
                    self._cart = None
                    self.xd_d[:] = 0.0
                    self._settle_until = now + SETTLE_TIMEOUT_S
            elif self._following:
                self._follow_ticks += 1
                if self._follow_ticks % JOINT_CHECK_TICKS == 0:
                    # The joint load of the move toward the goal at the speed limits (the
                    # model is at the last tick's q; acceleration scales as speed does).
                    f, twist = self._follower, self._follow_twist
                    if f.toward_goal(twist):
                        rates = self.controller.joint_rates(self.model.jacobian, twist)
                        load = float(np.max(np.abs(rates) / self.model.qd_max))
                        f.joint_load(load, load / self.speed)
                self._follower.sample(now, self.x_d, self.xd_d)
            f_d = self.f_d if self.force_on else None
            qd = self.controller.compute(q, self.x_d, self.xd_d, backend.wrench, f_d)
            if self._settle_until >= 0.0:
                if self._settled():
                    self._settle_until = -1.0
                elif now >= self._settle_until:
                    self._settle_until = -1.0
                    self._check_arrival()
            if self._null_until >= 0.0:
                if self._null_reached(q, qd):
                    self._null_until = -1.0
                elif now >= self._null_until:
                    self._null_until = -1.0
                    if self._null_joint is not None:
                        j = self._null_joint
                        self.failure = (
                            f"NULLMOVE: joint {j + 1} stopped at {q[j]:.3f} rad, short of "
                            f"{self._null_target[j]:.3f} rad (the self-motion is blocked, "
                            "likely by another joint's limit)"
                        )
            if self._null_law is not None:
                self._ramp_null(now - self._t0)
        self._monitor(q, qd)
        self.qd_cmd[:] = qd
        return self.qd_cmd

    def _goal_error(self) -> tuple[float, float]:
        """Position (m) and angle (rad) from the TCP to x_d, at this tick's q."""
        m = self.model  # updated by the controller at this tick's q
        x = self.x_d
        return math.dist(x[:3], m.tcp_pos), quat_angle(x[3:], matrix_to_quat(m.tcp_rot))

    def _settled(self) -> bool:
        dp, angle = self._goal_error()
        return dp < SETTLE_POS_M and angle < SETTLE_ANGLE_RAD

    def _check_arrival(self) -> None:
        """After the settle timeout: a motion left far from its goal without force control
        was blocked (a collision the wrist sensor cannot feel, a limit): an error. Under
        FORCE the arm yields to contact by design, so it is not."""
        if self.force_on:
            return
        dp, angle = self._goal_error()
        if dp > BLOCKED_POS_M or angle > BLOCKED_ANGLE_RAD:
            self.failure = (
                f"the motion stopped {dp * 1000:.0f} mm and {math.degrees(angle):.1f} deg short "
                "of its target: the arm is blocked (a collision, or a joint at its limit)"
            )

    def _ramp_null(self, t: float) -> None:
        """Advance the NULLMOVE joint's target for the next tick."""
        s, sd, _ = self._null_law.sample(t + self.backend.dt)
        ctl, j = self.controller, self._null_joint
        ctl.q_null[j] = self._null_from + s * self._null_delta
        ctl.null_ff = sd * self._null_delta
        if t >= self._null_law.duration:
            self._null_law = None

    def _null_reached(self, q: Array, qd: Array) -> bool:
        if self._null_law is not None:
            return False
        if self._null_joint is not None:
            return abs(q[self._null_joint] - self._null_target[self._null_joint]) < NULLMOVE_TOL_RAD
        # A posture is followed as far as the self-motion allows: done when it stops.
        return self.backend.time - self._t0 > 0.1 and float(np.abs(qd).max()) < NULLMOVE_TOL_RAD

    def _monitor(self, q: Array, qd: Array) -> None:
        # Plain floats: for 7 joints a Python loop is cheaper than five numpy calls.
        peak = self.max_joint_speed_ratio
        violated = False
        for qi, lo, hi, v, inv in zip(
            q.tolist(), self._q_lo, self._q_hi, qd.tolist(), self._inv_qd_max, strict=True
        ):
            ratio = abs(v) * inv
            if ratio > peak:
                peak = ratio
            if qi < lo or qi > hi:
                violated = True
        self.max_joint_speed_ratio = peak
        if violated:
            self.joint_limit_violations += 1


def _fmt_pose(pose: Array) -> str:
    """A pose as the program writes it: the frame [x y z qw qx qy qz]."""
    return "[" + " ".join(f"{v + 0.0:.3f}" for v in pose_to_frame(pose).tolist()) + "]"


def self_motion_walk(model, controller: TaskController, q0: Array, sign: float) -> list[Array]:
    """Postures along the self-motion from q0 (TCP fixed at its pose there), SELF_MOTION_STEP
    apart, one way (`sign`), until a joint limit (less SELF_MOTION_MARGIN), a singularity or
    SELF_MOTION_REACH. Each step goes along the unit null vector of J (kept pointing the
    way the walk goes), then two resolved-rate corrections bring the TCP back."""
    if not SELF_MOTION:
        return [np.array(q0, dtype=float)]
    p0, R0 = model.fk(q0)
    lo, hi = model.q_min + SELF_MOTION_MARGIN, model.q_max - SELF_MOTION_MARGIN
    q = np.array(q0, dtype=float)
    out = [q.copy()]
    err = np.zeros(6)
    previous = None
    for _ in range(int(SELF_MOTION_REACH / SELF_MOTION_STEP)):
        J = model.tcp_jacobian(q)
        _, sv, vt = np.linalg.svd(J)
        if sv[-1] < 1e-3:  # singular: the null space is not one direction here
            break
        n = vt[-1]
        if previous is None:
            n = n * sign
        elif n @ previous < 0.0:
            n = -n
        previous = n
        q = q + SELF_MOTION_STEP * n
        for _ in range(2):
            p, R = model.fk(q)
            err[:3] = p0 - p
            err[3:] = rotation_log(R0 @ R.T)
            q += controller.joint_rates(model.tcp_jacobian(q), err)
        if np.any(q < lo) or np.any(q > hi):
            break
        out.append(q.copy())
    return out


class SelfMotionThenLine:
    """A planned self-motion (TCP held at the line's start while the null space follows
    `path`, postures along the self-motion curve, on the arm's timing law within the
    slowest joint's speed and acceleration times SPEED and ACC, then held
    SELF_MOTION_SETTLE_S), then the straight line itself with no null-space term, as the
    plan check followed it. The controller's null-space law is restored at the end.
    Sampled by Arm.tick as any Cartesian trajectory."""

    def __init__(self, arm: Arm, path: Array, line: CartesianLine) -> None:
        self.start = line.start
        self.goal = line.goal
        self.timing = line.timing
        self.line = line
        self.path = path
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        self._s = np.concatenate(([0.0], np.cumsum(steps)))
        model = arm.model
        self.ramp = make_timing(
            arm.timing,
            float(self._s[-1]),
            float(np.min(model.qd_max)) * arm.speed,
            float(np.min(arm.qdd_max)) * arm.acc,
            float(np.min(arm.qddd_max)) * arm.acc,
        )
        self.t_line = self.ramp.duration + SELF_MOTION_SETTLE_S
        self.duration = self.t_line + line.duration
        ctl = self._ctl = arm.controller
        # The law in force (the default, or a NULLMOVE's), to restore at the end.
        self._saved = (ctl.kn.copy(), ctl.q_null.copy(), ctl._exact_joint, ctl.null_ff)
        self._q = np.zeros(model.nq)
        self._phase = 0

    def sample(self, t: float, x_d: Array, xd_d: Array) -> None:
        ctl = self._ctl
        if t < self.t_line:
            x_d[:] = self.start
            xd_d[:] = 0.0
            s = self.ramp.sample(min(t, self.ramp.duration))[0] * self._s[-1]
            k = min(int(np.searchsorted(self._s, s, side="right")), len(self._s) - 1)
            a, b = self._s[k - 1], self._s[k]
            u = 0.0 if b <= a else (s - a) / (b - a)
            np.multiply(self.path[k - 1], 1.0 - u, out=self._q)
            self._q += u * self.path[k]
            ctl.set_null_target(None, self._q, SELF_MOTION_GAIN)
            return
        if self._phase == 0:  # the line: the plain minimum-norm motion the plan followed
            ctl.set_null_target(0, 0.0, 0.0)
            self._phase = 1
        self.line.sample(t - self.t_line, x_d, xd_d)
        if t >= self.duration and self._phase == 1:
            kn, q_null, exact, ff = self._saved
            ctl.kn[:] = kn
            ctl.q_null[:] = q_null
            ctl._exact_joint = exact
            ctl.null_ff = ff
            self._phase = 2
