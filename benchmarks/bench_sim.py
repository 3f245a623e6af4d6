"""Cost of the MuJoCo simulation: a motion program at 1 kHz without the camera, one frame.

realtime_factor_no_camera: simulated over wall seconds of a MatRoL program (moves between
the listing's FRAME 1 and poses in front of the cube table, the tool 30 deg down, in the
default scene with three cubes) on the MuJoCo backend at 1 kHz: interpreter, trajectory,
controller, physics and wrist sensor, no rendering. Goal: at least 10.

render_ms: one 640x480 wrist-camera frame (mujoco.Renderer, MUJOCO_GL=egl on software
Mesa here), median of --frames after a warm-up; detect_ms: marker detection on that frame
(matrol.vision.detect, when present).

realtime_factor_listing: simulated over wall seconds of the paper's listing
(programs/visual_servo.mrl, default scene, seed 0) with the wrist camera at 30 Hz and
camera noise on: servo, grasp and put, whatever the run's outcome (its status is
reported beside it). Goal: at least 1.5 on 2 cores. detect_pose_ms: that run's per-frame
cost of noise, detection, edge refinement and pose (matrol.vision.tracker), median and
p95; goal at most 5 ms.

Prints human lines, then LAST a JSON line {"realtime_factor_no_camera", "render_ms",
"detect_ms", "realtime_factor_listing", ...} for CI.

    MUJOCO_GL=egl python benchmarks/bench_sim.py [--repeat K] [--frames N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

PROGRAM = """FRAME 1 = [0.0, 0.0, 1.1, 0.707, 0, 0.707, 0]
SPEED 0.5
ACC 0.5
FOR i = 1 TO 3
    MOVE [-0.45 0.1 1.05 0.5 0 0.866 0]
    TDEPART [0 0 0.05]
    MOVE [-0.45 -0.1 1.05 0.5 0 0.866 0]
    MOVE 1
NEXT i
"""


def realtime_factor(repeat: int) -> tuple[float, float]:
    """Best simulated/wall ratio over `repeat` runs, and the simulated seconds of one."""
    from matrol.session import RunSpec, build_run

    best, sim = 0.0, 0.0
    for _ in range(repeat):
        spec = RunSpec(program="bench.mrl", source=PROGRAM, scene="default", cubes="ABC",
                       max_time=120)  # fmt: skip
        run = build_run(spec)
        start = time.perf_counter()
        status = run.execute()
        wall = time.perf_counter() - start
        if status != "ok":
            raise SystemExit(f"the benchmark program failed: {run.error}")
        sim = run.backend.time
        best = max(best, sim / wall)
    return best, sim


def frame_costs(frames: int) -> tuple[float, float, float | None]:
    """First-frame (renderer creation), median render and median detection, ms."""
    import cv2

    from matrol.robots import create_backend, markers
    from matrol.robots import scene as sc

    backend = create_backend("mujoco", scene="default", cubes="ABC")
    start = time.perf_counter()
    image = backend.render_wrist_camera()
    first = (time.perf_counter() - start) * 1000
    renders = []
    for _ in range(frames):
        start = time.perf_counter()
        backend.render_wrist_camera(out=image)
        renders.append((time.perf_counter() - start) * 1000)
    detect = None
    try:
        from matrol.vision.detect import CameraIntrinsics, MarkerDetector
    except ImportError:  # vision not installed in this checkout yet
        pass
    else:
        K = backend.camera_matrix()
        w, h = backend.camera_size
        intrinsics = CameraIntrinsics(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        side = sc.CUBE_SIZE * markers.MARKER_FRACTION
        detector = MarkerDetector(markers.DICTIONARY, intrinsics, side)
        grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        times = []
        for _ in range(frames):
            start = time.perf_counter()
            detector.detect(grey)
            times.append((time.perf_counter() - start) * 1000)
        detect = statistics.median(times)
    backend.close()
    return first, statistics.median(renders), detect


def realtime_factor_listing(seed: int = 0) -> dict:
    """The listing with the camera: simulated/wall, the run's status and frame costs."""
    from pathlib import Path

    from matrol.session import RunSpec, build_run

    listing = Path(__file__).resolve().parents[1] / "programs" / "visual_servo.mrl"
    run = build_run(RunSpec(program=str(listing), scene="default", seed=seed, max_time=60))
    backend = run.backend
    start = time.perf_counter()
    status = run.execute()
    wall = time.perf_counter() - start
    camera = run.vision.camera_stats() if run.vision is not None else {}
    return {
        "realtime_factor_listing": round(backend.time / wall, 2),
        "listing_status": status,
        "listing_simulated_s": round(backend.time, 3),
        "listing_frames": camera.get("frames"),
        "detect_pose_ms": None
        if camera.get("detect_ms_median") is None
        else round(camera["detect_ms_median"], 2),
        "detect_pose_p95_ms": None
        if camera.get("detect_ms_p95") is None
        else round(camera["detect_ms_p95"], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3, help="program runs (best kept)")
    parser.add_argument("--frames", type=int, default=30, help="frames timed")
    args = parser.parse_args()

    rtf, sim = realtime_factor(args.repeat)
    print(f"motion program, 1 kHz, no camera: {sim:.1f} s simulated at {rtf:.1f}x real time")
    first, render, detect = frame_costs(args.frames)
    print(
        f"wrist camera 640x480: first frame {first:.0f} ms (renderer set-up), then {render:.1f} ms"
    )
    if detect is not None:
        print(f"marker detection on that frame: {detect:.2f} ms")
    # At the paper's 30 Hz camera, a simulated second costs 1/rtf s plus 30 frames.
    with_camera = 1.0 / (1.0 / rtf + 30 * (render + (detect or 0.0)) / 1000)
    print(f"so with the camera at 30 Hz: about {with_camera:.1f}x real time")
    listing = realtime_factor_listing()
    print(
        f"the listing with the camera: {listing['listing_simulated_s']:.1f} s simulated at "
        f"{listing['realtime_factor_listing']:.2f}x real time ({listing['listing_status']}), "
        f"detection + pose {listing['detect_pose_ms']} ms a frame"
    )
    print(
        json.dumps(
            {
                "realtime_factor_no_camera": round(rtf, 2),
                "render_ms": round(render, 2),
                "detect_ms": None if detect is None else round(detect, 2),
                "first_frame_ms": round(first, 1),
                "realtime_factor_camera_30hz": round(with_camera, 2),
                "simulated_s": round(sim, 3),
                **listing,
            }
        )
    )


if __name__ == "__main__":
    main()
