"""Issue 4's acceptance: the paper's listing, unchanged, over seeded default cells.

Each seed builds the default MuJoCo cell (cubes ABC, camera noise on, as `matrol run
programs/visual_servo.mrl --sim --seed N`), runs the listing to its end and reads the
ground truth: cube A is released at FRAME 2 when the run ends "ok" and A's centre lies
within 1.5 cm horizontally of FRAME 2's position (-0.393, 0) and rests upright (its z
axis within 10 deg of vertical): matrol.outcomes.listing_release on the run report's
objects. Goal: at least 19 of 20 seeds, none in an uncaught exception (one would end
this script with a traceback).

Prints a line per seed, then LAST a JSON line {"seeds", "released", "success_rate",
"max_release_err_mm", "median_release_err_mm", "max_tilt_deg", "median_sim_s",
"realtime_factor", "failures"}.

    MUJOCO_GL=egl python benchmarks/bench_listing.py [--seeds 20]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def run_seed(seed: int) -> dict:
    from matrol.language.loader import load_program
    from matrol.outcomes import listing_release
    from matrol.resources import data_dir
    from matrol.robots import create_backend
    from matrol.runtime.runner import Run, RunOptions

    backend = create_backend("mujoco", seed=seed, cubes="ABC")
    program = load_program(data_dir("programs") / "visual_servo.mrl")
    run = Run(program, backend, RunOptions(seed=seed, max_time=40.0))
    wall = time.perf_counter()
    status = run.execute()
    wall = time.perf_counter() - wall
    release = listing_release(run.report()["objects"])
    backend.close()
    ok = status == "ok" and release.ok
    why = "" if ok else (run.error.message if run.error else release.why)
    return {"seed": seed, "ok": ok, "status": status, "err_m": release.err_m,
            "tilt_deg": release.tilt_deg, "sim_s": backend.time, "wall_s": wall,
            "why": why}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    results = []
    for seed in range(args.seeds):
        r = run_seed(seed)
        results.append(r)
        print(f"seed {seed:2d}: {'released' if r['ok'] else 'FAILED  '} {r['status']:5s} "
              f"err {r['err_m'] * 1000:6.1f} mm tilt {r['tilt_deg']:5.1f} deg "
              f"{r['sim_s']:5.1f} s sim {r['wall_s']:5.1f} s wall {r['why']}")  # fmt: skip
    released = [r for r in results if r["ok"]]
    errs = [r["err_m"] * 1000 for r in released]
    print(json.dumps({
        "seeds": len(results),
        "released": len(released),
        "success_rate": len(released) / len(results),
        "max_release_err_mm": round(max(errs), 2) if errs else None,
        "median_release_err_mm": round(statistics.median(errs), 2) if errs else None,
        "max_tilt_deg": round(max(r["tilt_deg"] for r in released), 2) if released else None,
        "median_sim_s": round(statistics.median(r["sim_s"] for r in results), 2),
        "realtime_factor": round(sum(r["sim_s"] for r in results)
                                 / sum(r["wall_s"] for r in results), 2),
        "failures": {r["seed"]: r["why"] for r in results if not r["ok"]},
    }))  # fmt: skip


if __name__ == "__main__":
    main()
