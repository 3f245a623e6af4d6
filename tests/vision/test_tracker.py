"""The tracker: camera-rate scheduling, latency, faces, the ambiguity (matrol.vision.tracker)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from vision_harness import INTRINSICS, MOUNT, cube_pose

from matrol.geometry.pose import matrix_to_pose, pose_to_matrix, transform_inverse
from matrol.geometry.rotations import matrix_angle
from matrol.robots import markers
from matrol.vision.builtins import ServoConfig
from matrol.vision.detect import MarkerDetector
from matrol.vision.synthetic import SyntheticCamera, cube_faces
from matrol.vision.tracker import CameraNoise, Tracker

OBSERVE = [0.0, 0.0, 1.1, 0.7071068, 0.0, -0.7071068, 0.0]  # the listing's FRAME 1 (a pose)


def _tracker(camera, tcp, **kw) -> Tracker:
    det = MarkerDetector(markers.DICTIONARY, INTRINSICS, 0.0375)
    return Tracker(camera, det, markers.marker_id, tcp, **kw)


class CountingCamera:
    intrinsics = INTRINSICS
    mount = MOUNT

    def __init__(self) -> None:
        self.captures = 0

    def capture(self):
        self.captures += 1
        return np.full((480, 640), 128, np.uint8)


def test_frames_on_the_clock_delivered_one_frame_late():
    cam = CountingCamera()
    tr = _tracker(cam, lambda: np.array(OBSERVE), rate=30.0)
    delivered = []
    for k in range(1, 1001):  # 1 s at 1 kHz, ticks at t = 1 ms, 2 ms, ...
        t = k * 1e-3
        if k == 1:
            tr.select("A", 0.0)
        m = tr.tick(t)
        if m is not None:
            delivered.append((t, m.t_capture, m.seen))
    assert cam.captures == 31  # frames k / 30 s for k = 0..30, each at the first tick after
    caps = [c for _, c, _ in delivered]
    assert len(caps) == 29  # the last two (captured at 0.967 and 1.0 s) are in flight
    assert all(abs(c - k / 30.0) < 1.5e-3 for k, c in enumerate(caps))
    assert all(t - c == pytest.approx(1 / 30.0, abs=1.5e-3) for t, c, _ in delivered)
    assert not any(seen for *_, seen in delivered)


def test_no_render_without_a_pattern():
    cam = CountingCamera()
    tr = _tracker(cam, lambda: np.array(OBSERVE))
    for k in range(200):
        assert tr.tick(k * 1e-3) is None
    assert cam.captures == 0
    tr.select("A", 0.2)
    tr.tick(0.21)
    assert cam.captures == 1
    tr.tick(0.3, moving=True)  # blocked in a motion: the program cannot look
    assert cam.captures == 1
    tr.tick(0.301)
    assert cam.captures == 1  # frames resume on the clock, at 10 / 30 s
    tr.tick(0.334)
    assert cam.captures == 2
    tr.select(None, 0.4)
    tr.tick(0.5)
    assert cam.captures == 2


def _view(cube, tcp_pose, noise=1.0, seed=0, frames=20, rate=30.0):
    """Measurements of a static scene from a fixed TCP pose."""
    faces = cube_faces(cube, markers.marker_id("A"), 0.05)
    cam = SyntheticCamera(INTRINSICS, MOUNT, lambda: tcp_pose, faces)
    tr = _tracker(cam, lambda: tcp_pose, noise=noise, seed=seed, rate=rate)
    tr.select("A", 0.0)
    out = []
    t = 0.0
    while len(out) < frames:
        t += 1e-3
        m = tr.tick(t)
        if m is not None:
            out.append(m)
    return tr, out


def _goal_tcp(cube, face="+x", incline=0.0):
    """The servo's goal TCP pose; level by default, the view nearest fronto-parallel."""
    M = cube @ markers.marker_in_cube(face, 0.05)
    return matrix_to_pose(M @ ServoConfig(incline=incline).grip_in_marker())


def test_the_face_nearest_the_tool_is_tracked_and_kept():
    """A cube turned 44 deg shows two side faces almost alike: the one nearer the tool's
    current direction is chosen, and hysteresis keeps it frame after frame."""
    cube = cube_pose(-0.62, 0.0, math.radians(44.0))
    tr, ms = _view(cube, np.array(OBSERVE), frames=15)
    seen = [m for m in ms if m.seen]
    assert len(seen) >= 14
    assert all(m.faces >= 2 for m in seen)
    normals = np.array([(m.T_r @ MOUNT @ m.T_c)[:3, 2] for m in seen])
    # The +x face turned by 44 deg has its normal at yaw 44: toward the robot and +y (the
    # -y face, at -46 deg, is the other one in view).
    expected = np.array([math.cos(math.radians(44.0)), math.sin(math.radians(44.0)), 0.0])
    assert np.all(normals @ expected > math.cos(math.radians(3.0)))


def test_orientation_does_not_chatter_at_the_goal_view():
    """At the goal view with camera noise the tracked orientation stays within a few
    tenths of a degree of the truth (ARToolKit chattered by about 6 deg here)."""
    cube = cube_pose(-0.62, 0.05, 0.2)
    tcp = _goal_tcp(cube)
    tr, ms = _view(cube, tcp, noise=1.0, frames=40)
    marker = cube @ markers.marker_in_cube("+x", 0.05)
    truth = transform_inverse(pose_to_matrix(tcp) @ MOUNT) @ marker
    errors = [math.degrees(matrix_angle(m.T_c[:3, :3], truth[:3, :3])) for m in ms if m.seen]
    assert len(errors) == 40
    assert max(errors) < 0.6
    assert all(m.refined for m in ms)


def test_noise_is_seeded_and_bounded():
    img = np.full((48, 64), 100, np.uint8)
    a = CameraNoise(1.0, img.shape, seed=3).apply(img).copy()
    b = CameraNoise(1.0, img.shape, seed=3).apply(img)
    assert np.array_equal(a, b)
    assert 2.0 < float(np.std(a.astype(float))) < 4.0  # sigma 3 grey levels
    assert CameraNoise(0.0, img.shape).apply(img) is img
    with pytest.raises(ValueError):
        CameraNoise(-1.0, img.shape)


# --- camera faults: lost frames (--camera-drop) and occlusion (--camera-occlude) ---------


@pytest.mark.parametrize(
    ("drop", "occlude", "message"),
    [
        (-0.1, (), "drop probability"),
        (1.0, (), "drop probability"),
        (math.nan, (), "drop probability"),
        (0.0, [(0.5, 0.5)], "0 <= t0 < t1"),
        (0.0, [(-1.0, 0.5)], "0 <= t0 < t1"),
        (0.0, [(0.0, math.inf)], "0 <= t0 < t1"),
        (0.0, [(0.1, 0.2, 0.3)], "[t0, t1]"),
        (0.0, ["ab"], "[t0, t1]"),
    ],
)
def test_bad_faults_are_refused(drop, occlude, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        _tracker(CountingCamera(), lambda: np.array(OBSERVE), drop=drop, occlude=occlude)


def _frames(tr, seconds: float, start: float = 0.0):
    """Delivered measurements over `seconds` of 1 kHz ticks after selecting 'A'."""
    tr.select("A", start)
    out = []
    for k in range(1, round(seconds * 1000) + 1):
        m = tr.tick(start + k * 1e-3)
        if m is not None:
            out.append(m)
    return out


def test_a_lost_frame_is_no_measurement_at_all():
    """Each frame is lost with probability P, from its own seeded stream: lost frames are
    neither rendered nor delivered, and the same seed loses the same frames."""
    runs = []
    for _ in range(2):
        cam = CountingCamera()
        tr = _tracker(cam, lambda: np.array(OBSERVE), drop=0.3, seed=5)
        ms = _frames(tr, 10.0)
        assert tr.stats.dropped + cam.captures == 301  # frames k / 30 s, k = 0..300
        assert cam.captures == tr.stats.frames
        assert cam.captures - 2 <= len(ms) < cam.captures  # the last ones are in flight
        runs.append(([m.frame for m in ms], tr.stats.dropped))
    assert runs[0] == runs[1]
    frames, lost = runs[0]
    assert 0.22 * 301 < lost < 0.38 * 301  # 3 sigma of a binomial(301, 0.3)
    assert len(set(frames)) == len(frames) and frames == sorted(frames)
    other = _tracker(CountingCamera(), lambda: np.array(OBSERVE), drop=0.3, seed=6)
    assert [m.frame for m in _frames(other, 10.0)] != frames


def test_no_drop_draws_nothing_and_loses_nothing():
    cam = CountingCamera()
    tr = _tracker(cam, lambda: np.array(OBSERVE), seed=5)
    _frames(tr, 1.0)
    assert tr.stats.dropped == 0 and cam.captures == 31


def test_an_occluded_frame_is_delivered_seeing_nothing():
    """A cube in full view is seen in every frame except those captured inside the
    window; those come on the clock (not rendered) and see nothing; then it is seen again."""
    cube = cube_pose(-0.62, 0.05, 0.2)
    tcp = _goal_tcp(cube)
    faces = cube_faces(cube, markers.marker_id("A"), 0.05)
    cam = SyntheticCamera(INTRINSICS, MOUNT, lambda: tcp, faces)
    tr = _tracker(cam, lambda: tcp, occlude=[(0.3, 0.5), (0.8, 0.85)])
    ms = _frames(tr, 1.2)
    blind = [m for m in ms if tr.occluded(m.t_capture)]
    assert [round(m.t_capture * 30) for m in blind] == [9, 10, 11, 12, 13, 14, 15, 24, 25]
    assert not any(m.seen or m.faces for m in blind)
    assert all(m.seen for m in ms if m not in blind)
    assert tr.stats.occluded == 9 and tr.stats.frames + 9 == 37  # frames k = 0..36
    assert tr.last_seen is ms[-1]


def test_an_occluded_scan_sees_a_blank_image():
    cube = cube_pose(-0.62, 0.05, 0.2)
    tcp = _goal_tcp(cube)
    faces = cube_faces(cube, markers.marker_id("A"), 0.05)
    cam = SyntheticCamera(INTRINSICS, MOUNT, lambda: tcp, faces)
    tr = _tracker(cam, lambda: tcp, occlude=[(1.0, 2.0)], noise=0.0)
    seen, _ = tr.snapshot(0.5)
    blind, _ = tr.snapshot(1.5)
    assert float(seen.std()) > 10.0
    assert float(blind.std()) == 0.0
