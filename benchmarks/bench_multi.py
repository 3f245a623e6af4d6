"""Several robots on one clock: the real-time factor against the number of arms, and the
handover's success (issue 16).

rtf_1, rtf_2, rtf_4: simulated over wall seconds of N kinematic arms each running the
same MOVE loop (bench_sim's program: moves in front of the arm), all in one run, one
world step a tick; best of --repeat. The goal: the per-arm cost grows no faster than the
number of arms, two arms at least 0.45x the one-arm factor (`rtf_2_over_1`).
rtf_mujoco_1, rtf_mujoco_2: the same program on one MuJoCo arm (scene "default", as in
bench_sim) and on both arms of scene "pair" (one physics step a tick for both), no camera rendered.
handover_success_rate: programs/handover/left.mrl and right.mrl on scene "pair" over
--seeds seeds (20 by default): a success is a run that ends "ok" with cube A resting on
the drop spot (within 3 cm across, 1 cm in height); null where programs/handover is not
there.

Prints human lines, then LAST a JSON line {"rtf_1", "rtf_2", "rtf_4", "rtf_mujoco_2",
"handover_success_rate", ...}.

    MUJOCO_GL=egl python benchmarks/bench_multi.py [--repeat K] [--seeds N] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

ROOT = Path(__file__).resolve().parents[1]
HANDOVER = ROOT / "programs" / "handover"

PROGRAM = """SPEED 0.5
ACC 0.5
FOR i = 1 TO 2
    MOVE [-0.45 0.1 1.05 0.5 0 0.866 0]
    TDEPART [0 0 0.05]
    MOVE [-0.45 -0.1 1.05 0.5 0 0.866 0]
NEXT i
"""
"""bench_sim's moves in front of the arm: on scene "pair" the two tools stay 0.6 m apart."""


def rtf(backend: str, robots: int, repeat: int, scene: str | None = None) -> float:
    """Best simulated/wall ratio of `robots` arms running PROGRAM in one run."""
    from matrol.session import RunSpec, build_run

    best = 0.0
    for _ in range(repeat):
        spec = RunSpec(program="bench_multi.mrl", source=PROGRAM, backend=backend,
                       robots=robots, scene=scene, max_time=60.0)  # fmt: skip
        session = build_run(spec)
        status = session.execute()
        report = session.report
        if status != "ok":
            raise SystemExit(f"bench_multi: {robots} {backend} arms: {status}: {report.error}")
        best = max(best, report.sim_time_s / report.wall_time_s)
    return best


def handover(seeds: int) -> float | None:
    """The share of seeds on which the handover ends with cube A on the drop spot."""
    import numpy as np

    from matrol.geometry.pose import frame_to_pose, pose_to_matrix
    from matrol.robots import scene as sc
    from matrol.session import RunSpec, build_run

    programs = [HANDOVER / "left.mrl", HANDOVER / "right.mrl"]
    if not all(p.is_file() for p in programs):
        print("handover: programs/handover/ is not there: null")
        return None
    base1 = pose_to_matrix(np.asarray(sc.PAIR_BASES[0], float))
    drop = np.asarray(sc.PAIR_DROP, float)
    ok = 0
    for seed in range(seeds):
        spec = RunSpec(programs=[str(p) for p in programs], scene="pair", seed=seed,
                       max_time=90.0)  # fmt: skip
        session = build_run(spec)
        status = session.execute()
        report = session.report
        cube = report.objects.get("A") if report.objects else None
        placed = False
        if cube is not None:  # the report's objects are in arm 1's base frame
            where = (base1 @ pose_to_matrix(frame_to_pose(cube)))[:3, 3]
            placed = np.linalg.norm(where[:2] - drop[:2]) < 0.03 and abs(where[2] - drop[2]) < 0.01
        success = status == "ok" and placed
        ok += success
        why = "" if report.error is None else f" {report.error.code} {report.error.message[:70]}"
        print(f"handover seed {seed}: {status}, cube A placed {placed}{why}", flush=True)
    return ok / seeds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument(
        "--quick", action="store_true", help="one repeat, no MuJoCo, no handover (a smoke run)"
    )
    args = parser.parse_args()
    repeat = 1 if args.quick else args.repeat
    out: dict[str, float | None] = {}
    for n in (1, 2, 4):
        out[f"rtf_{n}"] = round(rtf("kinematic", n, repeat), 3)
        print(f"{n} kinematic arm(s): real-time factor {out[f'rtf_{n}']:.2f}", flush=True)
    out["rtf_2_over_1"] = round(out["rtf_2"] / out["rtf_1"], 3)
    out["rtf_4_over_1"] = round(out["rtf_4"] / out["rtf_1"], 3)
    if args.quick:
        out["rtf_mujoco_1"] = out["rtf_mujoco_2"] = out["handover_success_rate"] = None
    else:
        out["rtf_mujoco_1"] = round(rtf("mujoco", 1, repeat, scene="default"), 3)
        out["rtf_mujoco_2"] = round(rtf("mujoco", 2, repeat, scene="pair"), 3)
        print(f"mujoco: one arm {out['rtf_mujoco_1']:.2f}, two arms {out['rtf_mujoco_2']:.2f}")
        out["handover_success_rate"] = handover(args.seeds)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
