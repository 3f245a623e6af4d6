"""A whole run: program + backend + arm + interpreter on the clock, to a report.

`Run` is what `matrol run` and the tests drive. It never lets a MatRoL failure out as
a Python exception: a runtime error, the time limit or an interrupt stops the arm
smoothly (Arm.stop) and ends the run with a status and a diagnostic; the report
(`Run.report()`) is the JSON the CLI writes with --report.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from matrol.language import ast
from matrol.language.diagnostics import Diagnostic, Severity
from matrol.motion.arm import Arm
from matrol.motion.pose import pose_to_frame
from matrol.robots.backend import Backend, SafetyStop
from matrol.runtime.builtins import make_namespace
from matrol.runtime.interpreter import Interpreter, ProgramError
from matrol.runtime.scheduler import Scheduler, Task
from matrol.runtime.values import to_json

STOP_TIMEOUT_S = 3.0
"""Longest a smooth stop may take after an error before the run ends anyway."""


@dataclass
class RunOptions:
    max_time: float | None = None
    """Simulated seconds after which the run ends with an error (None: no limit)."""
    globals: dict[str, object] = field(default_factory=dict)
    """GLOBALs set before the program starts (--set NAME=VALUE)."""
    log_path: Path | None = None
    log_every: int = 1
    seed: int | None = None
    camera_rate: float = 30.0
    """Wrist-camera frame rate, Hz (--camera-rate)."""
    camera_noise: float = 1.0
    """Wrist-camera blur and noise level, 0 for perfect images (--camera-noise)."""


class Run:
    """One program on one backend, from the first tick to a status."""

    def __init__(self, program: ast.Program, backend: Backend, options: RunOptions | None = None):
        self.program = program
        self.backend = backend
        self.options = options or RunOptions()
        self.arm = Arm(backend)
        self.namespace = make_namespace(self.arm)
        self.interpreter = Interpreter(program, self.arm, self.namespace)
        for name, value in self.options.globals.items():
            self.namespace[name] = value
            self.interpreter.global_names.append(name)
        self.scheduler = Scheduler([Task(self.interpreter, self.arm)])
        # Vision: the wrist camera's tracker and the atks/vsm_Rot builtins. None, at no
        # per-tick cost, when the backend has no camera (matrol.vision.session).
        from matrol.vision.session import attach

        opts = self.options
        self.vision = attach(self, opts.camera_rate, opts.camera_noise)
        self.status = "pending"
        self.error: Diagnostic | None = None
        self.error_kind: str | None = None
        self.wall_time = 0.0

    @property
    def ticks(self) -> int:
        return self.scheduler.ticks

    def execute(self) -> str:
        """Run to the end; return the status: "ok", "error" or "interrupted"."""
        log = _CsvLog(self, self.options.log_path, self.options.log_every)
        # The log joins whatever hook the caller installed (a live view, a test probe).
        self.scheduler.after_tick = chain_hooks(
            self.scheduler.after_tick, log.row if log.enabled else None
        )
        max_time = self.options.max_time
        sched = self.scheduler
        start = time.perf_counter()
        try:
            while not sched.done:
                sched.tick()
                if max_time is not None and self.backend.time > max_time:
                    self._fail(
                        "R003",
                        f"time limit of {max_time:g} s (simulated) reached",
                        "limit",
                        "raise --max-time, or look for a loop that never ends",
                    )
                    break
            else:
                self.status = "ok"
        except ProgramError as exc:
            self.error, self.error_kind = exc.diagnostic, exc.kind
            self.status = "error"
            self._stop()
        except SafetyStop as exc:
            self._fail("R002", f"safety stop: {exc}", "safety", "", brake=False)
        except KeyboardInterrupt:
            self.status = "interrupted"
            self._stop()
        finally:
            self.wall_time = time.perf_counter() - start
            log.close()
        return self.status

    def _fail(self, code: str, message: str, kind: str, hint: str = "", brake: bool = True):
        span = self._current_span()
        self.error = Diagnostic(Severity.ERROR, code, message, span, hint=hint)
        self.error_kind = kind
        self.status = "error"
        if brake:
            self._stop()
        else:  # a protective stop: the backend has stopped the arm itself
            self.arm.hold_here()

    def _current_span(self) -> ast.Span:
        line = self.interpreter.line or 1
        return ast.Span(self.program.path, line, 1, line, 1)

    def _stop(self) -> None:
        """Brake to rest (bounded in time); ticks keep the CSV log going."""
        self.arm.stop()
        end = self.backend.time + STOP_TIMEOUT_S
        sched = self.scheduler
        while self.arm.busy and self.backend.time < end:
            self.arm.tick()
            sched.ticks += 1
            if sched.after_tick is not None:
                sched.after_tick()

    # --- the report ----------------------------------------------------------------

    def report(self) -> dict:
        backend, arm, interp = self.backend, self.arm, self.interpreter
        err = None
        if self.error is not None:
            span = self.error.span
            err = {
                "kind": self.error_kind,
                "code": self.error.code,
                "message": self.error.message,
                "path": span.path,
                "line": span.line,
                "col": span.col,
            }
        ns = self.namespace
        report = {
            "program": self.program.path,
            "status": self.status,
            "error": err,
            "backend": backend.name,
            "robot": backend.model.name,
            "seed": self.options.seed,
            "sim_time_s": backend.time,
            "wall_time_s": self.wall_time,
            "ticks": self.ticks,
            "control_rate_hz": 1.0 / backend.dt,
            "final": {
                "q": backend.q.tolist(),
                "tcp": pose_to_frame(arm.here()).tolist(),
                "gripper": backend.gripper,
            },
            "frames": {str(k): v.tolist() for k, v in interp.frames.items()},
            "globals": {n: to_json(ns.get(n)) for n in interp.global_names},
            "limits": {
                "joint_limit_violations": arm.joint_limit_violations,
                "max_joint_speed_ratio": arm.max_joint_speed_ratio,
            },
        }
        if self.vision is not None:
            report["servo"] = self.vision.report()
            report["camera"] = self.vision.camera_stats()
        for key, value in backend.report_fields().items():
            if isinstance(value, dict) and isinstance(report.get(key), dict):
                report[key].update(value)
            else:
                report[key] = value
        return report


def chain_hooks(first, second):
    """One after_tick hook calling both (either may be None)."""
    if first is None or second is None:
        return first or second

    def both() -> None:
        first()
        second()

    return both


class _CsvLog:
    """--log: one row per tick (or every N): t, line, q, qd, TCP actual and desired, ..."""

    def __init__(self, run: Run, path: Path | None, every: int) -> None:
        self.enabled = path is not None
        self._run = run
        self._every = max(1, int(every))
        self._count = 0
        if not self.enabled:
            return
        n = run.backend.model.nq
        self._file = open(path, "w", newline="")  # noqa: SIM115 - closed by close()
        self._writer = csv.writer(self._file)
        pose = ["x", "y", "z", "qw", "qx", "qy", "qz"]
        self._writer.writerow(
            ["t", "line"]
            + [f"q{i + 1}" for i in range(n)]
            + [f"qd{i + 1}" for i in range(n)]
            + [f"tcp_{c}" for c in pose]
            + [f"des_{c}" for c in pose]
            + ["fx", "fy", "fz", "tx", "ty", "tz", "gripper"]
        )

    def row(self) -> None:
        self._count += 1
        if self._count % self._every:
            return
        # The state at the start of the tick, when the desired pose was sampled for it.
        run = self._run
        b, arm = run.backend, run.arm
        tcp = pose_to_frame(b.model.tcp_pose(arm.q_tick))
        target = pose_to_frame(arm.x_d)
        values = np.concatenate((arm.q_tick, arm.qd_tick, tcp, target, b.wrench))
        self._writer.writerow(
            [f"{b.time - b.dt:.6f}", run.interpreter.line]
            + [f"{v:.9g}" for v in values.tolist()]
            + [f"{b.gripper:.3g}"]
        )

    def close(self) -> None:
        if self.enabled:
            self._file.close()
