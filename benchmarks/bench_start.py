"""Where the arm starts: the home posture, measured against what has to run from it.

Issue 11: one start posture for every backend and scene, from which the tutorial's
programs (docs/tutorial.md: the tool pointing along +x, its first.mrl, loop.mrl and the
REPL session) and the listing's `move 1` (FRAME 1 = [0 0 1.1 0.707 0 0.707 0], tool along
-x) run by straight lines, clear of every scene's furniture.

1. Candidates (kinematic backend). Each candidate is a TCP frame in the arm's vertical
   x-z plane (S1 = S3 = E2 = W2 = 0, elbow toward +x: the branch of the default scene's
   READY_Q, the listing's FRAME 1 posture), tool z tilted from straight up by `pitch` deg
   toward +x. For each: the programs' outcome, the least joint-limit margin met on the
   way (deg), and whether `move 1` arrives in READY_Q's branch (the one the listing's put
   needs, docs/scene.md).
2. The chosen candidate (CHOSEN, tool up: pa10.xml's keyframe "home", where every
   backend and scene starts; "shipped_home_q_deg" is that keyframe, "home_q_deg" the
   candidate's IK, and the two agree to 0.01 deg):
   under MuJoCo the least distance from the arm and its tool to anything
   else (tables, shelf, bench, cubes) at the start of every scene, and the same programs
   in scene "default" and "empty" with the report's arm contacts; on the kinematic
   backend the programs again, and a tool-down pick over the bench (`MOVE [0.5 0 0.35 0
   0 1 0]`), which the tool-up home's elbow branch cannot start by a straight line.

Usage: python benchmarks/bench_start.py
Last line: {"home_q_deg", "home_frame", "shipped_home_q_deg", "candidates",
"candidates_ok", "kinematic", "mujoco", "start_clearance_mm", "arm_contact_ticks"}.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from matrol.geometry.pose import frame_to_pose, pose_to_frame
from matrol.language.lint import lint
from matrol.language.parser import parse
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.robots.scene import READY_Q
from matrol.runtime.runner import Run, RunOptions

ROOT = Path(__file__).resolve().parent.parent
LISTING_MOVE_1 = "FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]'\nmove 1\n"
CANDIDATES = [
    (x, z, pitch)
    for x in (0.0, 0.1, 0.2)
    for z in (1.0, 1.1, 1.2, 1.3)
    for pitch in (-30.0, 0.0, 30.0)
]
CHOSEN = (0.1, 1.2, 0.0)
PLANAR_SEED = np.array([0.0, 0.8, 0.0, -1.4, 0.0, 0.5, 0.0])
"""IK seed in the elbow-toward-+x branch (S2 > 0, E1 < 0)."""


def tutorial_programs() -> dict[str, str]:
    """docs/tutorial.md's programs that move the arm without a camera from home: its
    ```matrol blocks (left out: the listing's excerpt, with `...`; the mistakes it shows,
    which lint with an error; the bench programs that ask for another start on their
    `% matrol run:` line) and the REPL session's inputs."""
    text = (ROOT / "docs" / "tutorial.md").read_text()
    out = {}
    for k, block in enumerate(re.findall(r"```matrol\n(.*?)```", text, re.S)):
        if "..." in block or "atks" in block or re.search(r"^% matrol run:.*--start", block, re.M):
            continue
        if any(d.severity.value == "error" for d in lint(parse(block, f"tutorial_{k}.mrl"))):
            continue
        out[f"tutorial_{k}"] = block
    repl = re.findall(r"^matrol> (?!:)(.*)$", text, re.M)
    if repl:
        out["tutorial_repl"] = "\n".join(repl) + "\n"
    out["listing_move_1"] = LISTING_MOVE_1
    return out


def candidate_frame(x: float, z: float, pitch_deg: float) -> list[float]:
    """Tool z tilted from up toward +x by pitch: the rotation block Ry(pitch), written as
    a MatRoL frame (quat2dcm reading: q = conj of the Hamilton quaternion)."""
    h = math.radians(pitch_deg) / 2
    return [x, 0.0, z, math.cos(h), 0.0, -math.sin(h), 0.0]


def run_kinematic(model: RobotModel, q0, source: str, name: str):
    """Status, least joint-limit margin (deg) over the run, final joints."""
    backend = KinematicBackend(model, q0=q0)
    run = Run(parse(source, f"{name}.mrl"), backend, RunOptions(max_time=30.0))
    margin = [math.inf]
    arm_tick = run.arm.tick

    def tick():
        arm_tick()
        q = backend.q
        margin[0] = min(margin[0], float(np.min(np.minimum(q - model.q_min, model.q_max - q))))

    run.arm.tick = tick
    with contextlib.redirect_stdout(io.StringIO()):  # the programs' own prints
        status = run.execute()
    message = run.error.message if run.error is not None else ""
    return status, message, math.degrees(margin[0]), backend.q.copy()


def candidates(model: RobotModel, programs: dict[str, str]) -> list[dict]:
    rows = []
    for x, z, pitch in CANDIDATES:
        frame = candidate_frame(x, z, pitch)
        ik = model.ik(frame_to_pose(frame), q0=PLANAR_SEED)
        row = {"frame": [round(v, 4) for v in frame], "ik": bool(ik.ok)}
        if ik.ok:
            q0 = ik.q
            row["q_deg"] = [round(math.degrees(v), 1) for v in q0]
            failed, margin = [], math.inf
            for name, source in programs.items():
                status, message, m, q = run_kinematic(model, q0, source, name)
                margin = min(margin, m)
                if status != "ok":
                    failed.append(f"{name}: {message[:90]}")
                if name == "listing_move_1" and status == "ok":
                    row["frame1_branch"] = bool(np.abs(q - np.array(READY_Q)).max() < 0.05)
            row["failed"] = failed
            row["min_limit_margin_deg"] = round(margin, 1)
            row["ok"] = not failed and row.get("frame1_branch", False)
        else:
            row["ok"] = False
        rows.append(row)
    return rows


def start_clearance(scene: str, q, **options) -> tuple[float, str]:
    """Least distance (mm) from the arm and its tool to anything else at the start."""
    import mujoco

    from matrol.robots import create_backend

    backend = create_backend("mujoco", scene=scene, **options)
    backend.reset(q)
    m, d = backend.mj_model, backend.mj_data
    root = int(m.body("link1").id)
    arm_tree = m.body_rootid[root]
    floor = int(m.geom("floor").id)
    base = int(m.geom("base").id)
    arm = [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == arm_tree and g != base]
    rest = [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] != arm_tree and g != floor]
    best, pair = math.inf, ""
    fromto = np.zeros(6)
    for a in arm:
        for b in rest:
            dist = mujoco.mj_geomDistance(m, d, a, b, 10.0, fromto)
            if dist < best:
                best, pair = dist, f"{m.geom(a).name}-{m.geom(b).name}"
    backend.close()
    return 1000 * best, pair


def run_mujoco(source: str, name: str, scene: str, q) -> tuple[str, int]:
    from matrol.robots import create_backend
    from matrol.session.report import of_run

    backend = create_backend("mujoco", scene=scene)
    backend.reset(q)
    run = Run(parse(source, f"{name}.mrl"), backend, RunOptions(max_time=30.0))
    with contextlib.redirect_stdout(io.StringIO()):
        status = run.execute()
    limits = of_run(run).to_json().get("limits", {})
    backend.close()
    return status, int(limits.get("arm_contact_ticks", -1))


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    model = RobotModel.load()
    programs = tutorial_programs()
    rows = candidates(model, programs)
    for row in rows:
        print(json.dumps(row))
    chosen = candidate_frame(*CHOSEN)
    q_home = model.ik(frame_to_pose(chosen), q0=PLANAR_SEED).q
    home_frame = pose_to_frame(model.tcp_pose(q_home))
    print("chosen", chosen, "q deg", np.round(np.degrees(q_home), 2))

    kinematic = {}
    checks = {**programs, "bench_pick_tool_down": "MOVE [0.5 0 0.35 0 0 1 0]\n"}
    for name, source in checks.items():
        status, message, margin, _ = run_kinematic(model, q_home, source, name)
        kinematic[name] = status if status == "ok" else f"{status}: {message[:80]}"
    clearance = {}
    for scene, options in (
        ("default", {}),
        ("empty", {}),
        ("placed", {"poses": {"A": [0.5, -0.2, 0.325, 1, 0, 0, 0]}}),
        ("word", {}),
    ):
        dist, pair = start_clearance(scene, q_home, **options)
        clearance[scene] = round(dist, 1) if math.isfinite(dist) else None
        print(f"start clearance, scene {scene}: {dist:.1f} mm ({pair})")
    mujoco_status, contacts = {}, {}
    for scene in ("default", "empty"):
        for name, source in programs.items():
            status, ticks = run_mujoco(source, name, scene, q_home)
            mujoco_status[f"{scene}/{name}"] = status
            contacts[f"{scene}/{name}"] = ticks
    figures = {
        "home_q_deg": [round(math.degrees(v), 2) for v in q_home],
        "home_frame": [round(float(v), 4) for v in home_frame],
        "shipped_home_q_deg": [round(math.degrees(v), 2) for v in model.q_home],
        "candidates": len(rows),
        "candidates_ok": sum(r["ok"] for r in rows),
        "kinematic": kinematic,
        "mujoco": mujoco_status,
        "start_clearance_mm": clearance,
        "arm_contact_ticks": contacts,
    }
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
