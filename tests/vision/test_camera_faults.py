"""Camera faults on the listing (programs/visual_servo.mrl, default cell): lost frames
(--camera-drop) and occlusion (--camera-occlude). The servo holds while it is blind and
resumes when the marker comes back; blind for longer than its timeout, it gives up with
the timeout error at the vsm_Rot line (25).

The drop test runs MATROL_SEEDS seeds (default 10, the figure the issue asks for; CI runs
fewer). Success of the listing is matrol.outcomes.listing_release on the report's
objects and status "ok".
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from matrol.outcomes import listing_release
from matrol.session import build_run
from matrol.session.spec import RunSpec, UsageError

LISTING = "programs/visual_servo.mrl"
VSM_ROT_LINE = 25
SEEDS = int(os.environ.get("MATROL_SEEDS", "10"))


def _session(**spec):
    return build_run(RunSpec(program=LISTING, **spec))


def _succeeded(session) -> bool:
    report = session.report
    return report.status == "ok" and listing_release(report.objects).ok


@pytest.fixture(scope="module")
def servo_start() -> float:
    """When seed 0's servo episode starts without faults (the runs are deterministic, so
    a faulted run of the same seed servos from the same instant until its first fault)."""
    session = _session(seed=0)
    assert session.execute() == "ok"
    (episode,) = session.report.servo
    assert episode["t_end"] - episode["t_start"] > 1.0  # room for a fault mid-servo
    return episode["t_start"]


# --- bad inputs first ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"camera_drop": 1.0}, "--camera-drop"),
        ({"camera_drop": -0.2}, "--camera-drop"),
        ({"camera_occlude": [[2.0, 1.0]]}, "--camera-occlude"),
        ({"camera_occlude": [[1.0]]}, "--camera-occlude"),
    ],
)
def test_bad_fault_options_are_usage_errors(spec, message) -> None:
    with pytest.raises(UsageError, match=message):
        _session(**spec)


# --- lost frames ---------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(SEEDS))
def test_the_listing_succeeds_losing_three_frames_in_ten(seed: int) -> None:
    session = _session(seed=seed, camera_drop=0.3)
    session.execute()
    assert _succeeded(session), (session.report.error, session.report.objects)
    camera = session.report.camera
    taken = camera["frames"] + camera["dropped"]
    assert 0.15 < camera["dropped"] / taken < 0.45, camera
    assert camera["occluded"] == 0


# --- occlusion -----------------------------------------------------------------------------


@pytest.mark.slow
def test_a_half_second_occlusion_mid_servo_is_held_through(servo_start: float) -> None:
    t0, t1 = servo_start + 0.3, servo_start + 0.8
    session = _session(seed=0, camera_occlude=[[t0, t1]])
    targets: list[tuple[float, np.ndarray]] = []

    def watch(state) -> None:
        if t0 - 0.1 <= state.t <= t1 + 0.2:
            targets.append((state.t, state.target.copy()))

    session.scheduler.add_hook(watch)
    session.execute()
    assert _succeeded(session), session.report.error
    camera = session.report.camera
    assert 14 <= camera["occluded"] <= 16  # 0.5 s of a 30 Hz camera
    (episode,) = session.report.servo
    assert episode["t_end"] > t1  # the servo went on after the marker came back
    # Held while blind: no new goal between the last frame before the window (delivered
    # one frame period after it) and the first one after it. The reference goes on to
    # the last goal (matrol.motion.follow), on one straight line, without a velocity step.
    held = [x for t, x in targets if t0 + 1.5 / 30 <= t <= t1]
    assert len(held) > 400
    path = np.array(held)[:, :3]
    line = (path[-1] - path[0]) / np.linalg.norm(path[-1] - path[0])
    assert np.linalg.norm(np.cross(path - path[0], line), axis=1).max() < 2e-4
    v = np.diff(np.array([x[:3] for _, x in targets]), axis=0) / session.backend.dt
    acc = np.linalg.norm(np.diff(v, axis=0), axis=1) / session.backend.dt
    assert acc.max() <= 1.0 + 1e-6  # ACC 0.5: 1 m/s^2
    # ... and resumed: the target moves again once frames see the marker.
    after = [x for t, x in targets if t > t1 + 2.5 / 30]
    assert after and np.abs(np.array(after) - held[0]).max() > 1e-6


@pytest.mark.slow
def test_an_occlusion_past_the_timeout_ends_in_the_timeout_error(servo_start: float) -> None:
    t0 = servo_start + 0.3
    session = _session(seed=0, camera_occlude=[[t0, t0 + 3.0]])  # vsm_Rot's timeout is 2 s
    assert session.execute() == "error"
    error = session.report.error
    assert error.kind == "runtime" and error.code == "R001"
    assert error.line == VSM_ROT_LINE and error.path == LISTING
    assert "not seen for 2.0 s" in error.message and "2 s timeout" in error.message
    # 2 s after the last sighting (a frame captured just before t0), then braked to rest.
    assert t0 + 2.0 - 1.5 / 30 < session.report.sim_time_s < t0 + 2.0 + 3.5
