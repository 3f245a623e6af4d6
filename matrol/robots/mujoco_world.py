r"""Several arms in one MuJoCo world (issue 16): scene "pair", stepped once per tick.

`MujocoWorld` implements matrol.robots.backend.World. Its arms are MujocoBackends built
on the world's one MjData, each finding its joints, actuators, sensors, tool and camera
under its own prefix (scene.PAIR_PREFIXES) and reporting in its own base frame. A tick,
`step(qd_cmds)`: every arm's command into its actuators, then the control period's
physics substeps (the single backend's n = ceil(dt / 1 ms)), after each of which every arm
reads its wrist sensor; then each arm checks its limits (its protective stop) and the
world checks the arms against each other.

Arm contact. A contact in MuJoCo's list between geoms of two different arms (their links,
wrist sensor, palm, camera or fingers), or between one arm and a cube the other arm holds
(both its pads touch it, GripperSensing.held_object), is a collision: both arms stop at
once (their servos hold where they are) and `step` raises ArmContact naming both arms and
the two geoms. A cube the other arm holds may touch this arm's fingers: that is the
handover, where both grippers hold one cube. Contacts of one arm with the cell (the table,
the floor, a cube lying there) keep the single backend's behaviour.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from matrol.robots import scene as sc
from matrol.robots.backend import ArmContact, SafetyStop
from matrol.robots.model import RobotModel
from matrol.robots.mujoco_backend import DEFAULT_MAX_FORCE, MujocoBackend, _Viewer, check_view

Array = NDArray[np.float64]


class MujocoWorld:
    """Implements matrol.robots.backend.World on a scene with several arms (scene "pair")."""

    name = "mujoco"

    def __init__(
        self,
        scene: sc.Scene,
        rate_hz: float = 1000.0,
        *,
        max_force: float = DEFAULT_MAX_FORCE,
        view: bool = False,
        q0s: list[Array] | None = None,
        robot: str = "pa10",
    ) -> None:
        import mujoco

        if len(scene.prefixes) < 2:
            raise ValueError(f"scene {scene.name!r} holds one arm: use MujocoBackend")
        if view:
            check_view()
        self._mj = mujoco
        self.scene = scene
        m = self.mj_model = scene.model
        d = self.mj_data = mujoco.MjData(m)
        self.bases: list[Array] = [np.array(b, dtype=float) for b in scene.bases]
        if q0s is None:
            q0s = [None] * len(scene.prefixes)  # each arm at its model's home
        if len(q0s) != len(scene.prefixes):
            raise ValueError(f"{len(scene.prefixes)} arms need as many start postures")
        self.arms: list[MujocoBackend] = [
            MujocoBackend(
                RobotModel.load(robot),
                scene,
                rate_hz,
                max_force=max_force,
                q0=q,
                prefix=p,
                data=d,
                base=b,
            )  # fmt: skip
            for p, b, q in zip(scene.prefixes, self.bases, q0s, strict=True)
        ]
        self.dt = self.arms[0].dt
        self.substeps = self.arms[0].substeps
        self.time = 0.0
        self._steps = 0
        # Which arm (index) each geom belongs to, -1 for the cell; the fingers' geoms, which
        # may touch a cube the other arm holds; which cube (key) a geom is.
        self._owner = np.full(m.ngeom, -1, dtype=np.int64)
        self._finger = np.zeros(m.ngeom, dtype=bool)
        for i, arm in enumerate(self.arms):
            bodies = arm.arm_bodies + arm.tool_bodies
            self._owner[np.isin(m.geom_bodyid, bodies)] = i
            self._finger[np.isin(m.geom_bodyid, arm.tool_bodies[1:])] = True
        self._geom_cube = self.arms[0].geom_cube
        self._cube_geom = np.zeros(m.ngeom, dtype=bool)
        self._cube_geom[list(self._geom_cube)] = True
        self._armlike = (self._owner >= 0) | self._cube_geom
        self.arm_contacts: list[dict] = []
        """Every arm contact that stopped the arms: time, arms (indices), geoms."""
        self._viewer = _Viewer(m, d) if view else None
        self.reset(q0s)

    def reset(self, q0s: list[Array]) -> None:
        """Every arm at its start posture at rest, the cubes where the scene has them, time 0."""
        mujoco = self._mj
        m, d = self.mj_model, self.mj_data
        mujoco.mj_resetData(m, d)
        self.arms[0].place_cubes()
        for arm, q in zip(self.arms, q0s, strict=True):
            arm.place(np.asarray(arm.model.q_home if q is None else q, dtype=float))
        mujoco.mj_forward(m, d)
        for arm in self.arms:
            arm.settle_sensors()
            arm.time = 0.0
        self.time = 0.0
        self._steps = 0

    def step(self, qd_cmds: list[Array]) -> None:
        """One control period for every arm (module docstring). Raises ArmContact when two
        arms touch, else SafetyStop (with `arm`, its index) when an arm's protective stop
        trips; the other arms have had their period."""
        mujoco = self._mj
        m, d = self.mj_model, self.mj_data
        arms = self.arms
        for arm, qd in zip(arms, qd_cmds, strict=True):
            arm._command(qd)
        for _ in range(self.substeps):
            mujoco.mj_step(m, d)
            for arm in arms:
                arm._sense()
        self._steps += 1
        self.time = now = self._steps * self.dt
        stop: SafetyStop | None = None
        for i, (arm, qd) in enumerate(zip(arms, qd_cmds, strict=True)):
            arm.time = now
            try:
                arm._monitor(qd)
            except SafetyStop as exc:
                exc.arm = i  # type: ignore[attr-defined]
                stop = stop or exc
        if d.ncon:
            self._check_contacts()
        if self._viewer is not None:
            self._viewer.sync(now)
        if stop is not None:
            raise stop

    def _check_contacts(self) -> None:
        """ArmContact (both arms halted) if this period's contacts hold one between two arms,
        or between an arm and a cube another arm holds (module docstring)."""
        d = self.mj_data
        geoms = d.contact.geom
        owner = self._owner
        for g1, g2 in geoms[self._armlike[geoms].all(axis=1)]:
            a, b = int(owner[g1]), int(owner[g2])
            if a >= 0 and b >= 0:
                if a != b:
                    self._collide(a, b, int(g1), int(g2))
                continue
            cube, other = (g1, g2) if a < 0 else (g2, g1)
            j = int(owner[other])
            if j < 0 or self._finger[other]:
                continue  # cube on cube, or fingers on a cube: grasps and the handover
            key = self._geom_cube[int(cube)]
            for i, arm in enumerate(self.arms):
                if i != j and arm.held_object() == key:
                    self._collide(i, j, int(cube), int(other))

    def _collide(self, i: int, j: int, g1: int, g2: int) -> None:
        m = self.mj_model
        for arm in self.arms:
            arm.halt()
        names = [m.geom(g1).name, m.geom(g2).name]
        first, second = sorted((i, j))
        self.arm_contacts.append({"time_s": self.time, "arms": [first + 1, second + 1],
                                  "geoms": names})  # fmt: skip
        raise ArmContact(
            f"arms {first + 1} and {second + 1} touched ({names[0]} on {names[1]}) at "
            f"{self.time:.3f} s: protective stop of both",
            (first, second),
        )

    def close(self) -> None:
        for arm in self.arms:
            arm.close()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    def report_fields(self) -> dict:
        """The run report's entries for the cell: "scene" (with its bases, handover zone and
        drop spot), "limits" with "arm_contacts" (the stops between arms: time, arms,
        geoms) and "arms" (each arm's own limits, as a single backend reports them: wrist
        force peaks, tracking errors, its links' contacts), "objects_world" (every cube's
        pose in the world now) and "physics"."""
        d = self.mj_data
        arm = self.arms[0]
        objects = {k: np.concatenate((d.xpos[b], d.xquat[b])).tolist()
                   for k, b in arm.cube_bodies.items()}  # fmt: skip
        return {
            "scene": self.scene.parameters(),
            "limits": {
                "arm_contacts": self.arm_contacts,
                "arms": [a.report_fields()["limits"] for a in self.arms],
            },
            "objects_world": objects,
            "physics": {
                "timestep_s": float(self.mj_model.opt.timestep),
                "substeps": self.substeps,
            },
        }
