"""Robot models and backends behind one protocol (matrol.robots.backend.Backend)."""

from __future__ import annotations

BACKENDS = ("kinematic", "mujoco")
DEFAULT_SIMULATOR = "mujoco"
"""What `matrol run` and `matrol repl` use without --backend."""

MUJOCO_OPTIONS = ("seed", "cubes", "scene", "poses", "min_gap", "max_force", "view")


def prefer_offscreen() -> None:
    """Without a display, and before MuJoCo is imported, choose EGL for its renderers
    (the wrist camera, --record): MuJoCo's default GLFW needs a display."""
    import os
    import sys

    if "mujoco" in sys.modules or not sys.platform.startswith("linux"):
        return
    env = os.environ
    if not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY") or env.get("MUJOCO_GL")):
        env["MUJOCO_GL"] = "egl"


def create_backend(name: str, rate_hz: float = 1000.0, robot: str = "pa10", **options):
    """A backend by name. Heavy imports (pinocchio, mujoco) happen only here.

    mujoco options: scene ("default", "placed", "empty", "word"), seed (int), cubes
    (letters, repeats allowed), poses ({cube key: [x y z qw qx qy qz]}, scene "placed"),
    min_gap (m, scene "word": the least distance between scattered cubes), max_force (N,
    the protective stop), view (open MuJoCo's viewer). Bad values raise ValueError with a
    one-line message, before any physics runs."""
    from matrol.robots.model import RobotModel

    if name == "kinematic":
        from matrol.robots.kinematic import KinematicBackend

        if options:
            raise ValueError(f"the kinematic backend takes no options: {sorted(options)}")
        return KinematicBackend(RobotModel.load(robot), rate_hz)
    if name == "mujoco":
        unknown = sorted(set(options) - set(MUJOCO_OPTIONS))
        if unknown:
            raise ValueError(f"the mujoco backend has no option {', '.join(unknown)}")
        if robot != "pa10":
            raise ValueError(f"the MuJoCo scene is built for the PA10, not {robot!r}")
        prefer_offscreen()
        from matrol.robots.mujoco_backend import DEFAULT_MAX_FORCE, MujocoBackend, check_view
        from matrol.robots.scene import build_scene

        view = bool(options.get("view"))
        if view:
            check_view()  # before building anything

        def given(key, default):
            value = options.get(key)
            return default if value is None else value

        scene = build_scene(
            given("scene", "default"),
            seed=given("seed", 0),
            cubes=options.get("cubes"),
            poses=options.get("poses"),
            min_gap=options.get("min_gap"),
        )
        return MujocoBackend(
            RobotModel.load(robot),
            scene,
            rate_hz,
            max_force=given("max_force", DEFAULT_MAX_FORCE),
            view=view,
        )
    raise ValueError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")
