"""Visual servoing on the MuJoCo cell: convergence times and steady-state errors.

    MUJOCO_GL=egl python benchmarks/bench_servo.py [--scenes 20] [--noise 1.0]

Each seeded default scene runs one program with two servo episodes on cube A, with
camera noise on, errors from ground truth (matrol.vision.session):

1. "near" (the paper's Fig. 7 experiment): after the first episode has settled, the arm is
   put 5 cm and 10 deg off the grasp-approach pose in a seeded random direction (SPEED 1,
   ACC 1) and servos back for 2 s. Its t_5mm_6deg / t_1mm_1deg are the law's convergence
   times; its last second gives the steady-state errors.
2. "frame1" (the listing's start): from FRAME 1 at the listing's SPEED 0.5 / ACC 0.5, 3 s.
   The cube is 0.3 to 0.5 m away there, so this time is mostly the rate-limited travel
   (at 0.5 m/s and 1 m/s^2, 0.4 m takes at least 1.3 s), reported separately.

A scene succeeds when both episodes reach 5 mm / 6 deg and the near episode settles
within 1 mm / 1 deg (matrol.outcomes: servo_reached, servo_steady). The last line is the
JSON summary; the headline keys are the near episode's. The scenes run through matrol
batch's engine (`--jobs N` at once; default 1, each run's wall time its own); a scene
whose run takes its worker process down is a failed scene with status "crashed".
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import sys
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

PROGRAM = """
GLOBAL ex ey atk_pos atk_rot offset
FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]';
! atks('A');
SPEED 0.5;
ACC 0.5;
move 1;
! t0 = robot.time
REPEAT
  ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot); done = robot.time > t0 + 3
UNTIL done
SPEED 1;
ACC 1;
TDEPART offset
! t0 = robot.time
REPEAT
  ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot); done = robot.time > t0 + 2
UNTIL done
"""


def offset(seed: int, dist: float = 0.05, angle: float = math.radians(10.0)) -> np.ndarray:
    """A tool-frame [dx dy dz roll pitch yaw] of `dist` m and about `angle` rad, drawn
    (seeded) until the cube's marker stays 20 px inside the image and the hand does not go
    down more than 1 cm (the fingertips are 1 cm above the table): the bench measures the
    servo's convergence, not a lost view or a collision."""
    from matrol.geometry.pose import offset_tool, pose_to_matrix
    from matrol.geometry.pose import transform_inverse as inverse
    from matrol.robots.scene import CAMERA_FOVY_DEG, CAMERA_HEIGHT, CAMERA_WIDTH, build_scene
    from matrol.vision.builtins import ServoConfig
    from matrol.vision.detect import CameraIntrinsics, square_object_points
    from matrol.vision.servo import desired_marker_in_camera

    mount = build_scene("empty").camera_in_tool
    intr = CameraIntrinsics.from_fovy(CAMERA_WIDTH, CAMERA_HEIGHT, CAMERA_FOVY_DEG)
    T_d = desired_marker_in_camera(ServoConfig().grip_in_marker(mount), mount)
    corners = square_object_points(0.0375)
    rng = np.random.default_rng(1000 + seed)
    identity = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    while True:
        d, w = rng.normal(size=3), rng.normal(size=3)
        off = np.concatenate((dist * d / np.linalg.norm(d), angle * w / np.linalg.norm(w)))
        if off[0] < -0.01:  # tool x is nearly up: the fingers would reach the table
            continue
        moved = pose_to_matrix(offset_tool(identity, off))
        T_c = inverse(mount) @ inverse(moved) @ mount @ T_d
        uv = intr.project(corners @ T_c[:3, :3].T + T_c[:3, 3])
        if np.all(uv > 20) and np.all(uv < [CAMERA_WIDTH - 20, CAMERA_HEIGHT - 20]):
            return off


def run_scene(seed: int, noise: float) -> dict:
    from matrol.outcomes import servo_steady
    from matrol.session import RunSpec, build_run

    spec = RunSpec(program="bench_servo.mrl", source=PROGRAM, seed=seed, max_time=30.0,
                   camera_noise=noise, set={"offset": offset(seed).tolist()})  # fmt: skip
    run = build_run(spec)
    backend = run.backend
    start = time.perf_counter()
    status = run.execute()
    wall = time.perf_counter() - start
    eps = run.vision.episodes
    out = {"seed": seed, "status": status, "error": run.error.message if run.error else None,
           "wall_s": wall, "sim_s": backend.time, **run.vision.camera_stats()}  # fmt: skip
    for name, ep in zip(("frame1", "near"), eps, strict=False):
        steady = servo_steady(ep)  # the last second's medians
        out[name] = {**ep.summary(), "steady_pos_err_m": steady.pos_err_m,
                     "steady_ori_err_rad": steady.ori_err_rad}  # fmt: skip
    return out


def _stat(values, q):
    v = [x for x in values if x is not None]
    return float(np.percentile(v, q)) if v else None


def main(argv: list[str] | None = None) -> int:
    from matrol.batch.engine import Crashed, run_tasks
    from matrol.outcomes import ServoSteady, servo_reached

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--noise", type=float, default=1.0)
    ap.add_argument("--jobs", type=int, default=1,
                    help="scenes run at once, in matrol batch's worker processes")  # fmt: skip
    args = ap.parse_args(argv)
    rows = []
    seeds = range(args.first_seed, args.first_seed + args.scenes)
    for index, r in run_tasks(functools.partial(run_scene, noise=args.noise), seeds,
                              jobs=args.jobs):  # fmt: skip
        if isinstance(r, Crashed):  # its worker process died: a failed scene, with why
            r = {"seed": seeds[index], "status": "crashed", "error": r.reason}
        rows.append(r)
        print(json.dumps(r), flush=True)
    rows.sort(key=lambda r: r["seed"])

    def col(name, key):
        return [r.get(name, {}).get(key) for r in rows]

    def ok(r):
        f, n = r.get("frame1"), r.get("near", {})
        steady = ServoSteady(n.get("steady_pos_err_m"), n.get("steady_ori_err_rad"))
        return servo_reached(f) and servo_reached(n) and steady.ok

    def mm(x):
        return None if x is None else 1e3 * x

    def deg(x):
        return None if x is None else math.degrees(x)

    summary = {
        "scenes": len(rows),
        "success_rate": sum(ok(r) for r in rows) / max(1, len(rows)),
        "t_5mm_6deg_median_s": _stat(col("near", "t_5mm_6deg"), 50),
        "t_5mm_6deg_p95_s": _stat(col("near", "t_5mm_6deg"), 95),
        "t_1mm_1deg_median_s": _stat(col("near", "t_1mm_1deg"), 50),
        "t_1mm_1deg_p95_s": _stat(col("near", "t_1mm_1deg"), 95),
        "steady_pos_err_mm": mm(_stat(col("near", "steady_pos_err_m"), 50)),
        "steady_ori_err_deg": deg(_stat(col("near", "steady_ori_err_rad"), 50)),
        "steady_pos_err_p95_mm": mm(_stat(col("near", "steady_pos_err_m"), 95)),
        "steady_ori_err_p95_deg": deg(_stat(col("near", "steady_ori_err_rad"), 95)),
        "frame1_t_5mm_6deg_median_s": _stat(col("frame1", "t_5mm_6deg"), 50),
        "frame1_t_5mm_6deg_p95_s": _stat(col("frame1", "t_5mm_6deg"), 95),
        "frame1_t_1mm_1deg_median_s": _stat(col("frame1", "t_1mm_1deg"), 50),
        "detect_ms_median": _stat([r.get("detect_ms_median") for r in rows], 50),
        "detect_ms_p95": _stat([r.get("detect_ms_p95") for r in rows], 50),
        "camera_noise": args.noise,
        "failed_seeds": [r["seed"] for r in rows if not ok(r)],
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
