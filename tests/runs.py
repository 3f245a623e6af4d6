"""Runs for tests, built the way every front end builds them: a RunSpec through
matrol.session.build_run. The robot model is loaded once per test session."""

from __future__ import annotations

import functools

from matrol.robots.model import RobotModel
from matrol.session import RunSpec, Session, build_run


@functools.cache
def model() -> RobotModel:
    return RobotModel.load()


def session(
    source: str,
    name: str = "test.mrl",
    backend: str = "kinematic",
    *,
    lint: bool = False,
    robot=None,
    **spec,
) -> Session:
    """A built run of `source` (None: the file `name`), not executed. The kinematic
    backend reuses the cached model (the arm at home, or at the spec's `start`: "bench");
    `robot` passes a backend of the test's own. Lint is off by default: these tests look
    at what the runtime does with whatever it gets."""
    if robot is None and backend == "kinematic":
        from matrol.robots import start_posture
        from matrol.robots.kinematic import KinematicBackend

        q0 = start_posture(model(), spec.get("start"), {}, "the kinematic backend")
        robot = KinematicBackend(model(), spec.get("rate", 1000.0), q0=q0)
    run_spec = RunSpec(program=name, source=source, backend=backend, **spec)
    return build_run(run_spec, backend=robot, lint=lint)
