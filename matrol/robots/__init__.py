"""Robot models and backends behind one protocol (matrol.robots.backend.Backend)."""

from __future__ import annotations

BACKENDS = ("kinematic", "mujoco")
DEFAULT_SIMULATOR = "mujoco"
"""What `matrol run` and `matrol repl` use without --backend."""

MUJOCO_OPTIONS = ("seed", "cubes", "scene", "poses", "min_gap", "max_force", "view", "start")
HOME = "home"
"""The start posture of every backend and scene: pa10.xml's keyframe "home" (q_home)."""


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

    Both backends take `start`, where the arm starts (start_posture): None or "home"
    (the model's home, the same on every backend and scene), a posture the model names
    (model.postures: "bench") or the scene offers (scene.POSTURES: "frame1",
    "observation"), or a MatRoL frame [x y z qw qx qy qz] (a sequence, or its text
    "[0.1 0 1.2 1 0 0 0]").

    mujoco options: scene ("default", "placed", "empty", "word"), seed (int), cubes
    (letters, repeats allowed), poses ({cube key: [x y z qw qx qy qz]}, scene "placed"),
    min_gap (m, scene "word": the least distance between scattered cubes), max_force (N,
    the protective stop), view (open MuJoCo's viewer). Bad values raise ValueError with a
    one-line message, before any physics runs."""
    from matrol.robots.model import RobotModel

    if name == "kinematic":
        from matrol.robots.kinematic import KinematicBackend

        start = options.pop("start", None)
        if options:
            raise ValueError(f"the kinematic backend takes no options: {sorted(options)}")
        from matrol.robots.scene import POSTURES

        model = RobotModel.load(robot)
        # The scenes' postures are the arm's: a program that starts at one runs here too.
        postures = {name: q for offered in POSTURES.values() for name, q in offered.items()}
        q0 = start_posture(model, start, postures, "the kinematic backend")
        return KinematicBackend(model, rate_hz, q0=q0)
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
        model = RobotModel.load(robot)
        q0 = start_posture(model, options.get("start"), scene.postures, f"scene {scene.name!r}")
        return MujocoBackend(
            model,
            scene,
            rate_hz,
            max_force=given("max_force", DEFAULT_MAX_FORCE),
            view=view,
            q0=q0,
        )
    raise ValueError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")


PAIR_OPTIONS = ("seed", "cubes", "scene", "max_force", "view", "start")


def create_mujoco_world(rate_hz: float = 1000.0, robot: str = "pa10", **options):
    """The two-arm MuJoCo cell, scene "pair" (matrol.robots.mujoco_world.MujocoWorld), with
    create_backend's mujoco options that apply to it: seed, cubes (on arm 1's side),
    max_force, view, and start (one posture for both arms, or a list of one per arm;
    default home). ValueError with one line for anything else."""
    unknown = sorted(k for k, v in options.items() if k not in PAIR_OPTIONS and v is not None)
    if unknown:
        raise ValueError(f"scene 'pair' takes no option {', '.join(unknown)}")
    if options.get("scene") not in (None, "pair"):
        raise ValueError(f"create_mujoco_world builds scene 'pair', not {options['scene']!r}")
    if robot != "pa10":
        raise ValueError(f"the MuJoCo scene is built for the PA10, not {robot!r}")
    prefer_offscreen()
    from matrol.robots.model import RobotModel
    from matrol.robots.mujoco_backend import DEFAULT_MAX_FORCE, check_view
    from matrol.robots.mujoco_world import MujocoWorld
    from matrol.robots.scene import build_pair_scene

    view = bool(options.get("view"))
    if view:
        check_view()  # before building anything
    seed = options.get("seed")
    scene = build_pair_scene(seed=0 if seed is None else seed, cubes=options.get("cubes"))
    n = len(scene.prefixes)
    start = options.get("start")
    starts = list(start) if isinstance(start, list | tuple) and len(start) == n and all(
        s is None or isinstance(s, str | list | tuple) for s in start) else [start] * n  # fmt: skip
    model = RobotModel.load(robot)
    q0s = [start_posture(model, s, scene.postures, "scene 'pair'") for s in starts]
    max_force = options.get("max_force")
    return MujocoWorld(scene, rate_hz, max_force=DEFAULT_MAX_FORCE if max_force is None
                       else max_force, view=view, q0s=q0s, robot=robot)  # fmt: skip


def create_world(name: str, n: int, rate_hz: float = 1000.0, robot: str = "pa10", **options):
    """A World (matrol.robots.backend) of `n` arms by backend name, every option applying
    to all arms. One arm: `create_backend`'s, as a world of one (robots.world.single_world).
    kinematic: N ideal arms at robots.world.layout_bases (arms 1 and 2 where scene
    "pair" has them), all starting at `start`. mujoco: the scene's own world of
    several arms (scene "pair", the default for two). ValueError with one line for what
    cannot be built."""
    from matrol.robots.world import KinematicWorld, single_world

    if n == 1:
        return single_world(create_backend(name, rate_hz, robot, **options))
    if name == "kinematic":
        from matrol.robots.model import RobotModel

        start = options.pop("start", None)
        if options:
            raise ValueError(f"the kinematic backend takes no options: {sorted(options)}")
        model = RobotModel.load(robot)
        q0 = start_posture(model, start, {}, "the kinematic backend")
        return KinematicWorld(model, n, rate_hz, q0=q0)
    if name == "mujoco":
        return _mujoco_world(n, rate_hz, robot, **options)
    raise ValueError(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")


def _mujoco_world(n: int, rate_hz: float, robot: str, **options):
    """Several arms in one MuJoCo model: scene "pair" for two (the default for them)."""
    scene = options.get("scene") or "pair"
    if scene != "pair":
        raise ValueError(
            f"{n} programs need a mujoco scene with {n} arms, and scene {scene!r} holds one: "
            "use --scene pair (two arms), or --backend kinematic"
        )
    if n != 2:
        raise ValueError(
            f"{n} programs need {n} arms; the MuJoCo scene 'pair' holds two: run two "
            "programs, or use --backend kinematic (any number of arms)"
        )
    return create_mujoco_world(rate_hz, robot, **{**options, "scene": scene})


def start_posture(model, start, postures: dict, where: str):
    """The joint positions `start` names: None or "home", model.q_home; a name in
    model.postures (pa10.xml's other keyframes: "bench") or in `postures` (a scene's,
    scene.POSTURES), those joints; a MatRoL frame [x y z qw qx qy qz] (a sequence of 7
    numbers, or its text with brackets, commas or a trailing ' as a program writes it),
    the IK's solution from home. ValueError with one line otherwise:
    an unknown name (the message lists what `where` offers), a frame out of reach."""
    import numpy as np

    if start is None:
        return model.q_home.copy()
    frame = None
    postures = {**model.postures, **postures}
    if isinstance(start, str):
        text = start.strip()
        if text.lower() == HOME:
            return model.q_home.copy()
        if text.lower() in postures:
            return np.array(postures[text.lower()], dtype=float)
        if not text or not (text[0] in "[(-+." or text[0].isdigit()):
            offered = ", ".join([HOME, *postures])
            raise ValueError(
                f"no start posture {start!r} on {where}; it offers: {offered}, "
                "or a frame [x y z qw qx qy qz]"
            )
        words = text.strip("[]()'").replace(",", " ").replace(";", " ").split()
        try:
            frame = [float(w) for w in words]
        except ValueError:
            raise ValueError(
                f"start frame {start!r} is not [x y z qw qx qy qz] (7 numbers)"
            ) from None
    else:
        frame = start
    from matrol.geometry.pose import frame_to_pose  # the one crossing, frames to poses

    try:
        pose = frame_to_pose(frame)
    except ValueError as exc:
        raise ValueError(f"start frame {_show(frame)}: {exc}") from None
    # Solved from home and from each named posture: the solution farthest inside the joint
    # limits wins (from home alone, a tool-down frame lands in the tool-up elbow branch).
    results = [model.ik(pose, q0) for q0 in (model.q_home, *model.postures.values())]
    reached = [r.q for r in results if r.ok]
    if not reached:
        closest = min(results, key=lambda r: r.pos_err)
        raise ValueError(
            f"start frame {_show(frame)} is out of reach (the closest pose found is "
            f"{closest.pos_err * 1000:.1f} mm and {np.degrees(closest.ori_err):.1f} deg away)"
        )
    return max(reached, key=lambda q: np.min(np.minimum(q - model.q_min, model.q_max - q)))


def _show(frame) -> str:
    """A start frame as one line: [x y z qw qx qy qz]."""
    try:
        import numpy as np

        return "[" + " ".join(f"{v:g}" for v in np.asarray(frame, dtype=float).ravel()) + "]"
    except (TypeError, ValueError):
        return repr(frame)
