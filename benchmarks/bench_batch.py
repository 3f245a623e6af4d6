"""Issue 14's throughput: `matrol batch`'s engine on the listing, locally and on Dask.

Runs per minute of programs/visual_servo.mrl (scene default, cubes ABC, seeds 0..N-1,
as `matrol batch programs/visual_servo.mrl --seeds 0:N` runs them: each task is
matrol.batch.rows.run_outcome on a RunSpec) in four ways: a direct loop in this process
(build_run + execute, one after another), the engine with 1 and with 2 local worker
processes, and 2 Dask workers on loopback (a LocalCluster: an in-process scheduler and
two worker processes over TCP on 127.0.0.1). Each of them starts cold as a user's batch
would: the workers' imports and start are inside the timing (this process's imports are
done before).

Two programs: "cam", the listing itself (the wrist camera renders and the tracker
detects at 30 Hz while it servos), and "nocam", the listing without its camera: its
`! atks('A')` and `GOSUB vservo` lines removed, so the same moves, grasp and put run
with no picture taken (the fingers close on air at the observation pose): physics and
control only.

Every configuration runs once per round (--rounds, default 2), the rounds interleaved,
and the best round counts (as timeit takes the best): on a shared machine a slower round
measures the other load, not the engine. speedup_2_workers = runs/min with 2 local
workers over 1 (cam); dask_speedup_2_workers = 2 Dask workers over 1 local worker
(cam); overhead_ratio = (wall of the 1-worker batch - wall of the direct loop) / wall of
the direct loop (cam): what the engine costs a run (a worker's start and imports,
pickling, pipes); overhead_cpu_ratio the same in CPU seconds (this process and its
exited children, the local workers), which other load inflates less than wall time.
A worker's start is paid once per worker, whatever the batch's size: worker_start_s is
its wall time alone (a batch of one task, WARM_UP, that pays what a first run pays), and
overhead_ratio_after_start the overhead without it, what a run costs in a long batch.
The _nocam keys are the same for nocam. Goals: speedup >= 1.8 on 2 cores, overhead <= 10%.
The yardstick, machine_speedup_2_nocam, is what this machine gives two plain processes
over one on the nocam runs, without the engine (machine_speedup): the most the engine
could reach here, measured in the same run.
"load_avg" is the 1-minute load at the start and the end: a ratio is only as good as
the load allowed.

    MUJOCO_GL=egl python benchmarks/bench_batch.py [--runs 4] [--rounds 2] [--skip-dask]

Prints a line per configuration and round, then LAST a JSON line {"runs",
"speedup_2_workers", "dask_speedup_2_workers", "overhead_ratio", "overhead_cpu_ratio",
"worker_start_s", "overhead_ratio_after_start", "speedup_2_workers_nocam",
"dask_speedup_2_workers_nocam", "overhead_ratio_nocam", "overhead_cpu_ratio_nocam",
"overhead_ratio_after_start_nocam", "machine_speedup_2_nocam", "runs_per_min", "rounds",
"all_ok", "cores", "load_avg"}.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "egl")

ESCAPE_TIMEOUT_S = 30.0
"""Generous: a loaded machine can stall a tick for seconds, which would end a run (R005)
and time a failure instead of the run."""
CAMERA_LINES = ("! atks('A')", "GOSUB vservo")
"""The listing's lines that take pictures: left out of the "nocam" variant."""


def specs(runs: int) -> dict[str, list]:
    from matrol.resources import data_dir
    from matrol.session import RunSpec

    path = data_dir("programs") / "visual_servo.mrl"
    text = path.read_text()
    nocam = "\n".join(
        "" if line.strip().startswith(CAMERA_LINES) else line for line in text.split("\n")
    )  # blank lines keep the line numbers
    out = {}
    for name, source in (("nocam", nocam), ("cam", text)):
        base = RunSpec(program=str(path), source=source, cubes="ABC", max_time=40.0,
                       escape_timeout=ESCAPE_TIMEOUT_S).embedded()  # fmt: skip
        out[name] = [dataclasses.replace(base, seed=seed) for seed in range(runs)]
    return out


WARM_UP = "DELAY 0.001\n! atks('A')\n"
"""A run of next to nothing that still pays what a worker's first run pays once: the
imports (MuJoCo, pinocchio, OpenCV), the model's and the scene's load, the renderer's
start and one wrist-camera frame."""


def warm_up(spec) -> str:
    """WARM_UP run as `spec` (the listing's) says: its batch's wall time is a worker's start."""
    from matrol.batch.rows import run_outcome

    return run_outcome(dataclasses.replace(spec, source=WARM_UP))["status"]


def _cpu() -> float:
    """CPU seconds of this process and of its children that have exited (the local
    workers, which run_tasks waits for as it ends)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def machine_speedup(runs: int) -> float:
    """The yardstick: what two processes on this machine give over one for the same work
    without the engine. One plain process runs `runs` nocam runs one after another, then
    two run half each at once (each with its share of the thread pools, as the engine's
    workers have); the ratio of the walls. On a virtual machine whose two cores share a
    host core, or beside other tenants, it falls short of 2, and the engine with it."""
    import subprocess
    import sys

    from matrol.batch.process import thread_env

    def children(count: int, each: int) -> float:
        env = {**os.environ, **thread_env((os.cpu_count() or 1) // count)}
        cmd = [sys.executable, __file__, "--yardstick-child", str(each)]
        start = time.perf_counter()
        procs = [subprocess.Popen(cmd, env=env) for _ in range(count)]
        if any(p.wait() for p in procs):
            raise RuntimeError("a yardstick process failed")
        return time.perf_counter() - start

    return children(1, runs) / children(2, runs // 2)


def yardstick_child(runs: int) -> None:
    from matrol.batch.rows import run_outcome

    for spec in specs(runs)["nocam"]:
        run_outcome(spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=4, help="runs per configuration")
    parser.add_argument("--rounds", type=int, default=2, help="rounds; the best one counts")
    parser.add_argument("--skip-dask", action="store_true")
    parser.add_argument("--yardstick-child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.yardstick_child:
        return yardstick_child(args.yardstick_child)

    from matrol.batch.engine import Crashed, run_tasks
    from matrol.batch.rows import run_outcome

    load = [round(os.getloadavg()[0], 2)]
    cluster = None
    if not args.skip_dask:
        from distributed import LocalCluster

        environ = dict(os.environ)
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=":0")  # fmt: skip
        # Its nannies leave their workers' settings (OMP_NUM_THREADS=1, MALLOC_TRIM_...)
        # in this process's environment: the local workers get the one `matrol batch` gives.
        os.environ.clear()
        os.environ.update(environ)
    ways = {
        "direct": lambda tasks: [run_outcome(t) for t in tasks],
        "local_1": lambda tasks: [r for _, r in run_tasks(run_outcome, tasks, jobs=1)],
        "local_2": lambda tasks: [r for _, r in run_tasks(run_outcome, tasks, jobs=2)],
    }
    if cluster is not None:
        address = cluster.scheduler_address
        ways["dask_2"] = lambda tasks: [
            r for _, r in run_tasks(run_outcome, tasks, scheduler=address)
        ]
    run_outcome(specs(1)["nocam"][0])  # this process's imports, before any timing
    starts = []
    for _ in range(args.rounds):
        start = time.perf_counter()
        list(run_tasks(warm_up, [specs(1)["cam"][0]], jobs=1))
        starts.append(time.perf_counter() - start)
    worker_start = min(starts)
    print(f"a worker's start: {worker_start:.2f} s (best of {args.rounds})", flush=True)
    machine = max(machine_speedup(2 * (args.runs // 2)) for _ in range(args.rounds))
    print(f"two plain processes over one, nocam: {machine:.3f}x (best of {args.rounds})")
    walls: dict[str, dict[str, float]] = {}
    cpus: dict[str, dict[str, float]] = {}
    all_ok = True
    try:
        for round_ in range(args.rounds):
            for variant, tasks in specs(args.runs).items():
                for way, fn in ways.items():
                    cpu, start = _cpu(), time.perf_counter()
                    results = fn(tasks)
                    wall, cpu = time.perf_counter() - start, _cpu() - cpu
                    ok = sum(not isinstance(r, Crashed) and r["status"] == "ok" for r in results)
                    all_ok = all_ok and ok == len(tasks)
                    best = walls.setdefault(variant, {}).get(way, float("inf"))
                    walls[variant][way] = min(best, wall)
                    cpus.setdefault(variant, {}).setdefault(way, cpu)
                    cpus[variant][way] = min(cpus[variant][way], cpu)
                    own = statistics.median(
                        r["wall_time_s"] for r in results if not isinstance(r, Crashed)
                    )
                    print(f"round {round_} {variant:5s} {way:7s}: {len(tasks)} runs in "
                          f"{wall:6.1f} s wall ({60.0 * len(tasks) / wall:5.2f} runs/min), "
                          f"a run's own wall {own:5.1f} s (median), {cpu:6.1f} s CPU here, "
                          f"{ok} ok; load {os.getloadavg()[0]:.1f}", flush=True)  # fmt: skip
    finally:
        if cluster is not None:
            cluster.close()
    load.append(round(os.getloadavg()[0], 2))
    per_min = {v: {w: round(60.0 * args.runs / t, 2) for w, t in ws.items()}
               for v, ws in walls.items()}  # fmt: skip

    def ratios(variant: str) -> tuple:
        w, r, c = walls[variant], per_min[variant], cpus[variant]
        dask = round(r["dask_2"] / r["local_1"], 3) if "dask_2" in r else None
        return (round(r["local_2"] / r["local_1"], 3), dask,
                round((w["local_1"] - w["direct"]) / w["direct"], 3),
                round((c["local_1"] - c["direct"]) / c["direct"], 3),
                round((w["local_1"] - worker_start - w["direct"]) / w["direct"], 3))  # fmt: skip

    speedup, dask_speedup, overhead, overhead_cpu, marginal = ratios("cam")
    speedup_nc, dask_speedup_nc, overhead_nc, overhead_cpu_nc, marginal_nc = ratios("nocam")
    print(json.dumps({
        "runs": args.runs,
        "speedup_2_workers": speedup,
        "dask_speedup_2_workers": dask_speedup,
        "overhead_ratio": overhead,
        "overhead_cpu_ratio": overhead_cpu,
        "worker_start_s": round(worker_start, 2),
        "overhead_ratio_after_start": marginal,
        "speedup_2_workers_nocam": speedup_nc,
        "dask_speedup_2_workers_nocam": dask_speedup_nc,
        "overhead_ratio_nocam": overhead_nc,
        "overhead_cpu_ratio_nocam": overhead_cpu_nc,
        "overhead_ratio_after_start_nocam": marginal_nc,
        "machine_speedup_2_nocam": round(machine, 3),
        "runs_per_min": per_min,
        "rounds": args.rounds,
        "all_ok": all_ok,
        "cores": os.cpu_count(),
        "load_avg": load,
    }))  # fmt: skip


if __name__ == "__main__":
    main()
