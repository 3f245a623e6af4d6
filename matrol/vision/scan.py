r"""One look at the scene: every cube the wrist camera sees, with its letter and base pose.

`atk_scan` (matrol.vision.builtins) calls `scan_cubes` on one frame rendered at the call
(with the run's camera noise), with the TCP T_r measured at that instant. Geometry, per
detected marker (matrol.vision.detect):

    T_cam = T_r T_m                     the camera in the base frame (nominal mount T_m)
    M     = T_cam T_c                   the marker in the base frame, R_M = [x_m y_m z_m]
    c     = p_M - (s / 2) n             the cube's centre (s the cube's edge), n the
                                        face's outward normal: z_m, or, for an upright
                                        cube, the cube axis nearest it (below)

Corners. From the observation pose a marker is about 33 px and a cell 5.5 px. The edge
refinement (detect.refine_edges) reads its profiles EDGE_REACH_CELLS to either side of
each edge (the tracker, whose goal view shows 100 px markers, reads 0.45 cells: with the
camera's blur that shrank these markers by 0.13 px, the cube 2.4 mm too far), and runs
twice, the second time centred on the edges the first found. A detection then counts only
if every cell its corners imply, the quiet zone around the marker included, reads its own
colour (MarkerDetector.cell_margin >= MIN_CELL_MARGIN): a foreshortened top face whose
grey margin merges with the table can decode with a corner on the cube's outer corner,
fit a square's pose well, and put a phantom cube 6 cm away.

Pose. The planar ambiguity (detect.py) is resolved as for a face the tracker has not seen
before: the solution whose normal is nearest horizontal or vertical, as a face of a cube
on a table. When the image could not reject the other solution, both are kept for now.

Faces of one cube. Every face of a cube carries the same marker, so a cube seen from
above shows its top and up to two sides. Sightings of one letter whose centres c (in any
of their solutions) lie within MERGE_RADIUS_EDGES of each other are one cube (cubes 5 mm
apart have centres 1.1 edges apart). Any face's R_M gives the cube's orientation up to
its 24 symmetries (the columns are the cube's axes, in some order and signs). Of each
face's solutions the combination is taken whose rotations agree best up to those
symmetries (the table prior's choice breaks ties): a cube tipped on an edge shows two
faces, and the one seen head-on cannot tell its solutions apart by itself. The faces'
rotations, brought onto the heaviest one's by the nearest symmetry, are averaged with
weights w = (image area) cos^2(viewing angle) and projected back onto SO(3) (the chordal
mean, U V^T of the SVD). The weights favour faces seen head-on: from 45 deg off the
vertical the side and top faces gave centres 2.7 and 1.2 mm off (medians), and the more
foreshortened one the worse.

Upright and yaw. Of the mean's axes, the one nearest the vertical is the cube's up; its
angle from the vertical is `tilt`, and the cube is `upright` when tilt < UPRIGHT_TILT
(10 deg). The yaw is the heading atan2(a_y, a_x) of one of the other two axes, a, defined
modulo 90 deg for an upright cube and reduced into (-45, 45] deg. An upright cube's
orientation is then taken as Rz(yaw) exactly: it rests on a face, and a top face seen
from above leaves its own tilt the least certain part of its pose (its two IPPE
solutions nearly merge), which would move c by (s / 2) sin(tilt error). So each face's
normal n in c is the axis of Rz(yaw) nearest its measured z_m, and the cube's centre is
the w-weighted mean of its faces' c. A tipped cube keeps the measured normals; its
`frame` still has the yaw-only orientation Rz(yaw), `tilt` saying how far that is from
the truth. A tipped cube seen by one face alone may come out in that face's other
solution (its tilt then off by up to twice the angle between the face's normal and the
line of sight, its centre by up to 15 mm): one face seen head-on cannot tell.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from itertools import permutations, product

import numpy as np
from numpy.typing import NDArray

from matrol.geometry.rotations import matrix_angle
from matrol.vision.detect import (
    MarkerDetector,
    polygon_area,
    refine_edges,
    table_face_cost,
)

Array = NDArray[np.float64]

MERGE_RADIUS_EDGES = 0.5
"""Sightings of a letter whose cube centres are within this many edges are one cube."""
EDGE_REACH_CELLS = 0.65
"""How far each edge profile of the corner refinement reaches to either side, in cells
(matrol.vision.detect.refine_edges; the tracker uses 0.45). From the observation pose a
marker is about 33 px, a cell 5.5 px: with the camera's 0.7 px blur, profiles reaching
0.45 cells sample the blurred step's tails as black and white, and shrank the marker by
0.13 px (the cube 2.4 mm too far); at 0.65 cells the bias was 0.013 px, the corners
within 0.02 px RMS, and the profiles still end short of the data cells."""
MIN_CELL_MARGIN = 0.25
"""A detection counts only if every cell its corners imply reads its own colour by this
much (MarkerDetector.cell_margin): correct ones read above 0.5, quads with a corner on the
wrong image corner below 0."""
UPRIGHT_TILT = math.radians(10.0)
"""A cube is upright when one of its axes is within this of the vertical."""
_UP = np.array([0.0, 0.0, 1.0])


def _cube_symmetries() -> list[Array]:
    """The 24 rotations of a cube: signed permutation matrices with det +1."""
    out = []
    for perm in permutations(range(3)):
        for signs in product((1.0, -1.0), repeat=3):
            S = np.zeros((3, 3))
            S[list(perm), range(3)] = signs
            if np.linalg.det(S) > 0.0:
                out.append(S)
    return out


CUBE_SYMMETRIES = _cube_symmetries()


@dataclass(frozen=True, slots=True)
class SeenCube:
    """One cube found by a scan (module docstring); base frame, m and rad."""

    letter: str
    pos: Array
    """The cube's centre (3,)."""
    yaw: float
    """Heading of a horizontal cube axis, in (-pi/4, pi/4] (an upright cube's is defined
    modulo pi/2)."""
    upright: bool
    """One cube axis within UPRIGHT_TILT of the vertical: the cube rests on a face."""
    tilt: float
    """Angle of the cube's most vertical axis from the vertical."""
    frame: Array
    """The cube as a MatRoL frame [x y z qw qx qy qz]: pos, and the rotation Rz(yaw)
    (matrol.geometry.pose.pose_to_frame)."""
    faces: int
    """Faces of the cube the scan saw."""

    def __repr__(self) -> str:
        x, y, z = (float(v) for v in self.pos)
        how = "upright" if self.upright else f"tilted {math.degrees(self.tilt):.0f} deg"
        return (
            f"SeenCube({self.letter!r}, pos=[{x:.3f} {y:.3f} {z:.3f}], "
            f"yaw={math.degrees(self.yaw):.1f} deg, {how}, faces={self.faces})"
        )


@dataclass(slots=True)
class _FacePose:
    """One pose of a detected face, in the base frame."""

    R: Array
    """The marker's rotation."""
    p: Array
    """The marker's centre."""
    centre: Array
    """The cube centre it implies, along its own normal."""


@dataclass(slots=True)
class _Sighting:
    letter: str
    options: list[_FacePose]
    """The table prior's pose first, and the ambiguity's other when the image allowed it."""
    weight: float
    """Image area (px^2) times cos^2 of the viewing angle (module docstring)."""


def wrap_quarter(angle: float) -> float:
    """`angle` modulo pi/2, in (-pi/4, pi/4]."""
    return angle - (math.pi / 2) * math.ceil(angle / (math.pi / 2) - 0.5)


def scan_cubes(
    gray: NDArray[np.uint8],
    detector: MarkerDetector,
    T_cam: Array,
    cube_size: float,
    letter_of: Callable[[int], str | None],
) -> list[SeenCube]:
    """The cubes in one grey image taken by a camera at T_cam (4x4, base frame), sorted
    by letter, then x, then y. `letter_of` maps a marker id to its letter (None: not a
    cube's marker, ignored)."""
    R_cam, p_cam = T_cam[:3, :3], T_cam[:3, 3]
    cost = table_face_cost(R_cam.T @ _UP)
    half = 0.5 * cube_size
    sightings: list[_Sighting] = []
    for marker, corners in detector.detect_list(gray):
        letter = letter_of(marker)
        if letter is None:
            continue
        c = _refined(gray, corners)
        if detector.cell_margin(gray, c, marker) < MIN_CELL_MARGIN:
            continue
        options, weight = [], 0.0
        for pose in detector.solutions(marker, c, cost):
            cos_view = -float(pose.R[:, 2] @ pose.t) / float(np.linalg.norm(pose.t))
            if cos_view <= 0.0:  # facing away from the camera: not a real pose
                continue
            R = R_cam @ pose.R
            p = R_cam @ pose.t + p_cam
            options.append(_FacePose(R, p, p - half * R[:, 2]))
            weight = weight or polygon_area(c) * cos_view**2
        if options:
            sightings.append(_Sighting(letter, options, weight))
    sightings.sort(key=lambda s: -s.weight)
    radius = MERGE_RADIUS_EDGES * cube_size
    groups: list[list[_Sighting]] = []
    for s in sightings:
        for g in groups:
            if g[0].letter == s.letter and _near(g, s, radius):
                g.append(s)
                break
        else:
            groups.append([s])
    cubes = [_merge(g, half) for g in groups]
    cubes.sort(key=lambda c: (c.letter, float(c.pos[0]), float(c.pos[1])))
    return cubes


def _near(group: list[_Sighting], s: _Sighting, radius: float) -> bool:
    """Whether some pose of `s` puts its cube's centre within `radius` of one of the
    group's."""
    return any(
        float(np.linalg.norm(a.centre - b.centre)) < radius
        for g in group
        for a in g.options
        for b in s.options
    )


def _refined(gray: NDArray[np.uint8], corners: Array) -> Array:
    """The corners from the border's edges (detect.refine_edges), measured twice: the
    second time with the profiles centred on the edges found the first time, which
    halved the position error on foreshortened faces. The detector's corners when the
    edges cannot be measured."""
    once = refine_edges(gray, corners, reach=EDGE_REACH_CELLS)
    if once is None:
        return corners
    twice = refine_edges(gray, once, reach=EDGE_REACH_CELLS)
    return once if twice is None else twice


def _symmetric(R_ref: Array, R: Array) -> Array:
    """R turned by the cube symmetry that brings it nearest R_ref (the largest trace)."""
    S = max(CUBE_SYMMETRIES, key=lambda S: float(np.trace(R_ref.T @ R @ S)))
    return R @ S


def _agreeing(group: list[_Sighting]) -> list[_FacePose]:
    """One pose per face: the combination whose rotations agree best, up to the cube's
    symmetries, the table prior's choices breaking ties (module docstring)."""
    if len(group) == 1:
        return [group[0].options[0]]
    pairs = [(a, b) for a in range(len(group)) for b in range(a + 1, len(group))]
    angle: dict[tuple[int, int, int, int], float] = {}
    for a, b in pairs:
        for i, A in enumerate(group[a].options):
            for j, B in enumerate(group[b].options):
                angle[a, i, b, j] = matrix_angle(A.R, _symmetric(A.R, B.R))
    best = min(
        product(*(range(len(s.options)) for s in group)),
        key=lambda ch: (sum(angle[a, ch[a], b, ch[b]] for a, b in pairs), sum(ch)),
    )
    return [s.options[i] for s, i in zip(group, best, strict=True)]


def _merge(group: list[_Sighting], half: float) -> SeenCube:
    """One cube from the sightings of its faces, the heaviest first (module docstring)."""
    from matrol.geometry.pose import pose_to_frame

    faces = _agreeing(group)
    w = np.array([s.weight for s in group])
    R0 = faces[0].R
    mean = sum((wi * _symmetric(R0, f.R) for wi, f in zip(w, faces, strict=True)), np.zeros((3, 3)))
    U, _, Vt = np.linalg.svd(mean)
    R = U @ np.diag([1.0, 1.0, float(np.linalg.det(U @ Vt))]) @ Vt
    k = int(np.argmax(np.abs(R[2])))
    tilt = math.acos(min(1.0, abs(float(R[2, k]))))
    a = R[:, (k + 1) % 3]
    yaw = wrap_quarter(math.atan2(float(a[1]), float(a[0])))
    upright = tilt < UPRIGHT_TILT
    if upright:
        c, s = math.cos(yaw), math.sin(yaw)
        axes = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        centres = []
        for f in faces:
            d = axes.T @ f.R[:, 2]  # the measured normal in the cube's axes
            j = int(np.argmax(np.abs(d)))
            centres.append(f.p - half * math.copysign(1.0, float(d[j])) * axes[:, j])
    else:
        centres = [f.centre for f in faces]
    pos = (w @ np.array(centres)) / float(w.sum())
    pose = np.array([*pos, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    return SeenCube(group[0].letter, pos, yaw, upright, tilt, pose_to_frame(pose), len(group))
