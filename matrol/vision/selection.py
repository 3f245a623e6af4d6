r"""The selection and servo path's first half: one frame's sightings -> the tracked face.

A *measurement source* turns a camera frame into `Sighting`s: every detection of the
selected pattern's marker, each with the planar-pose solutions the image allows and
their reprojection errors (matrol.vision.detect: IPPE gives two for a square, one of
them often a mirror image the corners cannot tell apart). Two sources feed this path:
the simulated wrist camera with the detector (matrol.vision.tracker.CameraSource), and
the marker-tracker link (matrol.links.remote_vision), whose POSE packets carry the same
solutions. `Selector.choose` then makes every decision that needs the run's state, the
same way for both:

Which solution. A face seen before is predicted through the camera's own motion: its
world pose from the previous frame (through the nominal mount), re-expressed in the new
camera frame; the solution nearest that prediction wins (up to the marker's quarter
turns). A face not seen before is taken in the solution whose normal is nearest a cube
face's possible directions on a table (horizontal or vertical). Where one solution fits
the corners clearly worse, the image decides (detect.choose_solution).

Which marker. All six faces of a letter cube carry the same marker (matrol.robots.markers),
so a frame may show two or three of them. With `face` "side" (the listing's grasp, the
default) the targets are the side faces (normal within 45 deg of horizontal; a frame that
shows only the top counts as not seeing the pattern), each given the in-plane quarter
turn that points its y axis most nearly up in the world; the tracked face is the one
whose grasp direction (tool z along -normal) is nearest the tool's current z: the nearest
of the cube's four yaw quarter turns. Once a face is tracked it is kept while it is seen,
unless another is nearer by HYSTERESIS_RAD, so a cube seen at 45 deg does not make the
servo dither between two faces. With `face` "top" the target is the face whose normal is
within 45 deg of up, given the in-plane quarter turn whose x axis is nearest the tool's
x (the top grasp then turns the tool by at most 45 deg about the vertical), again kept
unless another quarter turn is nearer by HYSTERESIS_RAD.

Which cube. Several cubes can carry the pattern (two O's in ROBOT). Each detection implies
a cube centre, cube_size / 2 in from its marker along the normal (in the base frame,
through the nominal mount); detections whose centres are within half an edge are one
cube's faces. With `near` (a base-frame point given to `select`) the first sighting takes
the cube nearest it; the top face without `near` takes the cube nearest the TCP (the one
below the tool). From then on only detections within half an edge of the tracked cube's
last centre count (a frame that shows only the other cubes of the letter does not see
the pattern), so the servo keeps to that cube. Side faces without `near` are chosen by
their grasp direction alone, over all cubes of the letter, as the listing has them.

Up and "world" here use the nominal mount and the TCP pose at capture, so they carry the
mount error; they only make discrete choices (which face, which solution, which quarter
turn), which a few degrees of error do not change.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from matrol.geometry.pose import transform_inverse
from matrol.geometry.rotations import matrix_angle
from matrol.vision.detect import MarkerPose, choose_solution, table_face_cost

Array = NDArray[np.float64]
Candidate = tuple[Array, Array, float]
"""One planar-pose solution: (R marker -> camera, t m, RMS reprojection error px)."""

HYSTERESIS_RAD = math.radians(10.0)
FACES = ("side", "top")
"""What the tracker follows: a side face of the cube (the listing's grasp) or its top."""
SIDE_FACE_MAX_TILT = math.radians(45.0)
SAME_FACE_M = 0.02
"""A detection is the tracked face again if its centre is within this of the prediction."""
SAME_CUBE_EDGES = 0.5
"""Detections whose implied cube centres are within this many cube edges are one cube
(cubes 5 mm apart have centres 1.1 edges apart)."""
_UP = np.array([0.0, 0.0, 1.0])
_Z = np.array([0.0, 0.0, 1.0])
# Rz(k * 90 deg), k = 0..3: the in-plane quarter turns of a square marker.
QUARTER = [
    np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0, 0, 1.0]])
    for a in (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
]
for _q in QUARTER:
    _q[np.abs(_q) < 1e-12] = 0.0


@dataclass(slots=True)
class Sighting:
    """One detection of the selected marker in a frame, as a measurement source gives it."""

    candidates: list[Candidate]
    """The valid planar-pose solutions (one or two), any order."""
    method: str = "ippe_square"
    corners: Array | None = None
    """The detected corners (4, 2) px, where the source can refine them (in process)."""
    refined: bool = False
    """The candidates already come from refined corners (the tracker link's)."""


@dataclass(slots=True)
class Measurement:
    """One processed camera frame of the selected pattern."""

    frame: int
    """Frame number k (captured at k / rate)."""
    t_capture: float
    T_r: Array
    """TCP pose (4x4, base frame) at capture."""
    seen: bool
    T_c: Array | None = None
    """Tracked marker in the camera frame (4x4), when seen."""
    error_px: float = math.nan
    ambiguous: bool = False
    faces: int = 0
    """Detections of the pattern's marker in the frame (faces of the cube seen)."""
    refined: bool = False
    """The corners came from the edge refinement (else from OpenCV's subpixel step)."""
    detect_s: float = 0.0
    """Wall time of detection and pose, s."""


@dataclass
class FaceLock:
    T_world: Array
    """The tracked face's marker pose in the base frame (through the nominal mount)."""
    centre: Array
    """The centre of its cube in the base frame (cube_size / 2 in from the marker)."""


Refine = Callable[[Sighting], list[Candidate] | None]
"""A source's second look at the chosen sighting: candidates from refined corners, or
None (no refinement, or it failed)."""


class Selector:
    """The tracked face of the selected pattern, frame by frame (module docstring).
    `mount` is the nominal 4x4 camera pose in the TCP frame."""

    def __init__(self, mount: Array, face: str = "side", cube_size: float = 0.05) -> None:
        self.mount = np.asarray(mount, dtype=float)
        R_m = self.mount[:3, :3]
        self._tool_x = R_m.T @ np.array([1.0, 0.0, 0.0])  # the tool's axes, camera frame
        self._tool_z = R_m.T @ _Z
        self.face = check_face(face)
        self.cube_size = float(cube_size)
        self.marker: int | None = None
        self.near: Array | None = None
        """The base-frame point whose nearest cube of the pattern is followed (or None)."""
        self.lock: FaceLock | None = None
        """The tracked face, once one is seen (None: the next sighting is a first one)."""

    def select(self, marker: int | None, near: Array | None = None) -> None:
        self.marker = marker
        self.near = None if near is None else np.array(near, dtype=float).reshape(3)
        self.lock = None

    def set_face(self, face: str) -> None:
        self.face = check_face(face)
        self.lock = None

    def predicted(self, T_r: Array) -> Array | None:
        """The tracked face's expected pose in the camera frame at TCP pose T_r (None
        before one is tracked): where a source may look first."""
        if self.lock is None:
            return None
        return transform_inverse(T_r @ self.mount) @ self.lock.T_world

    def choose(
        self,
        m: Measurement,
        sightings: list[Sighting],
        predicted: Array | None,
        refine: Refine | None = None,
    ) -> Measurement:
        """Fill `m` (frame k at TCP pose m.T_r) from the frame's sightings of the marker:
        seen, T_c, error; `predicted` is `predicted(m.T_r)`, passed in because the source
        used it first. Updates the lock."""
        m.faces = len(sightings)
        if not sightings:
            return m
        T_cam = m.T_r @ self.mount
        up = T_cam[:3, :3].T @ _UP  # world up in the camera frame
        if predicted is not None:
            R_pred = predicted[:3, :3]

            def cost(R: Array) -> float:
                return quarter_turn_distance(R, R_pred)

        else:
            cost = table_face_cost(up)
        marker = self.marker
        top = self.face == "top"
        sin_side = math.sin(SIDE_FACE_MAX_TILT)
        pool = []
        for s in sightings:
            p = _pose(marker, s, s.candidates, cost)
            if p is None:
                continue
            # Targets: the side faces (normal within 45 deg of horizontal), or the top.
            n_up = float(p.R[:, 2] @ up)
            if (n_up > sin_side) if top else (abs(n_up) < sin_side):
                pool.append((p, s))
        target = self._cube_target(m.T_r)
        if target is not None and pool:
            pool = self._one_cube(pool, T_cam, target, gated=self.lock is not None)
        if not pool:
            return m
        tool_z = self._tool_z

        def grasp_angle(p) -> float:
            return math.acos(max(-1.0, min(1.0, -float(p.R[:, 2] @ tool_z))))

        best = min(pool, key=lambda x: grasp_angle(x[0]))
        if predicted is not None:
            for x in pool:
                if np.linalg.norm(x[0].t - predicted[:3, 3]) < SAME_FACE_M:
                    if grasp_angle(x[0]) <= grasp_angle(best[0]) + HYSTERESIS_RAD:
                        best = x
                    break
        p, s = best
        refined = None if refine is None else refine(s)
        if refined is not None:
            p = _pose(marker, s, refined, cost) or p
        T_c = np.eye(4)
        T_c[:3, :3] = self._top_quarter(p.R, predicted) if top else upright(p.R, up)
        T_c[:3, 3] = p.t
        T_w = T_cam @ T_c
        self.lock = FaceLock(T_w, T_w[:3, 3] - (0.5 * self.cube_size) * T_w[:3, 2])
        m.seen = True
        m.T_c = T_c
        m.error_px = p.error_px
        m.ambiguous = p.ambiguous
        m.refined = refined is not None or s.refined
        return m

    def _cube_target(self, T_r: Array) -> Array | None:
        """The base-frame point the followed cube is nearest to, or None (any cube): the
        tracked cube's centre once one is locked, else `near`, else, for the top face,
        the TCP (the cube below the tool). Side faces without `near` are chosen by their
        grasp direction alone, as before `near` existed."""
        if self.near is None and self.face != "top":
            return None
        if self.lock is not None:
            return self.lock.centre
        return self.near if self.near is not None else T_r[:3, 3]

    def _one_cube(self, pool: list, T_cam: Array, target: Array, gated: bool) -> list:
        """The (pose, sighting) pairs of the one cube nearest `target`: each implies a
        cube centre cube_size / 2 in from its marker; those within SAME_CUBE_EDGES of the
        nearest one's are its faces. `gated`: [] unless that cube is within SAME_CUBE_EDGES
        of the target (the tracked cube itself, not another of the same letter)."""
        R_cam, p_cam = T_cam[:3, :3], T_cam[:3, 3]
        half = 0.5 * self.cube_size
        centres = [R_cam @ (p.t - half * p.R[:, 2]) + p_cam for p, _ in pool]
        dist = [float(np.linalg.norm(c - target)) for c in centres]
        i = int(np.argmin(dist))
        radius = SAME_CUBE_EDGES * self.cube_size
        if gated and dist[i] > radius:
            return []
        c0 = centres[i]
        return [x for x, c in zip(pool, centres, strict=True) if np.linalg.norm(c - c0) < radius]

    def _top_quarter(self, R: Array, predicted: Array | None) -> Array:
        """A top face's marker rotation R (camera frame) turned by the in-plane quarter turn
        whose x is nearest the tool's x: the top grasp (tool x = marker x) then turns the
        tool by at most 45 deg about the vertical. The tracked quarter turn is kept unless
        another is nearer by HYSTERESIS_RAD."""
        turned = [R @ Q for Q in QUARTER]
        angle = [math.acos(max(-1.0, min(1.0, float(Rq[:, 0] @ self._tool_x)))) for Rq in turned]
        i = int(np.argmin(angle))
        if predicted is not None:
            R_pred = predicted[:3, :3]
            j = min(range(4), key=lambda j: matrix_angle(turned[j], R_pred))
            if angle[j] <= angle[i] + HYSTERESIS_RAD:
                i = j
        return turned[i]


def _pose(marker: int | None, s: Sighting, cands: list[Candidate], cost) -> MarkerPose | None:
    """The solution the prior `cost` and the errors choose (detect.choose_solution)."""
    if not cands:
        return None
    i, ambiguous = choose_solution(cands, cost)
    R, t, err = cands[i]
    alt = min((c[2] for j, c in enumerate(cands) if j != i), default=math.inf)
    return MarkerPose(marker, R, t, err, alt, ambiguous, s.method, s.corners)


def check_face(face: object) -> str:
    if face not in FACES:
        raise ValueError(f"the target face is 'side' or 'top', got {face!r}")
    return str(face)


def upright(R: Array, up: Array) -> Array:
    """R turned about its own z by the quarter turn that brings its y nearest `up`."""
    best, score = R, -2.0
    for Q in QUARTER:
        Rq = R @ Q
        s = float(Rq[:, 1] @ up)
        if s > score:
            best, score = Rq, s
    return best


def quarter_turn_distance(R: Array, R_ref: Array) -> float:
    """Rotation angle from R_ref to R, minimised over R's in-plane quarter turns (a square
    marker's pose is defined up to them before `upright` fixes one)."""
    return min(matrix_angle(R @ Q, R_ref) for Q in QUARTER)
