r"""A synthetic pinhole camera for planar marker faces: tests and benchmarks without MuJoCo.

A face is a square of side F lying in its own x-y plane (z out of the face), its
texture an S x S image whose pixel centre (i, j) sits at X = (i + 1/2) F/S - F/2,
Y = F/2 - (j + 1/2) F/S. A face at pose T = [R | t] in the camera frame images through
the homography

    H = K [r1 r2 t] A,   A = [[F/S, 0, F/(2S) - F/2], [0, -F/S, F/2 - F/(2S)], [0, 0, 1]],

which cv2.warpPerspective applies. The texture is first resampled (INTER_AREA) to about
the size it will have in the image, so the warp never minifies much (no aliasing).
Faces turned away from the camera are culled; nearer faces are drawn last.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from matrol.vision.detect import CameraIntrinsics

Array = NDArray[np.float64]


def render_faces(
    intrinsics: CameraIntrinsics,
    faces: list[tuple[Array, NDArray[np.uint8], float]],
    background: int = 110,
) -> NDArray[np.uint8]:
    """Grey image of (T_camera_face 4x4, texture, side m) faces on a uniform background."""
    import cv2

    W, Hh = intrinsics.width, intrinsics.height
    img = np.full((Hh, W), background, np.uint8)
    K = intrinsics.K
    visible = []
    for T, tex, side in faces:
        T = np.asarray(T, dtype=float)
        R, t = T[:3, :3], T[:3, 3]
        if t[2] <= 0.0 or float(R[:, 2] @ t) >= 0.0:  # behind, or facing away
            continue
        visible.append((float(t[2]), R, t, tex, side))
    corners = np.array([[-0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, -0.5, 0.0]])
    for _, R, t, tex, side in sorted(visible, key=lambda f: -f[0]):
        pts = (side * corners) @ R.T + t
        if np.any(pts[:, 2] <= 1e-3):  # partly behind the camera: skip rather than fold
            continue
        size_px = intrinsics.fx * side / t[2]
        S = int(min(tex.shape[0], max(16, 2 ** int(np.ceil(np.log2(max(size_px, 1.0)))))))
        small = tex if tex.shape[0] == S else cv2.resize(tex, (S, S), interpolation=cv2.INTER_AREA)
        a = side / S
        A = np.array([[a, 0.0, 0.5 * a - 0.5 * side], [0.0, -a, 0.5 * side - 0.5 * a], [0, 0, 1]])
        H = K @ np.column_stack((R[:, 0], R[:, 1], t)) @ A
        # Warp, then keep only the face's own polygon: beyond it the homography's inverse
        # folds through the vanishing line and would paint the texture where it is not.
        warped = cv2.warpPerspective(small, H, (W, Hh), flags=cv2.INTER_LINEAR,
                                     borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        mask = np.zeros((Hh, W), np.uint8)
        uv = intrinsics.project(pts)
        cv2.fillConvexPoly(mask, np.round(uv * 16).astype(np.int32), 255, cv2.LINE_AA, 4)
        np.copyto(img, warped, where=mask > 127)
    return img


def cube_faces(cube: Array, marker_id: int, side: float):
    """The six (T_world_face, texture, side) faces of a marker cube at 4x4 pose `cube`,
    laid out as matrol.robots.markers describes (the same marker on every face)."""
    from matrol.robots import markers

    tex = markers.marker_image(marker_id, 384)
    return [(cube @ markers.marker_in_cube(f, side), tex, side) for f in markers.FACES]


class SyntheticCamera:
    """A wrist camera for the kinematic backend: renders world faces from the TCP pose.

    `mount` is what the tracker is told (the nominal camera pose in the TCP frame);
    `true_mount` where the camera really is (defaults to the nominal one)."""

    def __init__(self, intrinsics, mount, tcp_pose, faces, true_mount=None, background=110):
        self.intrinsics = intrinsics
        self.mount = np.asarray(mount, dtype=float)
        self.true_mount = self.mount if true_mount is None else np.asarray(true_mount, float)
        self._tcp_pose = tcp_pose
        self.faces = faces
        self.background = background

    def capture(self) -> NDArray[np.uint8]:
        from matrol.geometry.pose import pose_to_matrix, transform_inverse

        T_cam_inv = transform_inverse(pose_to_matrix(self._tcp_pose()) @ self.true_mount)
        faces = [(T_cam_inv @ T, tex, side) for T, tex, side in self.faces]
        return render_faces(self.intrinsics, faces, self.background)
