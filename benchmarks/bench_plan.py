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

Then the frames people write: 200 pairs of frames (seeded) whose positions lie on a 10 cm
grid within reach and whose orientations are one of the 24 quarter-turn tool
orientations (tool z along an axis, quaternion components 0, +-0.5, +-0.707, 1), the arm
starting at the IK of the first from home. A line between two of them is often a half
turn (tool up to down, -x to +x), which has two arcs as short (trajectory.CartesianLine's
other_way); the plan check tries the second before it refuses (arm.HALF_TURN_OTHER_ARC).
Counted three ways: plain lines only, with the self-motion, and with the self-motion
and the other arc; every line the last rescues is run to check it arrives.

Usage: python benchmarks/bench_plan.py [--pairs N] [--seed S]
Last line: {"pairs", "refused_before", "refused_after", "rescued_run_ok", "plan_ms_median",
"written_pairs", "written_refused_plain", "written_refused_self_motion",
"written_refused_after", "written_half_turns", "written_rescued_run_ok"}.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from matrol.geometry.pose import pose_error
from matrol.motion import arm as arm_module
from matrol.motion.arm import Arm, MotionError
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel


def plan(
    model: RobotModel, q_a, goal, self_motion: bool, other_arc: bool = True
) -> tuple[Arm | None, str]:
    arm_module.SELF_MOTION = self_motion
    arm_module.HALF_TURN_OTHER_ARC = other_arc
    try:
        backend = KinematicBackend(model, q0=q_a)
        arm = Arm(backend)
        try:
            arm.move(goal)
        except MotionError as exc:
            return None, str(exc)
        return arm, ""
    finally:
        arm_module.SELF_MOTION = arm_module.HALF_TURN_OTHER_ARC = True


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


def quarter_turn_frames() -> list[np.ndarray]:
    """The 24 orientations whose tool axes lie along the base axes, as unit quaternions
    [qw qx qy qz] written the way people write them (components 0, +-0.5, +-0.707, 1)."""
    from matrol.geometry.rotations import matrix_to_quat

    out = []
    axes = np.eye(3)
    for i in range(3):
        for j in range(3):
            if i == j:
                continue
            for si in (1.0, -1.0):
                for sj in (1.0, -1.0):
                    x, y = si * axes[i], sj * axes[j]
                    R = np.column_stack((x, y, np.cross(x, y)))
                    q = np.round(matrix_to_quat(R), 3)
                    out.append(q if q[0] >= 0 else -q)
    return out


def written_pairs(model: RobotModel, rng, pairs: int) -> dict:
    """The second part: lines between frames as people write them (module docstring)."""
    from matrol.geometry.rotations import quat_angle

    quats = quarter_turn_frames()
    grid = [(x, y, z) for x in np.arange(-0.6, 0.61, 0.1) for y in np.arange(-0.6, 0.61, 0.1)
            for z in np.arange(0.3, 1.31, 0.1)]  # fmt: skip
    counts = dict.fromkeys(("plain", "self_motion", "after", "half_turns", "run_ok"), 0)
    done = 0
    while done < pairs:
        a, b = (np.concatenate((grid[rng.integers(len(grid))], quats[rng.integers(24)]))
                for _ in range(2))  # fmt: skip
        a[3:] /= np.linalg.norm(a[3:])
        b[3:] /= np.linalg.norm(b[3:])
        start = model.ik(a)
        if not start.ok or not model.ik(b, q0=start.q).ok:
            continue  # out of reach, not a line the check refuses
        done += 1
        half = quat_angle(a[3:], b[3:]) > math.pi - 1e-2
        counts["half_turns"] += half
        if plan(model, start.q, b, self_motion=False, other_arc=False)[0] is not None:
            continue
        counts["plain"] += 1
        if plan(model, start.q, b, self_motion=True, other_arc=False)[0] is None:
            counts["self_motion"] += 1
        arm, why = plan(model, start.q, b, self_motion=True, other_arc=True)
        if arm is None:
            counts["after"] += 1
            print(f"written pair {done}: still refused{' (half turn)' if half else ''}: {why[:90]}")
        else:
            ok = arrives(arm, b)
            counts["run_ok"] += ok
            if not ok:
                dp, angle = pose_error(arm.here(), b)
                print(f"written pair {done}: rescued, DOES NOT ARRIVE ({dp * 1000:.1f} mm, "
                      f"{math.degrees(angle):.2f} deg short; {str(arm.failure)[:80]})")  # fmt: skip
    return counts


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
    written = written_pairs(model, rng, args.pairs)
    figures = {
        "pairs": args.pairs,
        "refused_before": before,
        "refused_after": after,
        "rescued_run_ok": rescued_ok,
        "ik_missed": unreachable,
        "plan_ms_median": round(float(np.median(plan_ms)), 1) if plan_ms else None,
        "written_pairs": args.pairs,
        "written_refused_plain": written["plain"],
        "written_refused_self_motion": written["self_motion"],
        "written_refused_after": written["after"],
        "written_half_turns": written["half_turns"],
        "written_rescued_run_ok": written["run_ok"],
    }
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
