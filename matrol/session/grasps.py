"""Grasp outcomes: what each GRIP 0 closed on, for the report's "grasps" and warning W301.

A tick hook (`GraspWatch`), installed by the composition root where the backend senses its
gripper (matrol.robots.backend.GripperSensing: the MuJoCo backend). GRIP does not block,
so the statement running when the fingers come to rest is usually the next one (the
listing's DELAY 0.5); the GRIP statement's own span comes from the arm, which keeps the
last command as `last_grip` = (time, span, opening) (matrol.motion.arm.Arm.grip).

A GRIP 0 is decided once the fingers have settled: the pads' gap changed by less than
SETTLE_WIDTH_M over the last SETTLE_WINDOW_S, at least SETTLE_WINDOW_S after the command;
or SETTLE_TIMEOUT_S after it; or when the next GRIP command comes first; or when the run
ends (the report asks). The object held is then the backend's `held_object()`: the cube
both pads touch. Measured on blind picks of a 5 cm cube (tests/robots/test_grip.py's
program): the fingers close at 0.2 m/s together, touch the cube 0.2 s after the command
and are at rest 0.25 s after it, 49.88 mm apart (30 N a pad squeezes 0.06 mm per side);
closing on nothing they pass 10 mm 0.4 s after the command and then slow down as the
servo nears its end (3.1 mm at 0.5 s, 2.1 mm at 0.6 s, where the watch decides).

A GRIP 0 that closes on nothing adds warning W301 at the GRIP statement's line
(`Run.warn`); the run goes on, as the program asked. Only GRIP 0 (a command of 0 or less,
clamped to 0) is a grasp: a partial opening positions the fingers, it does not grasp.
Two GRIPs in one tick's slice (no DELAY or motion between them) are one command to the
fingers, and the watch sees only the last.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from matrol.robots.backend import GripperSensing

SETTLE_WINDOW_S = 0.02
SETTLE_WIDTH_M = 5e-5
"""The fingers are at rest when their gap changed by less than this over SETTLE_WINDOW_S
(they close at 4 mm in that time; settled on a cube, they move by under 1 um)."""
SETTLE_TIMEOUT_S = 1.0
"""Decide at the latest this long after the command (open to closed settles in 0.62 s)."""


@dataclass
class _Pending:
    t: float
    span: object  # matrol.language.ast.Span or None
    widths: list[tuple[float, float]]


class GraspWatch:
    """The tick hook; `entries()` gives the report's "grasps" (module docstring)."""

    def __init__(self, arm, sensing: GripperSensing, warn: Callable[..., None]) -> None:
        self.arm = arm
        self.sensing = sensing
        self._warn = warn
        self._seen = None  # the last grip command looked at
        self._pending: _Pending | None = None
        self.grasps: list[dict] = []

    def __call__(self, state) -> None:
        command = self.arm.last_grip
        if command is not self._seen:
            self._seen = command
            if self._pending is not None:  # a new command before the fingers settled
                self._decide(state.t)
            t, span, opening = command
            if opening <= 0.0:
                self._pending = _Pending(t, span, [])
        pending = self._pending
        if pending is None:
            return
        now = self.arm.time  # after this tick's step (state.t is its start)
        widths = pending.widths
        widths.append((now, self.sensing.grip_width()))
        while len(widths) > 1 and widths[1][0] <= now - SETTLE_WINDOW_S + 1e-9:
            widths.pop(0)
        t0, w0 = widths[0]
        waited = now - pending.t
        if waited >= SETTLE_TIMEOUT_S or (
            waited >= SETTLE_WINDOW_S - 1e-9
            and now - t0 >= SETTLE_WINDOW_S - 1e-9
            and abs(widths[-1][1] - w0) < SETTLE_WIDTH_M
        ):
            self._decide(now)

    def _decide(self, now: float) -> None:
        pending, self._pending = self._pending, None
        held = self.sensing.held_object()
        width = self.sensing.grip_width()
        span = pending.span
        self.grasps.append(
            {
                "t": pending.t,
                "t_settled": now,
                "path": None if span is None else span.path,
                "line": None if span is None else span.line,
                "object": held,
                "grip_width_m": width,
            }
        )
        if held is None and span is not None:
            self._warn(
                "W301",
                f"GRIP 0 closed on nothing: the fingers came to {width * 1e3:.1f} mm apart "
                "with no object between them",
                span,
                "the object was not between the fingers when they closed: check the "
                "grasp pose (and robot.holding after the GRIP)",
            )

    def entries(self) -> list[dict]:
        """The grasps so far; a GRIP 0 still settling is decided now (the run ended)."""
        if self._pending is not None:
            self._decide(self.arm.time)
        return list(self.grasps)


def install(run) -> GraspWatch | None:
    """Add the grasp watch to `run`'s tick hooks where its backend senses its gripper
    (else None: nothing to watch, and the report's "grasps" stays empty)."""
    backend = run.backend
    if not isinstance(backend, GripperSensing):
        return None
    watch = GraspWatch(run.arm, backend, run.warn)
    run.scheduler.add_hook(watch)
    return watch
