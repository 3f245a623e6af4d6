"""Microseconds per control tick while a program moves, against mink's solve_ik step.

matrol's tick is what the scheduler does every control period: the interpreter's slice
(a MOVE in progress), the trajectory sample, the controller (Eq. 2-7) and the kinematic
backend's integration. mink's step, on the same PA10 MJCF and a comparable target, is
`mink.solve_ik` with a FrameTask on the TCP site, configuration limits and the daqp QP
solver, followed by the integration of its velocity (what a mink loop does per tick).

Usage: python benchmarks/bench_tick.py [--ticks N]
Last line: {"matrol_tick_us", "mink_step_us", "speedup_vs_mink"}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from matrol.language.parser import parse
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.runner import Run

PROGRAM = """
SPEED 0.2
ACC 0.5
FRAME 1 = [0.55, -0.25, 0.75, 0.5, -0.5, -0.5, -0.5]
FRAME 2 = [0.45, 0.30, 0.95, 0.707, 0, -0.707, 0]
REPEAT
  MOVE 1
  MOVE 2
UNTIL 0
"""


def matrol_tick_us(model: RobotModel, ticks: int) -> tuple[float, np.ndarray]:
    """Median per-tick time over `ticks` ticks of a program moving between two frames."""
    run = Run(parse(PROGRAM, "bench.mrl"), KinematicBackend(model))
    sched = run.scheduler
    for _ in range(200):  # warm up: the first MOVE is planned (IK) in these ticks
        sched.tick()
    samples = []
    clock = time.perf_counter_ns
    moving = 0
    for _ in range(ticks):
        t0 = clock()
        sched.tick()
        samples.append(clock() - t0)
        moving += run.arm.busy
    # Ticks that plan a MOVE (IK for the reach check) are rare and not the per-tick path;
    # the median is the steady cost while the arm moves.
    assert moving > 0.9 * ticks, "the benchmark program should be moving nearly always"
    return statistics.median(samples) / 1000.0, model.tcp_pose(run.backend.q)


def mink_step_us(model: RobotModel, target: np.ndarray, steps: int) -> float:
    import mink
    import mujoco

    mj_model = mujoco.MjModel.from_xml_path(str(model.mjcf_path))
    configuration = mink.Configuration(mj_model, model.q_home.copy())
    task = mink.FrameTask("tcp", "site", position_cost=1.0, orientation_cost=1.0)
    T = np.eye(4)
    from matrol.geometry.pose import pose_to_matrix

    T[:] = pose_to_matrix(target)
    task.set_target(mink.SE3.from_matrix(T))
    limits = [mink.ConfigurationLimit(mj_model), mink.VelocityLimit(mj_model, _vel(model))]
    dt = 1e-3
    samples = []
    clock = time.perf_counter_ns
    for _ in range(steps):
        t0 = clock()
        vel = mink.solve_ik(configuration, [task], dt, "daqp", damping=1e-3, limits=limits)
        configuration.integrate_inplace(vel, dt)
        samples.append(clock() - t0)
    return statistics.median(samples[50:]) / 1000.0


def _vel(model: RobotModel) -> dict[str, float]:
    return {name: float(v) for name, v in zip(model.joint_names, model.qd_max, strict=True)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000)
    args = parser.parse_args()
    model = RobotModel.load()
    ours, target = matrol_tick_us(model, args.ticks)
    theirs = mink_step_us(model, target, min(args.ticks, 5000))
    print(f"matrol tick {ours:.1f} us (median), mink solve_ik step {theirs:.1f} us (median)")
    print(
        json.dumps(
            {
                "matrol_tick_us": round(ours, 2),
                "mink_step_us": round(theirs, 2),
                "speedup_vs_mink": round(theirs / ours, 2),
            }
        )
    )


if __name__ == "__main__":
    main()
