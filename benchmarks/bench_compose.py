"""Issue 5's acceptance: programs/compose_word.mrl sorts scattered cubes into a word.

Run k (seed k) asks for WORDS[k % len(WORDS)] (4 to 6 letters, repeats among them) in
scene "word" with 6 to 8 cubes: the word's letters plus seeded distractor letters,
scattered at any yaw as close as 5 mm (matrol.robots.scene). A run succeeds when it ends
"ok" and every slot holds a cube of its letter: centre within 1 cm (horizontally) of the
slot, yaw within 10 deg of the slot's (a cube's yaw counts modulo a quarter turn, as its
shape and its six markers do), upright (z axis within 10 deg of vertical). Same-letter
cubes are matched to their slots by the nearest assignment.

The cubes the word does not use stay on the table: how far the picks pushed them is
"max_bystander_shift_mm" (start to end, horizontally).

Prints a line per run, then LAST a JSON line {"runs", "success_rate", "sim_s_per_cube",
"realtime_factor", "max_slot_err_mm", "max_yaw_err_deg", "max_bystander_shift_mm",
"failures"}.

    MUJOCO_GL=egl python benchmarks/bench_compose.py [--runs 10] [--first 0]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import random
import string
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

WORDS = ("ROBOT", "CUBE", "MATROL", "GRASP", "PAPER", "SERVO", "LETTER", "GRIP", "CAMERA",
         "FORCE")  # fmt: skip
SLOT_X, SLOT_PITCH, SLOT_Z = 0.40, 0.07, 0.325  # the program's row
POS_TOL, YAW_TOL_DEG, UPRIGHT_TOL_DEG = 0.01, 10.0, 10.0


def scene_letters(word: str, seed: int) -> str:
    """The word's letters and distractors, 6 to 8 cubes in all, shuffled (seeded)."""
    rng = random.Random(seed)
    total = max(len(word), 6 + seed % 3)
    extra = "".join(rng.choice(string.ascii_uppercase) for _ in range(total - len(word)))
    letters = list(word + extra)
    rng.shuffle(letters)
    return "".join(letters)


def slot_errors(word: str, objects: dict) -> tuple[list[tuple[float, float, float]], set[str]]:
    """(position error m, yaw error deg, tilt deg) of the cube in each slot, and the keys
    of the cubes matched to slots."""
    from matrol.motion.pose import frame_to_pose
    from matrol.motion.rotations import quat_to_matrix

    def cube(key: str):
        p = frame_to_pose(objects[key])
        R = quat_to_matrix(p[3:])
        yaw = math.degrees(math.atan2(R[1, 0], R[0, 0]))
        tilt = math.degrees(math.acos(min(1.0, abs(float(R[2, 2])))))
        return p[:2], yaw, tilt

    out = []
    used: set[str] = set()
    n = len(word)
    for letter in sorted(set(word)):
        slots = [(SLOT_X, SLOT_PITCH * (i - (n - 1) / 2))
                 for i, c in enumerate(word) if c == letter]  # fmt: skip
        keys = [k for k in objects if k.split("_")[0] == letter]
        best, best_keys = None, ()
        for chosen in itertools.permutations(keys, len(slots)):
            errs = []
            for key, (sx, sy) in zip(chosen, slots, strict=True):
                xy, yaw, tilt = cube(key)
                yaw_err = abs((yaw + 45.0) % 90.0 - 45.0)  # slots have yaw 0
                errs.append((math.hypot(xy[0] - sx, xy[1] - sy), yaw_err, tilt))
            if best is None or sum(e[0] for e in errs) < sum(e[0] for e in best):
                best, best_keys = errs, chosen
        out.extend(best or [(math.inf, math.inf, math.inf)] * len(slots))
        used.update(best_keys)
    return out, used


def run_once(seed: int) -> dict:
    from matrol.language.loader import load_program
    from matrol.resources import data_dir
    from matrol.robots import create_backend
    from matrol.runtime.runner import Run, RunOptions

    word = WORDS[seed % len(WORDS)]
    cubes = scene_letters(word, seed)
    backend = create_backend("mujoco", scene="word", seed=seed, cubes=cubes)
    start = {k: v[:2].copy() for k, v in backend.object_poses().items()}
    program = load_program(data_dir("programs") / "compose_word.mrl")
    run = Run(program, backend, RunOptions(seed=seed, max_time=400.0, globals={"word": word}))
    wall = time.perf_counter()
    status = run.execute()
    wall = time.perf_counter() - wall
    errors, used = slot_errors(word, run.report()["objects"])
    end = backend.object_poses()
    shift = max((float(np.hypot(*(end[k][:2] - xy))) for k, xy in start.items() if k not in used),
                default=0.0)  # fmt: skip
    backend.close()
    ok = status == "ok" and all(
        p < POS_TOL and y < YAW_TOL_DEG and t < UPRIGHT_TOL_DEG for p, y, t in errors
    )
    why = "" if ok else (run.error.message if run.error else f"slots {errors}")
    return {"seed": seed, "word": word, "cubes": cubes, "ok": ok, "status": status,
            "errors": errors, "shift_m": shift, "sim_s": backend.time, "wall_s": wall,
            "why": why}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--first", type=int, default=0, help="first seed")
    args = parser.parse_args()
    results = []
    for seed in range(args.first, args.first + args.runs):
        r = run_once(seed)
        results.append(r)
        worst = max(e[0] for e in r["errors"]) * 1000
        print(f"seed {seed:2d} {r['word']:7s} cubes {r['cubes']:8s} "
              f"{'ok    ' if r['ok'] else 'FAILED'} worst slot {worst:6.1f} mm "
              f"bystanders moved {r['shift_m'] * 1000:5.1f} mm "
              f"{r['sim_s']:6.1f} s sim {r['wall_s']:6.1f} s wall {r['why']}")  # fmt: skip
    good = [r for r in results if r["ok"]]
    cubes_placed = sum(len(r["word"]) for r in good)
    print(json.dumps({
        "runs": len(results),
        "success_rate": len(good) / len(results),
        "sim_s_per_cube": round(sum(r["sim_s"] for r in good) / cubes_placed, 2) if good else None,
        "realtime_factor": round(sum(r["sim_s"] for r in results)
                                 / sum(r["wall_s"] for r in results), 2),
        "max_slot_err_mm": round(max(e[0] for r in good for e in r["errors"]) * 1000, 2)
        if good else None,
        "max_yaw_err_deg": round(max(e[1] for r in good for e in r["errors"]), 2) if good else None,
        "max_bystander_shift_mm": round(max(r["shift_m"] for r in results) * 1000, 2),
        "failures": {r["seed"]: r["why"] for r in results if not r["ok"]},
    }))  # fmt: skip


if __name__ == "__main__":
    main()
