"""Detection and guarded pose on synthetic images (matrol.vision.detect)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from vision_harness import INTRINSICS, cube_pose

from matrol.geometry.rotations import matrix_angle, rotation_exp
from matrol.robots import markers
from matrol.vision.detect import (
    MarkerDetector,
    choose_solution,
    refine_edges,
    square_object_points,
)
from matrol.vision.synthetic import cube_faces, render_faces

SIDE = 0.0375
FRONT = np.diag([1.0, -1.0, -1.0])  # an upright marker facing the camera


@pytest.fixture(scope="module")
def detector() -> MarkerDetector:
    return MarkerDetector(markers.DICTIONARY, INTRINSICS, SIDE)


def _marker(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _render(T, marker_id=0):
    return render_faces(INTRINSICS, [(T, markers.marker_image(marker_id, 480), 0.05)])


@pytest.mark.parametrize(
    "tilt_deg, t, max_deg",
    [
        (0.0, (0.0, 0.045, 0.204), 0.1),  # the servo's goal view
        (10.0, (0.0, 0.045, 0.204), 0.2),
        # Exactly fronto-parallel on the axis: the tilt is ill-conditioned (the chatter).
        (0.0, (0.0, 0.0, 0.25), 2.0),
        # Small, foreshortened markers: the synthetic renderer aliases at 0.2 px.
        (25.0, (0.03, -0.02, 0.4), 2.0),
        (-40.0, (-0.05, 0.06, 0.6), 2.0),
    ],
)
def test_pose_of_a_clean_marker(detector, tilt_deg, t, max_deg):
    R = rotation_exp(np.array([0.0, math.radians(tilt_deg), 0.0])) @ FRONT
    img = _render(_marker(R, t), marker_id=7)
    found = detector.detect(img)
    assert list(found) == [7]
    corners = refine_edges(img, found[7])
    assert corners is not None
    p = detector.pose(7, corners, R)
    assert p is not None
    assert np.linalg.norm(p.t - t) < 0.003 * t[2]  # 0.6 mm at the goal view
    assert math.degrees(matrix_angle(p.R, R)) < max_deg


def test_refine_edges_is_unbiased_on_an_area_sampled_square():
    """An exactly area-sampled black square on white: the edges come back within 0.03 px
    (OpenCV's cornerSubPix is off by 0.15-0.2 px on ArUco markers)."""
    s = 16
    # Edges on the 1/16 px grid, so that the 16x fill below is exact.
    cx, cy, side = 100.375, 101.8125, 88.625
    m = np.array([[cx - side / 2, cy - side / 2], [cx + side / 2, cy - side / 2],
                  [cx + side / 2, cy + side / 2], [cx - side / 2, cy + side / 2]])  # fmt: skip
    # Filled by pixel centres at 16x: a pixel of the small image is the mean of 256.
    u = ((np.arange(200 * s) + 0.5) / s - 0.5)[None, :]
    v = ((np.arange(200 * s) + 0.5) / s - 0.5)[:, None]
    big = np.full((200 * s, 200 * s), 110, np.uint8)
    big[(np.abs(u - cx) < side * 2 / 3) & (np.abs(v - cy) < side * 2 / 3)] = 255
    big[(np.abs(u - cx) < side / 2) & (np.abs(v - cy) < side / 2)] = 0
    img = cv2.resize(big, (200, 200), interpolation=cv2.INTER_AREA)
    start = m + np.random.default_rng(1).normal(0.0, 0.3, m.shape)
    for image in (img, cv2.GaussianBlur(img, (0, 0), 0.8)):
        r = refine_edges(image, start)
        assert r is not None
        assert np.max(np.abs(r - m)) < 0.03


def test_refine_edges_gives_up_off_the_image():
    img = np.full((480, 640), 200, np.uint8)
    corners = np.array([[600.0, 10.0], [700.0, 10.0], [700.0, 110.0], [600.0, 110.0]])
    assert refine_edges(img, corners) is None


def test_nan_from_ippe_square_falls_back(detector, monkeypatch):
    """OpenCV 5.1 can report success with NaN poses: the guard rejects them and the
    general planar IPPE takes over."""
    R, t = FRONT, np.array([0.01, 0.02, 0.3])
    corners = INTRINSICS.project(square_object_points(SIDE) @ R.T + t)
    real = cv2.solvePnPGeneric

    def broken(obj, img, K, dist, *args, flags=None, **kw):
        if flags == cv2.SOLVEPNP_IPPE_SQUARE:
            nan = np.full((3, 1), np.nan)
            return 2, (nan, nan), (nan, nan), None
        return real(obj, img, K, dist, *args, flags=flags, **kw)

    monkeypatch.setattr(cv2, "solvePnPGeneric", broken)
    p = detector.pose(0, corners, R)
    assert p is not None and p.method == "ippe"
    assert np.linalg.norm(p.t - t) < 1e-6


def test_wrong_pose_is_rejected_by_its_reprojection_error(detector, monkeypatch):
    R, t = FRONT, np.array([0.0, 0.0, 0.3])
    corners = INTRINSICS.project(square_object_points(SIDE) @ R.T + t)
    real = cv2.solvePnPGeneric

    def wrong(obj, img, K, dist, *args, flags=None, **kw):
        if flags in (cv2.SOLVEPNP_IPPE_SQUARE, cv2.SOLVEPNP_IPPE):
            rv = np.array([[0.3], [0.0], [0.0]])
            tv = np.array([[0.05], [0.0], [0.3]])
            return 1, (rv,), (tv,), None
        return real(obj, img, K, dist, *args, flags=flags, **kw)

    monkeypatch.setattr(cv2, "solvePnPGeneric", wrong)
    p = detector.pose(0, corners, R)
    assert p is not None and p.method == "iterative"
    assert np.linalg.norm(p.t - t) < 1e-5


def test_ambiguity_is_decided_by_the_prior_only_when_the_image_cannot():
    Ra, Rb = np.eye(3), rotation_exp(np.array([0.2, 0.0, 0.0]))
    t = np.zeros(3)
    # Indistinguishable errors: the prior decides.
    assert choose_solution([(Ra, t, 0.10), (Rb, t, 0.11)], Rb) == (1, True)
    assert choose_solution([(Ra, t, 0.10), (Rb, t, 0.11)], Ra) == (0, True)
    # A clearly worse second solution is rejected whatever the prior says.
    assert choose_solution([(Ra, t, 0.05), (Rb, t, 0.9)], Rb) == (0, False)
    # No prior: the smaller error.
    assert choose_solution([(Ra, t, 0.2), (Rb, t, 0.1)], None) == (1, False)


def test_side_and_top_faces_of_a_cube_are_both_detected(detector):
    """OpenCV 5's default minMarkerDistanceRate (0.125) groups the side face with the
    foreshortened top face above it and drops the side one. At the servo's goal view (tool
    15 deg down) the top face shows 31 px tall above the 85 px side face."""
    from vision_harness import MOUNT

    from matrol.geometry.pose import transform_inverse
    from matrol.vision.builtins import ServoConfig

    cube = cube_pose(-0.65, 0.05, 0.3)
    tcp = cube @ markers.marker_in_cube("+x", 0.05) @ ServoConfig().grip_in_marker()
    faces = cube_faces(cube, 0, 0.05)
    T_cam_inv = transform_inverse(tcp @ MOUNT)
    img = render_faces(INTRINSICS, [(T_cam_inv @ T, tex, s) for T, tex, s in faces])
    heights = sorted(np.ptp(c[:, 1]) for i, c in detector.detect_list(img) if i == 0)
    assert len(heights) == 2
    assert heights[0] < 0.5 * heights[1]  # the top face foreshortened, the side face open
