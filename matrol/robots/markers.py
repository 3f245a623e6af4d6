"""Letter-cube textures: one ArUco marker (DICT_4X4_50) per letter, on all six faces.

The letter -> marker map is fixed: A..Z are ids 0..25 of cv2.aruco.DICT_4X4_50, in order
(A = 0, B = 1, ..., Z = 25); `marker_id` rejects anything else. Textures are generated
here with cv2.aruco at scene-build time and handed to MuJoCo in memory (MjSpec.assets),
so nothing is downloaded or written to disk.

A face image is white with the marker centred, the marker side being MARKER_FRACTION of
the face side: a white margin of (1 - 0.75) / 2 = 12.5 % of the face on every side, the
quiet zone the detector needs to find the marker's black border.

Marker frames on the cube (OpenCV's marker convention: origin at the marker centre, x from
corner 0 to corner 1, y from corner 3 to corner 0 — "up" in the printed image — and z out
of the face). In cube coordinates, with the cube resting on its -z face:

    face   normal z_m   x_m    y_m
    +z     +z           +x     +y       top
    -z     -z           +x     -y       bottom
    +x     +x           +y     +z       sides: marker "up" is cube +z
    -x     -x           -y     +z
    +y     +y           -x     +z
    -y     -y           +x     +z

so a marker's pose in the cube frame is R = [x_m y_m z_m], p = (side / 2) z_m
(`marker_in_cube`). MuJoCo's cube texture maps its six files (right, left, up, down, front,
back) onto the geom's +x, -x, +y, -y, +z, -z faces, each with its own in-plane rotation;
`_FACE_TURNS` undoes those so every face shows the table above.
tests/robots/test_scene.py renders each face and checks the detected corners against it.
"""

from __future__ import annotations

import string

import numpy as np
from numpy.typing import NDArray

DICTIONARY = "DICT_4X4_50"
MARKER_FRACTION = 0.75
"""Marker side over face side."""
FACE_PIXELS = 192
"""Texture resolution of one face (the marker then has 24 px per cell)."""

LETTER_IDS: dict[str, int] = {c: i for i, c in enumerate(string.ascii_uppercase)}
"""The documented letter -> ArUco id map (DICT_4X4_50)."""

FACES = ("+x", "-x", "+y", "-y", "+z", "-z")
"""Order of MuJoCo's cube-texture files (fileright, fileleft, fileup, filedown, filefront,
fileback)."""

_FACE_AXES: dict[str, tuple[tuple[int, int, int], tuple[int, int, int]]] = {
    # face: (x_m, y_m) in cube coordinates; z_m = x_m x y_m is the outward normal.
    "+z": ((1, 0, 0), (0, 1, 0)),
    "-z": ((1, 0, 0), (0, -1, 0)),
    "+x": ((0, 1, 0), (0, 0, 1)),
    "-x": ((0, -1, 0), (0, 0, 1)),
    "+y": ((-1, 0, 0), (0, 0, 1)),
    "-y": ((1, 0, 0), (0, 0, 1)),
}

# Per face: np.rot90(upright marker image, k) makes MuJoCo's cube mapping show the marker
# as _FACE_AXES says (no face is mirrored). Found by rendering each face from outside;
# tests/robots/test_scene.py keeps it true.
_FACE_TURNS: dict[str, int] = {"+x": 1, "-x": 3, "+y": 2, "-y": 0, "+z": 0, "-z": 2}


def marker_id(letter: str) -> int:
    """The ArUco id of a letter's cube (DICT_4X4_50); ValueError if it has none."""
    key = letter.upper() if len(letter) == 1 else letter
    if key not in LETTER_IDS:
        raise ValueError(f"no marker for {letter!r}: cube letters are A to Z")
    return LETTER_IDS[key]


def letter_of(marker: int) -> str | None:
    """The letter whose cube carries marker id `marker`, or None."""
    return string.ascii_uppercase[marker] if 0 <= marker < len(string.ascii_uppercase) else None


def marker_in_cube(face: str, side: float) -> NDArray[np.float64]:
    """4x4 pose of the marker on `face` in the frame of a cube of edge `side` (m)."""
    x, y = (np.array(v, dtype=float) for v in _FACE_AXES[face])
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, :3] = np.column_stack((x, y, z))
    T[:3, 3] = 0.5 * side * z
    return T


def marker_image(mid: int, pixels: int = FACE_PIXELS) -> NDArray[np.uint8]:
    """A face image (pixels x pixels, grey): the upright marker on a white margin."""
    import cv2

    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, DICTIONARY))
    side = int(round(pixels * MARKER_FRACTION))
    face = np.full((pixels, pixels), 255, np.uint8)
    o = (pixels - side) // 2
    face[o : o + side, o : o + side] = cv2.aruco.generateImageMarker(dictionary, mid, side)
    return face


def face_pngs(letter: str, pixels: int = FACE_PIXELS) -> list[bytes]:
    """PNG files for the six faces of `letter`'s cube, in FACES (MuJoCo cubefiles) order."""
    import cv2

    upright = marker_image(marker_id(letter), pixels)
    files = []
    for face in FACES:
        img = np.ascontiguousarray(np.rot90(upright, _FACE_TURNS[face]))
        ok, buf = cv2.imencode(".png", img)
        if not ok:  # cv2 reports encoder failures by return value only
            raise RuntimeError("PNG encoding of a marker face failed")
        files.append(buf.tobytes())
    return files
