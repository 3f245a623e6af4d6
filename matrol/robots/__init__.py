"""Robot models and backends behind one protocol (matrol.robots.backend.Backend)."""

from __future__ import annotations

BACKENDS = ("kinematic", "mujoco")
DEFAULT_SIMULATOR = "kinematic"
"""What `matrol run` uses without --backend (the MuJoCo backend takes over once it lands)."""


def create_backend(name: str, rate_hz: float = 1000.0, robot: str = "pa10", **options):
    """A backend by name. Heavy imports (pinocchio, mujoco) happen only here."""
    from matrol.robots.model import RobotModel

    if name == "kinematic":
        from matrol.robots.kinematic import KinematicBackend

        if options:
            raise ValueError(f"the kinematic backend takes no options: {sorted(options)}")
        return KinematicBackend(RobotModel.load(robot), rate_hz)
    raise ValueError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS[:1])}")
