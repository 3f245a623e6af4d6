r"""Square-marker detection and pose: image -> ArUco corners -> T_cm, the marker in the camera.

Camera model: an ideal pinhole (no distortion, which is what the simulator renders),
OpenCV's camera frame (x right, y down, z along the optical axis), pixel centres at
integer coordinates:

    [u v 1]^T ~ K [R | t] [X Y Z 1]^T,   K = [[fx 0 cx], [0 fy cy], [0 0 1]].

Marker frame (OpenCV's ArUco convention): origin at the marker centre, x to the
marker's right, y up, z out of the face toward the viewer. A marker seen head-on and
upright has R = diag(1, -1, -1) in the camera frame. The corners come in the order
top-left, top-right, bottom-right, bottom-left, i.e. the object points
(-s/2, s/2), (s/2, s/2), (s/2, -s/2), (-s/2, -s/2) for a marker of side s, which is
what SOLVEPNP_IPPE_SQUARE requires.

Corners (`refine_edges`). OpenCV's subpixel refinement (cornerSubPix on each corner) is
biased on these markers by 0.15 to 0.2 px, inward along one image axis only: the corner
window also sees the data cells next to the border. Near a frontal view that small
anisotropy reads as a tilt (0.2 px of it is 0.5 deg at the servo's goal view, 3.7 deg
straight on axis), so the corners are re-measured from the four outer edges of the black
border instead: along each edge, between 15 % and 85 % of its length, an intensity
profile across the edge is read (bilinear, 0.25 px steps, half a cell each side), and the
edge's position is where a step with the profile's own black and white levels has the
same area,

    x_e = s_max - sum_s (I(s) - I_black) / (I_white - I_black) ds,

which is unbiased for any symmetric blur and averages the noise along the edge; a line
is fitted (total least squares) through each edge's points and the corners are the
lines' intersections. On MuJoCo renders this brings the tilt bias at the goal view from
1.3 deg to 0.2 deg and the depth bias from 0.8 mm to under 0.1 mm.

Pose (`MarkerDetector.pose`): cv2.solvePnPGeneric with SOLVEPNP_IPPE_SQUARE returns the
two poses of the planar-square ambiguity, the second the first's mirror image about
the line of sight (the ray to the marker centre). Both are checked, since OpenCV 5.1
can report success with NaN entries or a wrong pose for an exactly fronto-parallel
square: a solution counts only if it is finite, in front of the camera and reprojects
the corners within `max_reproj_px` (RMS, recomputed here rather than trusting the
returned error). If neither does, SOLVEPNP_IPPE (general planar, also two solutions)
and then SOLVEPNP_ITERATIVE are tried.

Ambiguity (`choose_solution`): far from a frontal view the wrong solution reprojects
visibly worse and is rejected by its error. Near a frontal view the two merge in the
image: their reprojection errors are equal up to noise, and picking by error alone
flips between them from frame to frame (the orientation chatter near the identity
that Nemec 2010 reports, about 6 deg with ARToolKit). Then the solution whose rotation
is nearer a prior (the tracker's prediction: the previous selected pose carried through
the camera's own motion) is taken, so the estimate stays on one branch.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from matrol.geometry.rotations import matrix_angle

Array = NDArray[np.float64]

AMBIGUITY_RATIO = 1.5
"""The worse IPPE solution is rejected outright when its RMS reprojection error exceeds
this factor times the better one's (plus AMBIGUITY_SLACK_PX); otherwise the prior decides."""
AMBIGUITY_SLACK_PX = 0.3
"""Reprojection-error margin (px) within which two solutions count as indistinguishable.
On a 30 px marker seen from the observation pose with camera noise, the wrong solution
(its normal 30 deg off) fitted the corners at 0.11 px and the right one at 0.30 px: the
image cannot decide there, the prior must."""


MIN_MARKER_DISTANCE_RATE = 0.05


def _cell_points() -> NDArray[np.float32]:
    """Points (1, 8 * 8 * 9, 2) in cell coordinates (x, y in [0, 8], the marker's 6 x 6
    cells from 1 to 7): per cell of an 8 x 8 grid, row by row, a 3 x 3 pattern at its
    centre +- 0.2 cell."""
    off = np.array([-0.2, 0.0, 0.2])
    gy, gx, oy, ox = np.meshgrid(np.arange(8) + 0.5, np.arange(8) + 0.5, off, off, indexing="ij")
    pts = np.stack((gx.ravel() + ox.ravel(), gy.ravel() + oy.ravel()), axis=1)
    return np.ascontiguousarray(pts[None], dtype=np.float32)


_CELL_POINTS = _cell_points()


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a width x height image (no distortion)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> CameraIntrinsics:
        """A MuJoCo-style camera: square pixels, fy = (H/2) / tan(fovy/2), the principal
        point at the image centre (pixel centres at integers, so (W-1)/2, (H-1)/2)."""
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(width, height, f, f, 0.5 * (width - 1), 0.5 * (height - 1))

    @property
    def K(self) -> Array:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def project(self, points_cam: Array) -> Array:
        """Pixel coordinates (N, 2) of camera-frame points (N, 3) with z > 0."""
        p = np.asarray(points_cam, dtype=float)
        return np.column_stack(
            (self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy)
        )


@dataclass(frozen=True, slots=True)
class MarkerPose:
    """One marker's pose in the camera frame, with how it was obtained."""

    marker_id: int
    R: Array
    """Rotation marker -> camera (3, 3)."""
    t: Array
    """Marker centre in the camera frame (3,), m."""
    error_px: float
    """RMS reprojection error of the four corners, px."""
    alt_error_px: float
    """The other ambiguity solution's RMS error (inf when there was none or it was invalid)."""
    ambiguous: bool
    """Both solutions fitted the corners equally well: the prior chose."""
    method: str
    """"ippe_square", "ippe" or "iterative" (the fall-backs)."""
    corners: Array
    """Detected corners (4, 2), px."""

    @property
    def T(self) -> Array:
        T = np.eye(4)
        T[:3, :3] = self.R
        T[:3, 3] = self.t
        return T


def polygon_area(c: Array) -> float:
    """Area of the polygon with corners c (n, 2), px^2 (the shoelace formula)."""
    x, y = c[:, 0], c[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def refine_edges(
    gray: NDArray[np.uint8],
    corners: Array,
    cells: int = 6,
    samples: int = 16,
    span: float = 0.15,
    step: float = 0.25,
    reach: float = 0.45,
) -> Array | None:
    """Corners (4, 2) re-measured from the border's outer edges (module docstring); None
    when an edge has too few usable profiles (occluded, off the image, no contrast).
    `cells` is the marker's side in cells, border included (6 for a 4x4 marker); each
    profile reaches `reach` cells (at least 1.5 px) to either side of the edge."""
    import cv2

    c = np.asarray(corners, dtype=float)
    d = np.roll(c, -1, axis=0) - c
    length = np.hypot(d[:, 0], d[:, 1])
    if float(length.min()) < 4.0:
        return None
    d /= length[:, None]
    n = np.column_stack((d[:, 1], -d[:, 0]))  # the normal pointing out of the marker
    n[np.sum(n * (c - c.mean(axis=0)), axis=1) < 0.0] *= -1.0
    half = max(1.5, reach * float(length.min()) / cells)
    s = np.arange(-half, half + 1e-9, step)
    t = np.linspace(span, 1.0 - span, samples)
    base = c[:, None, :] + (t[None, :, None] * length[:, None, None]) * d[:, None, :]
    pts = base[:, :, None, :] + s[None, None, :, None] * n[:, None, None, :]
    m = s.size
    mx = np.ascontiguousarray(pts[..., 0].reshape(4 * samples, m), dtype=np.float32)
    my = np.ascontiguousarray(pts[..., 1].reshape(4 * samples, m), dtype=np.float32)
    prof = cv2.remap(gray, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=0).astype(float).reshape(4, samples, m)  # fmt: skip
    k = max(2, m // 4)
    black = prof[:, :, :k].mean(axis=2)
    white = prof[:, :, -k:].mean(axis=2)
    contrast = white - black
    good = contrast > 20.0
    frac = (prof - black[..., None]) / np.where(good, contrast, 1.0)[..., None]
    area = np.sum(np.clip(frac[..., 1:] + frac[..., :-1], -1.0, 3.0), axis=2) * (0.5 * step)
    offset = s[-1] - area
    good &= np.abs(offset) < 0.8 * half
    edge_pts = base + offset[..., None] * n[:, None, :]
    lines = []
    for i in range(4):
        p = edge_pts[i][good[i]]
        if len(p) < 4:
            return None
        mean = p.mean(axis=0)
        _, _, vt = np.linalg.svd(p - mean)
        lines.append((mean, vt[0]))
    out = np.empty((4, 2))
    for i in range(4):  # corner i joins edge i-1 (into it) and edge i (out of it)
        (p1, d1), (p0, d0) = lines[i], lines[i - 1]
        A = np.column_stack((d1, -d0))
        if abs(np.linalg.det(A)) < 1e-6:
            return None
        x = np.linalg.solve(A, p0 - p1)
        out[i] = p1 + x[0] * d1
    if float(np.max(np.abs(out - c))) > half:  # the edges disagree with the detection
        return None
    return out


def square_object_points(side: float) -> Array:
    """The corners of a square marker of `side` m in the marker frame, IPPE_SQUARE order."""
    h = 0.5 * side
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


Prior = Callable[[Array], float] | Array | None
"""What resolves the ambiguity: a rotation to be near, or a cost of a rotation (lower is
more plausible), or nothing (then the smaller reprojection error wins)."""


def table_face_cost(up: Array) -> Callable[[Array], float]:
    """The prior for a face seen for the first time: how far the normal of a marker
    rotation (camera frame) is from horizontal or vertical, `up` being world up in the
    camera frame. A face of a cube on a table has one of those normals."""

    def cost(R: Array) -> float:
        c = min(1.0, abs(float(R[:, 2] @ up)))
        return min(math.asin(c), math.acos(c))

    return cost


def _prior_cost(prior: Prior) -> Callable[[Array], float] | None:
    if prior is None or callable(prior):
        return prior
    R_prior = np.asarray(prior, dtype=float)
    return lambda R: matrix_angle(R_prior, R)


def choose_solution(
    candidates: list[tuple[Array, Array, float]], prior: Prior = None
) -> tuple[int, bool]:
    """Index of the solution to keep among valid (R, t, rms_px) candidates, and whether
    the choice was ambiguous (decided by the prior rather than by the image)."""
    if len(candidates) == 1:
        return 0, False
    order = sorted(range(len(candidates)), key=lambda i: candidates[i][2])
    best, other = order[0], order[1]
    e_best, e_other = candidates[best][2], candidates[other][2]
    cost = _prior_cost(prior)
    if e_other > AMBIGUITY_RATIO * e_best + AMBIGUITY_SLACK_PX or cost is None:
        return best, False
    return (best if cost(candidates[best][0]) <= cost(candidates[other][0]) else other), True


class MarkerDetector:
    """ArUco detection with subpixel corners and the guarded IPPE pose of each marker.

    `dictionary` is an OpenCV predefined dictionary name ("DICT_4X4_50") or its enum
    value; `marker_length` is the side of the black square, m. Build it once: creating
    the ArucoDetector is far costlier than a detection.
    """

    def __init__(
        self,
        dictionary: str | int,
        intrinsics: CameraIntrinsics,
        marker_length: float,
        max_reproj_px: float = 2.0,
    ) -> None:
        import cv2  # only when vision is used: cv2 costs ~0.1 s to import

        self._cv2 = cv2
        aruco = cv2.aruco
        dict_id = getattr(aruco, dictionary) if isinstance(dictionary, str) else int(dictionary)
        params = aruco.DetectorParameters()
        params.cornerRefinementMethod = aruco.CORNER_REFINE_SUBPIX
        # OpenCV 5 groups candidates whose corners are within 0.125 of the perimeter and
        # keeps one: on a cube the side face and the foreshortened top face next to it
        # fall in one group and the wrong one survives. 0.05 (OpenCV 4's value) keeps both.
        params.minMarkerDistanceRate = MIN_MARKER_DISTANCE_RATE
        self._dictionary = aruco.getPredefinedDictionary(dict_id)
        self._detector = aruco.ArucoDetector(self._dictionary, params)
        self._cells: dict[int, NDArray[np.bool_]] = {}
        self.intrinsics = intrinsics
        self.marker_length = float(marker_length)
        self.max_reproj_px = float(max_reproj_px)
        self._K = intrinsics.K
        self._dist = np.zeros(5)
        self._obj = square_object_points(self.marker_length)
        # Flags by name: their values differ between OpenCV 4 and 5.
        self._ippe_square = cv2.SOLVEPNP_IPPE_SQUARE
        self._ippe = cv2.SOLVEPNP_IPPE
        self._iterative = cv2.SOLVEPNP_ITERATIVE

    def detect_list(self, gray: NDArray[np.uint8]) -> list[tuple[int, Array]]:
        """Every detection (marker id, four corners (4, 2) in px) in an 8-bit grey image;
        an id appears once per face that shows it."""
        corners, ids, _ = self._detector.detectMarkers(gray)
        if ids is None:
            return []
        return [
            (int(i), c.reshape(4, 2).astype(float))
            for i, c in zip(ids.ravel(), corners, strict=True)
        ]

    def detect(self, gray: NDArray[np.uint8]) -> dict[int, Array]:
        """Marker id -> corners (4, 2), px (the largest detection of an id seen twice)."""
        out: dict[int, Array] = {}
        for i, c in self.detect_list(gray):
            if i not in out or polygon_area(c) > polygon_area(out[i]):
                out[i] = c
        return out

    def cell_margin(self, gray: NDArray[np.uint8], corners: Array, marker_id: int) -> float:
        """How clearly the image shows marker `marker_id` in the cells that `corners` (4, 2)
        imply: the marker's 6 x 6 cells (border included) and the ring of quiet-zone cells
        around them, each read at 9 points over its middle 40 % through the homography
        of the corners. With b and w the means of the cells that should be black and
        white, a cell's margin is (v - (b + w)/2) / ((w - b)/2), sign flipped for a black
        cell: 1 is a clean cell, below 0 the wrong colour. Returns the worst cell's.

        A quad with one corner on a wrong image corner (the foreshortened top face's
        margin against the table) can still decode, with the ArUco's error correction,
        and still fit a square's pose (a wrongly tilted one, 6 cm off in depth); its
        cells near that corner then read below 0. Correct detections read above 0.5."""
        cv2 = self._cv2
        want = self._cells.get(marker_id)
        if want is None:
            want = np.ones((8, 8), bool)
            want[1:7, 1:7] = self._dictionary.generateImageMarker(marker_id, 6) > 127
            self._cells[marker_id] = want
        src = np.array([[1.0, 1.0], [7.0, 1.0], [7.0, 7.0], [1.0, 7.0]], np.float32)
        H = cv2.getPerspectiveTransform(src, np.asarray(corners, np.float32))
        pts = cv2.perspectiveTransform(_CELL_POINTS, H)[0]
        v = cv2.remap(gray, np.ascontiguousarray(pts[:, :1]), np.ascontiguousarray(pts[:, 1:]),
                      cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        v = v.astype(float).reshape(8, 8, -1).mean(axis=2)
        black, white = float(v[~want].mean()), float(v[want].mean())
        if white - black <= 0.0:
            return -1.0
        margin = (v - 0.5 * (black + white)) / (0.5 * (white - black))
        return float(np.min(np.where(want, margin, -margin)))

    def _rms(self, R: Array, t: Array, corners: Array) -> float:
        p = self._obj @ R.T + t
        if np.any(p[:, 2] <= 0.0):
            return math.inf
        uv = self.intrinsics.project(p)
        return math.sqrt(float(np.mean(np.sum((uv - corners) ** 2, axis=1))))

    def _solve(self, corners: Array, flags: int, guess=None) -> list[tuple[Array, Array, float]]:
        cv2 = self._cv2
        img = np.ascontiguousarray(corners.reshape(4, 1, 2))
        try:
            if guess is None:
                ok, rvecs, tvecs, _ = cv2.solvePnPGeneric(
                    self._obj, img, self._K, self._dist, flags=flags
                )
            else:
                rvec, tvec = guess
                ok, rvecs, tvecs, _ = cv2.solvePnPGeneric(
                    self._obj, img, self._K, self._dist, useExtrinsicGuess=True, flags=flags,
                    rvec=rvec.copy(), tvec=tvec.copy(),
                )  # fmt: skip
        except cv2.error:
            return []
        if not ok:
            return []
        out = []
        for rvec, tvec in zip(rvecs, tvecs, strict=True):
            rvec = np.asarray(rvec, dtype=float).reshape(3)
            t = np.asarray(tvec, dtype=float).reshape(3)
            if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(t))) or t[2] <= 0.0:
                continue
            R, _ = cv2.Rodrigues(rvec)
            if not np.all(np.isfinite(R)):
                continue
            err = self._rms(R, t, corners)
            if err <= self.max_reproj_px:
                out.append((R, t, err))
        return out

    def _candidates(
        self, corners: Array, prior: Prior
    ) -> tuple[list[tuple[Array, Array, float]], str]:
        """The valid (R, t, rms_px) poses of the first method that gives any, and its name."""
        cands = self._solve(corners, self._ippe_square)
        if cands:
            return cands, "ippe_square"
        cands = self._solve(corners, self._ippe)
        if cands:
            return cands, "ippe"
        guess = None
        if prior is not None and not callable(prior):
            # Start from the prior's rotation at the distance the marker's size implies.
            rvec, _ = self._cv2.Rodrigues(np.asarray(prior, dtype=float))
            centre = corners.mean(axis=0)
            side_px = float(np.mean(np.linalg.norm(corners - np.roll(corners, 1, 0), axis=1)))
            z = self.intrinsics.fx * self.marker_length / max(side_px, 1.0)
            intr = self.intrinsics
            ray = np.array([(centre[0] - intr.cx) / intr.fx, (centre[1] - intr.cy) / intr.fy, 1.0])
            guess = (rvec.reshape(3, 1), (z * ray).reshape(3, 1))
        return self._solve(corners, self._iterative, guess), "iterative"

    def candidates(self, corners: Array) -> tuple[list[tuple[Array, Array, float]], str]:
        """The valid (R, t, rms_px) poses of detected corners (4, 2) without a prior, and
        the method that gave them: what a measurement source hands the selection path
        (matrol.vision.selection), which applies the prior itself."""
        return self._candidates(np.asarray(corners, dtype=float), None)

    def pose(self, marker_id: int, corners: Array, prior: Prior = None) -> MarkerPose | None:
        """The guarded pose of one detected marker (None when no method fits the corners);
        `prior` (a predicted rotation, or a cost of one) resolves the ambiguity."""
        cands, method = self._candidates(corners, prior)
        if not cands:
            return None
        i, ambiguous = choose_solution(cands, prior)
        R, t, err = cands[i]
        alt = min((c[2] for j, c in enumerate(cands) if j != i), default=math.inf)
        return MarkerPose(marker_id, R, t, err, alt, ambiguous, method, corners)

    def solutions(self, marker_id: int, corners: Array, prior: Prior = None) -> list[MarkerPose]:
        """The poses the image allows, the one `pose` gives first: the second solution of
        the planar ambiguity only when its error could not reject it ([] when none fits)."""
        cands, method = self._candidates(corners, prior)
        if not cands:
            return []
        i, ambiguous = choose_solution(cands, prior)
        order = [i] + [j for j in range(len(cands)) if j != i] if ambiguous else [i]
        out = []
        for j in order:
            R, t, err = cands[j]
            alt = min((c[2] for k, c in enumerate(cands) if k != j), default=math.inf)
            out.append(MarkerPose(marker_id, R, t, err, alt, ambiguous, method, corners))
        return out
