"""How many straight lines the plan check's self-motion rescues (issue 11, item 3).

`Arm.move` refuses a straight line that would take a joint past its limit. Before it
refuses, it now walks the arm's self-motion (the TCP fixed) both ways and starts the line
from the posture that keeps the joints farthest inside (matrol.motion.arm:
self_motion_walk, Arm._redundant_start). This draws 200 pairs of reachable frames
(seeded): joint vectors uniform within the limits less 0.2 rad, the TCP frames at them;
the arm starts at the first posture and plans the line to the second, once with the
self-motion off (arm.SELF_MOTION = False, the former check) and once with it on. Every
line it rescues is then run on the kinematic backend, to check that it arrives (within
1 mm and 0.5 deg, no joint past a limit).

Usage: python benchmarks/bench_plan.py [--pairs N] [--seed S]
Last line: {"pairs", "refused_before", "refused_after", "rescued_run_ok", "plan_ms_median"}.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from matrol.motion import arm as arm_module
from matrol.motion.arm import Arm, MotionError
from matrol.motion.pose import pose_error
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel


def plan(model: RobotModel, q_a, goal, self_motion: bool) -> tuple[Arm | None, str]:
    arm_module.SELF_MOTION = self_motion
    try:
        backend = KinematicBackend(model, q0=q_a)
        arm = Arm(backend)
        try:
            arm.move(goal)
        except MotionError as exc:
            return None, str(exc)
        return arm, ""
    finally:
        arm_module.SELF_MOTION = True


def arrives(arm: Arm, goal) -> bool:
    for _ in range(60000):
        if not arm.busy:
            break
        arm.tick()
    dp, angle = pose_error(arm.here(), goal)
    return (
        arm.failure is None
        and arm.joint_limit_violations == 0
        and dp < 1e-3
        and angle < math.radians(0.5)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    model = RobotModel.load()
    rng = np.random.default_rng(args.seed)
    before = after = unreachable = rescued_ok = 0
    plan_ms = []
    for k in range(args.pairs):
        q_a, q_b = model.random_q(rng, 0.2), model.random_q(rng, 0.2)
        goal = model.tcp_pose(q_b)
        arm, why = plan(model, q_a, goal, self_motion=False)
        if arm is None and "out of reach" in why:
            unreachable += 1  # the IK from q_a missed it: not a line the check refused
            continue
        if arm is not None:
            continue
        before += 1
        t0 = time.perf_counter()
        arm, why = plan(model, q_a, goal, self_motion=True)
        plan_ms.append(1000 * (time.perf_counter() - t0))
        if arm is None:
            after += 1
            print(f"pair {k}: still refused: {why[:110]}")
        else:
            ok = arrives(arm, goal)
            rescued_ok += ok
            print(f"pair {k}: rescued by a self-motion, {'arrives' if ok else 'DOES NOT ARRIVE'}")
    figures = {
        "pairs": args.pairs,
        "refused_before": before,
        "refused_after": after,
        "rescued_run_ok": rescued_ok,
        "ik_missed": unreachable,
        "plan_ms_median": round(float(np.median(plan_ms)), 1) if plan_ms else None,
    }
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
