"""FORCE tells the truth: warning W302 for a force-controlled motion that found no contact.

Under FORCE the arm approaches slowly and yields to contact (docs/scene.md), so a motion
that asks for a contact force often ends, as a motion, before the tool has touched. That
is no mistake if the program then waits for the contact (`REPEAT ... UNTIL` on
robot.wrench). So a tick hook, installed where the backend senses force
(matrol.robots.backend.ForceSensing), decides later: when a motion under a FORCE that
asks for a contact force ends with less than half of that force measured, the motion is
remembered; it is forgiven as soon as the force comes up; it is warned, at the motion's
own line with the distance it had left and the force measured then, when the next motion
starts, FORCE changes, or the run ends first.

The force measured is the wrench's component along the asked one (the sensor reads the
environment's reaction, `Arm.f_d`: the negative of what the tool applies).
"""

from __future__ import annotations

import math

import numpy as np

from matrol.language.ast import Span


class ContactWatch:
    """The hook; `finish()` when the run is over (warns a motion still waiting)."""

    def __init__(self, arm, warn) -> None:
        self.arm = arm
        self._warn = warn
        self._busy = False
        self._span: Span | None = None  # the motion running (the statement waited on)
        self._pending: tuple | None = None  # (span, left m, measured N, asked N, f_d)

    def __call__(self, state) -> None:
        arm = self.arm
        busy = arm.busy
        if busy:
            if self._pending is not None:  # the next motion started: no contact came
                self._report()
            self._span = state.span
        pending = self._pending
        if pending is not None and (not arm.force_on or not np.array_equal(arm.f_d, pending[4])):
            self._report()  # FORCE changed before the contact came
        elif pending is not None and self._measured(pending[3]) >= 0.5 * pending[3]:
            self._pending = None  # the program waited, and the contact came
        if self._busy and not busy and arm.force_on and self._span is not None:
            asked = float(np.linalg.norm(arm.f_d[:3]))
            measured = self._measured(asked)
            if asked > 0.0 and measured < 0.5 * asked:
                left = math.dist(arm.x_d[:3], arm.here()[:3])
                self._pending = (self._span, left, measured, asked, arm.f_d.copy())
        self._busy = busy

    def _measured(self, asked: float) -> float:
        if asked == 0.0:
            return 0.0
        reaction = self.arm.f_d[:3]
        return float(self.arm.backend.wrench[:3] @ reaction) / asked

    def finish(self) -> None:
        """The run is over: a motion still waiting for its contact is warned."""
        if self._pending is not None:
            self._report()

    def _report(self) -> None:
        span, left, measured, asked, _ = self._pending
        self._pending = None
        self._warn(
            "W302",
            f"the motion under FORCE ended without contact: {left * 1000:.0f} mm from its "
            f"target, {max(measured, 0.0):.1f} N measured of the {asked:.1f} N asked",
            span,
            "under FORCE the approach is slow (docs/scene.md): wait for the contact "
            f"(REPEAT ... UNTIL norm(robot.wrench(1:3)) > {0.9 * asked:.0f}), or send the "
            "motion further",
        )


def install(run) -> ContactWatch | None:
    """Add the watch to `run`'s tick hooks where the arm closes a force loop (else None)."""
    if run.arm.controller.kf is None:
        return None
    watch = ContactWatch(run.arm, run.warn)
    run.scheduler.add_hook(watch)
    return watch
