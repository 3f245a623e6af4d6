"""Smooth servoing (issue 11): the listing's servo moves the arm no harder than its own
APPRO 2 and tracks its reference closely (matrol.motion.follow, docs/vision.md).

Over MATROL_SEEDS seeds of the listing (default 3; benchmarks/bench_listing.py runs 20):
the largest joint acceleration during the servo (the finite difference of the measured
joint speeds between consecutive ticks, max over joints) is at most 1.5 times the largest
during APPRO 2, and the TCP stays within 5 mm of its desired position while it servos.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from matrol.resources import data_dir
from matrol.session import RunSpec, build_run

SEEDS = range(int(os.environ.get("MATROL_SEEDS", "3")))
SERVO_LINES = range(24, 27)  # REPEAT / vsm_Rot / UNTIL in programs/visual_servo.mrl
APPRO_LINE = 48  # APPRO 2 + [0.05 0 0 0 0 0], at SPEED 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_the_listing_servos_smoothly(seed: int) -> None:
    listing = data_dir("programs") / "visual_servo.mrl"
    session = build_run(RunSpec(program=str(listing), seed=seed))
    path = session.program.path
    peak = {"servo": 0.0, "appro": 0.0}
    track = [0.0]
    last: dict = {"phase": None, "qd": None}

    def watch(state) -> None:
        phase = None
        if state.span.path == path:
            if state.span.line in SERVO_LINES:
                phase = "servo"
            elif state.span.line == APPRO_LINE:
                phase = "appro"
        if phase is not None and phase == last["phase"]:
            qdd = float(np.max(np.abs(state.qd - last["qd"]))) / session.backend.dt
            peak[phase] = max(peak[phase], qdd)
        if phase == "servo":
            track[0] = max(track[0], float(np.linalg.norm(state.tcp[:3] - state.target[:3])))
        last["phase"], last["qd"] = phase, state.qd.copy()

    session.scheduler.add_hook(watch)
    assert session.execute() == "ok", session.error
    assert peak["servo"] > 0.0 and peak["appro"] > 0.0
    assert peak["servo"] <= 1.5 * peak["appro"], peak
    assert track[0] <= 5e-3
