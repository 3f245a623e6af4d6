"""`RunReport`: what a run did, typed, and its JSON (`--report`), written in every outcome.

The JSON schema is versioned by `"schema"` (REPORT_SCHEMA) and written down in
docs/cli.md. A report exists for every outcome a run can have: "ok"; "error" with
`error.kind` one of runtime, motion (a motion that could not be done), limit (--max-time),
safety (the protective stop), internal (a bug of matrol's), or lint (the program was
refused before it ran: `error` is the first lint error and `diagnostics` the full list,
as `matrol lint --format json` gives it); and "interrupted" (Ctrl-C, `error` null).

Poses below the language are turned into frames here, where they leave for the
program's world: the final TCP and the objects' ground truth are MatRoL frames, as a
program writes them (pasted back as `FRAME cube_A = ...`, they hold).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from matrol.language.diagnostics import Diagnostic

REPORT_SCHEMA = 1
"""Version of the report's JSON; raised when a field changes meaning or goes away."""


@dataclass(frozen=True)
class RunError:
    """Why a run ended in "error", where: the statement's own file and line."""

    kind: str
    """runtime, motion, limit, safety, internal or lint."""
    code: str
    message: str
    path: str
    line: int
    col: int
    hint: str = ""

    @classmethod
    def from_diagnostic(cls, d: Diagnostic, kind: str) -> RunError:
        s = d.span
        return cls(kind, d.code, d.message, s.path, s.line, s.col, d.hint)


@dataclass
class RunReport:
    """One run's outcome; `to_json()` is the --report file."""

    program: str
    status: str
    """ok, error or interrupted."""
    error: RunError | None = None
    diagnostics: list[dict] = field(default_factory=list)
    """Lint's diagnostics of the program (warnings of a run that went ahead, everything
    for a refused one), each as `matrol lint --format json` writes it."""
    warnings: list[dict] = field(default_factory=list)
    """The run's own warnings at their lines (same form as `diagnostics`)."""
    backend: str = ""
    robot: str | None = None
    seed: int | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    ticks: int = 0
    control_rate_hz: float | None = None
    final: dict | None = None
    """{"q": joint positions, "tcp": the TCP frame, "gripper": last command}."""
    frames: dict[str, list] = field(default_factory=dict)
    globals: dict[str, object] = field(default_factory=dict)
    limits: dict[str, object] = field(default_factory=dict)
    grasps: list[dict] = field(default_factory=list)
    """One entry per GRIP 0, decided once the fingers settled (matrol.session.grasps):
    {t, t_settled, path, line, object (the key held, or None), grip_width_m}; empty where
    the backend cannot feel its gripper."""
    servo: list[dict] | None = None
    """One entry per servo episode (matrol.vision.session), where there is a camera."""
    camera: dict | None = None
    scene: dict | None = None
    objects: dict[str, list] | None = None
    """Ground truth of the cell's objects at the end, as frames (simulators only)."""
    physics: dict | None = None
    link: dict | None = None
    """A robot behind a link: what its packets did (matrol.links.remote)."""
    spec: dict | None = None
    """The RunSpec this run was built from (its JSON form), to run it again."""
    robots: list[dict] = field(default_factory=list)
    """One entry per program, in order (docs/multi.md): {index (1-based), program, base
    (its base in the world, a frame), status (ok, error, stopped, interrupted), error,
    final, frames, globals, servo, grasps, objects (in its own base frame)}, each as the
    run-wide field of that name for that robot alone. A run of one program has one entry,
    the same as the top level."""
    schema: int = REPORT_SCHEMA

    def to_json(self) -> dict:
        data = dataclasses.asdict(self)
        return {"schema": data.pop("schema"), **data}

    def write(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=2))

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def refused(program: str, diagnostics: list[Diagnostic], spec: dict | None) -> RunReport:
    """The report of a program that lint refused: nothing ran."""
    first = next(d for d in diagnostics if d.is_error)
    return RunReport(
        program=program,
        status="error",
        error=RunError.from_diagnostic(first, "lint"),
        diagnostics=[d.as_json() for d in diagnostics],
        backend=(spec or {}).get("backend", ""),
        seed=(spec or {}).get("seed"),
        spec=spec,
    )


def of_run(
    run, diagnostics: list[Diagnostic] = (), spec: dict | None = None, grasps=None
) -> RunReport:
    """The report of a run (matrol.runtime.runner.Run) that has executed; `grasps` is its
    GraspWatch (matrol.session.grasps) where the backend senses its gripper, or one per
    robot (None where that robot's cannot)."""
    from matrol.geometry.pose import pose_to_frame
    from matrol.robots.backend import ObjectPoses

    backend = run.backend
    watches = grasps if isinstance(grasps, list) else [grasps]
    # First: deciding a GRIP 0 still settling at the end may add its warning.
    robots = [
        _robot_entry(robot, watch)
        for robot, watch in zip(run.robots, watches + [None] * len(run.robots), strict=False)
    ]
    first = robots[0]
    arm = run.arm
    report = RunReport(
        program=run.program.path,
        status=run.status,
        error=None if run.error is None else RunError.from_diagnostic(run.error, run.error_kind),
        diagnostics=[d.as_json() for d in diagnostics],
        warnings=[d.as_json() for d in run.warnings],
        backend=backend.name,
        robot=backend.model.name,
        seed=run.options.seed,
        sim_time_s=backend.time,
        wall_time_s=run.wall_time,
        ticks=run.ticks,
        control_rate_hz=1.0 / backend.dt,
        final=first["final"],
        frames=first["frames"],
        globals=first["globals"],
        limits={
            "joint_limit_violations": arm.joint_limit_violations,
            "max_joint_speed_ratio": arm.max_joint_speed_ratio,
        },
        grasps=first["grasps"],
        servo=first["servo"],
        spec=spec,
        robots=robots,
    )
    if run.vision is not None:
        report.camera = run.vision.camera_stats()
    if isinstance(backend, ObjectPoses):
        report.objects = {k: pose_to_frame(p).tolist() for k, p in backend.object_poses().items()}
    # A backend's own entries (its scene, limits and physics); a world's for several arms.
    fields = (run.world if len(run.robots) > 1 else backend).report_fields()
    report.limits.update(fields.get("limits", {}))
    report.scene = fields.get("scene")
    report.physics = fields.get("physics")
    report.link = fields.get("link")
    return report


def _robot_entry(robot, grasps) -> dict:
    """One robot's entry of the report's "robots" (RunReport.robots)."""
    from matrol.geometry.pose import pose_to_frame
    from matrol.robots.backend import ObjectPoses
    from matrol.runtime.values import to_json

    backend, arm, interp, ns = robot.backend, robot.arm, robot.interpreter, robot.namespace
    error = robot.error
    return {
        "index": robot.index,
        "program": robot.program.path,
        "base": ns["robot"].base.tolist(),
        "status": robot.status,
        "error": None
        if error is None
        else dataclasses.asdict(RunError.from_diagnostic(error, robot.error_kind)),
        "final": {
            "q": backend.q.tolist(),
            "tcp": pose_to_frame(arm.here()).tolist(),
            "gripper": backend.gripper,
        },
        "frames": {str(k): v.tolist() for k, v in interp.frames.items()},
        "globals": {n: to_json(ns.get(n)) for n in interp.global_names},
        "servo": None if robot.vision is None else robot.vision.report(),
        "grasps": [] if grasps is None else grasps.entries(),
        "objects": None
        if not isinstance(backend, ObjectPoses)
        else {k: pose_to_frame(p).tolist() for k, p in backend.object_poses().items()},
    }
