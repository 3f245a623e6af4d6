r"""Outcome scoring: did a run put the cubes where its task says, measured on ground truth.

The benchmarks, the tests, and later the teaching labs and batch runs judge a run with
these functions, so that "released at FRAME 2" or "the word is composed" means one thing
everywhere. Each takes what a run leaves behind and returns a frozen dataclass with the
measured errors and `ok`; a cube that is not there scores as missing (infinite errors,
`ok` False, a `why` that names it), never as an exception.

**Input.** `objects` is the run report's "objects" entry: {cube key: MatRoL frame
[x y z qw qx qy qz]} as a program writes frames (the key is the letter, then A_2, A_3,
... for repeats: matrol.robots.scene.cube_keys). A frame's rotation block is R(q)^T
(matrol.geometry.pose), so each is turned into the cube's pose with `frame_to_pose` before
anything is measured; its position is the cube's centre. `bystander_shift` reads
positions only, which frames and poses share, so it takes either.

**Measures** (base frame, z up, m and deg). For a cube with rotation R (its pose):

- tilt: the angle between the cube's z axis and the vertical, either way up,
  atan2(|(R_02, R_12)|, |R_22|) in [0, 90] (a cube carries a marker on every face, so
  upside down is upright);
- yaw: the RPY yaw atan2(R_10, R_00) (`matrix_to_rpy`); against a target yaw its error is
  taken modulo a quarter turn, |((yaw - target + 45) mod 90) - 45| in [0, 45]: a cube's
  footprint and its four side markers look the same after 90 deg;
- position: the horizontal distance |(x, y) - (x_t, y_t)| of the centre to the target.

Constants come from the scene (matrol.robots.scene): the listing's release frame
LISTING_FRAME_2, the slot row `slot_centres(n)` on x = SLOT_ROW_X at SLOT_PITCH, slot yaw 0
(compose_word.mrl's frame_rpy(x, y, 0.325, 0, 0, 0)).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from matrol.geometry.pose import frame_to_pose
from matrol.geometry.rotations import matrix_to_rpy, quat_to_matrix
from matrol.robots import scene

Array = NDArray[np.float64]
Objects = Mapping[str, ArrayLike]
"""{cube key: MatRoL frame [x y z qw qx qy qz]}, the run report's "objects"."""

RELEASE_TOL = 0.015
"""m: the listing's cube A counts as released at FRAME 2 when its centre lies within this
horizontal distance of FRAME 2's position."""
UPRIGHT_TOL_DEG = 10.0
"""deg: a cube is upright when its z axis is within this angle of the vertical."""
SLOT_POS_TOL = 0.01
"""m: a cube is in its slot when its centre lies within this horizontal distance of it."""
SLOT_YAW_TOL_DEG = 10.0
"""deg: ... and its yaw within this of the slot's (0), modulo a quarter turn."""
STEADY_WINDOW_S = 1.0
"""s: a servo episode's steady-state errors are the medians over its last second."""
STEADY_POS_TOL = 0.001
"""m: a servo episode has settled when its steady position error is below this ..."""
STEADY_ORI_TOL = math.radians(1.0)
"""rad: ... and its steady orientation error below this."""


# --- one cube -------------------------------------------------------------------------


def cube_pose(objects: Objects, key: str) -> Array | None:
    """The pose [x y z qw qx qy qz] of cube `key` from its frame in `objects` (None when the
    key is absent)."""
    frame = objects.get(key)
    return None if frame is None else frame_to_pose(frame)


def tilt_deg(pose: ArrayLike) -> float:
    """Angle in deg, 0..90, between the z axis of the pose's rotation and the vertical,
    either way up: atan2(|(R_02, R_12)|, |R_22|)."""
    R = quat_to_matrix(np.asarray(pose, dtype=float)[3:])
    return math.degrees(math.atan2(math.hypot(R[0, 2], R[1, 2]), abs(R[2, 2])))


def yaw_deg(pose: ArrayLike) -> float:
    """The pose's roll-pitch-yaw yaw in deg, -180..180: atan2(R_10, R_00)."""
    return math.degrees(matrix_to_rpy(quat_to_matrix(np.asarray(pose, dtype=float)[3:]))[2])


def quarter_turn_deg(angle: float) -> float:
    """|angle| modulo a quarter turn, in deg: |((angle + 45) mod 90) - 45|, 0..45."""
    return abs((angle + 45.0) % 90.0 - 45.0)


def horizontal_distance(position: ArrayLike, target: ArrayLike) -> float:
    """|(x, y) - (x_t, y_t)| in m (only the first two coordinates of each are read)."""
    p, t = np.asarray(position, dtype=float), np.asarray(target, dtype=float)
    return math.hypot(float(p[0] - t[0]), float(p[1] - t[1]))


def _letter(key: str) -> str:
    """The letter of a cube key (A, A_2, ...)."""
    return key.split("_")[0]


# --- the listing: cube A released at FRAME 2 -------------------------------------------


@dataclass(frozen=True)
class Release:
    """Where the listing left its cube, against FRAME 2 (`listing_release`)."""

    key: str
    """The cube scored ("A")."""
    position: tuple[float, float, float] | None
    """Its centre, m (None: it is not in the objects)."""
    err_m: float
    """Horizontal distance of its centre to FRAME 2's position, m (inf when missing)."""
    tilt_deg: float
    """Its z axis from the vertical, deg (inf when missing)."""
    tol_m: float = RELEASE_TOL
    upright_tol_deg: float = UPRIGHT_TOL_DEG

    @property
    def ok(self) -> bool:
        """Present, err_m < tol_m and tilt_deg < upright_tol_deg."""
        return self.err_m < self.tol_m and self.tilt_deg < self.upright_tol_deg

    @property
    def why(self) -> str:
        """What failed, in words ("" when ok)."""
        if self.position is None:
            return f"cube {self.key} is not among the objects"
        if self.ok:
            return ""
        at = [round(v, 3) for v in self.position]
        err_mm, tol_mm = self.err_m * 1000, self.tol_m * 1000
        return (
            f"{self.key} at {at}: {err_mm:.1f} mm from FRAME 2 (< {tol_mm:g}), "
            f"tilted {self.tilt_deg:.1f} deg (< {self.upright_tol_deg:g})"
        )


def listing_release(
    objects: Objects,
    key: str = "A",
    frame: ArrayLike = scene.LISTING_FRAME_2,
    tol: float = RELEASE_TOL,
    upright_tol_deg: float = UPRIGHT_TOL_DEG,
) -> Release:
    """programs/visual_servo.mrl's outcome: cube `key` released at FRAME 2.

    Measured: the horizontal distance from the cube's centre to the position of `frame`
    (the listing's FRAME 2, scene.LISTING_FRAME_2, a MatRoL frame) and the cube's tilt
    from upright. ok when the distance is below `tol` (1.5 cm) and the tilt below
    `upright_tol_deg` (10 deg). The run's own status is not part of it."""
    pose = cube_pose(objects, key)
    if pose is None:
        return Release(key, None, math.inf, math.inf, tol, upright_tol_deg)
    target = np.asarray(frame, dtype=float)[:3]
    position = (float(pose[0]), float(pose[1]), float(pose[2]))
    return Release(
        key, position, horizontal_distance(pose, target), tilt_deg(pose), tol, upright_tol_deg
    )


# --- the word row ------------------------------------------------------------------------


@dataclass(frozen=True)
class SlotScore:
    """One slot of the word row and the cube matched to it."""

    index: int
    """0-based position in the word (slot_centres order: -y to +y)."""
    letter: str
    target: tuple[float, float]
    """The slot's (x, y), m."""
    key: str | None
    """The cube matched to it (None: no cube of that letter was left to match)."""
    pos_err_m: float
    """Horizontal distance of the cube's centre to the slot, m (inf when no cube)."""
    yaw_err_deg: float
    """The cube's yaw from the slot's (0), modulo a quarter turn, deg (inf when no cube)."""
    tilt_deg: float
    """The cube's z axis from the vertical, deg (inf when no cube)."""

    @property
    def ok(self) -> bool:
        """pos_err_m < SLOT_POS_TOL, yaw_err_deg < SLOT_YAW_TOL_DEG, tilt_deg < UPRIGHT_TOL_DEG."""
        return (
            self.pos_err_m < SLOT_POS_TOL
            and self.yaw_err_deg < SLOT_YAW_TOL_DEG
            and self.tilt_deg < UPRIGHT_TOL_DEG
        )

    @property
    def errors(self) -> tuple[float, float, float]:
        """(pos_err_m, yaw_err_deg, tilt_deg)."""
        return (self.pos_err_m, self.yaw_err_deg, self.tilt_deg)


@dataclass(frozen=True)
class WordRow:
    """How well the slot row spells a word (`word_row`)."""

    word: str
    slots: tuple[SlotScore, ...]
    """One per letter of the word, in its order."""
    used: frozenset[str]
    """Keys of the cubes matched to slots (the others are bystanders)."""

    @property
    def ok(self) -> bool:
        """Every slot holds a cube of its letter within the tolerances (SlotScore.ok)."""
        return all(s.ok for s in self.slots)

    @property
    def errors(self) -> list[tuple[float, float, float]]:
        """[(pos_err_m, yaw_err_deg, tilt_deg)] per slot, in the word's order."""
        return [s.errors for s in self.slots]

    @property
    def missing(self) -> str:
        """The word's letters for which no cube was there to match, in the word's order."""
        return "".join(s.letter for s in self.slots if s.key is None)

    @property
    def max_pos_err_m(self) -> float:
        return max(s.pos_err_m for s in self.slots)

    @property
    def max_yaw_err_deg(self) -> float:
        return max(s.yaw_err_deg for s in self.slots)

    @property
    def why(self) -> str:
        """The failing slots, in words ("" when ok)."""
        if self.ok:
            return ""
        parts = []
        for s in self.slots:
            if s.key is None:
                parts.append(f"slot {s.index + 1} ({s.letter}): no cube {s.letter}")
            elif not s.ok:
                parts.append(
                    f"slot {s.index + 1} ({s.letter}): {s.key} {s.pos_err_m * 1000:.1f} mm, "
                    f"yaw {s.yaw_err_deg:.1f} deg, tilt {s.tilt_deg:.1f} deg"
                )
        return "; ".join(parts)


def word_row(word: str, objects: Objects) -> WordRow:
    """programs/compose_word.mrl's outcome: the slot row (scene.slot_centres(len(word)),
    yaw 0) holds a cube of each letter of `word` (upper-cased), in order.

    Per slot, measured on the cube matched to it: the horizontal distance of its centre to
    the slot, its yaw error modulo a quarter turn, its tilt. Cubes of a repeated letter are
    matched to that letter's slots by the nearest assignment: the one, among all of them,
    with the least sum of horizontal distances (ties: the first in `objects`' order). A
    letter with fewer cubes than slots leaves the slots it cannot fill with no cube
    (infinite errors). ok when every slot's distance is below SLOT_POS_TOL (1 cm), its yaw
    error below SLOT_YAW_TOL_DEG (10 deg) and its tilt below UPRIGHT_TOL_DEG (10 deg).
    ValueError for a word the row cannot hold (1 to SLOT_ROW_MAX letters)."""
    word = word.upper()
    centres = scene.slot_centres(len(word))
    poses = {key: frame_to_pose(frame) for key, frame in objects.items()}
    scores: dict[int, SlotScore] = {}
    used: set[str] = set()
    for letter in sorted(set(word)):
        slots = [i for i, c in enumerate(word) if c == letter]
        keys: list[str | None] = [k for k in poses if _letter(k) == letter]
        keys += [None] * max(0, len(slots) - len(keys))
        best: tuple[float, tuple[str | None, ...]] | None = None
        for chosen in itertools.permutations(keys, len(slots)):
            total = sum(
                horizontal_distance(poses[k], centres[i])
                for k, i in zip(chosen, slots, strict=True)
                if k is not None
            )
            if best is None or total < best[0]:
                best = (total, chosen)
        assert best is not None  # keys has at least len(slots) entries
        for key, i in zip(best[1], slots, strict=True):
            target = (float(centres[i][0]), float(centres[i][1]))
            if key is None:
                scores[i] = SlotScore(i, letter, target, None, math.inf, math.inf, math.inf)
                continue
            pose = poses[key]
            scores[i] = SlotScore(
                i,
                letter,
                target,
                key,
                horizontal_distance(pose, centres[i]),
                quarter_turn_deg(yaw_deg(pose)),
                tilt_deg(pose),
            )
            used.add(key)
    return WordRow(word, tuple(scores[i] for i in range(len(word))), frozenset(used))


# --- bystanders ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Shift:
    """How far cubes moved between two snapshots (`bystander_shift`)."""

    per_cube: tuple[tuple[str, float], ...]
    """(key, horizontal displacement m) for each cube scored, in the start's order; inf
    for a cube missing at the end."""

    @property
    def max_m(self) -> float:
        """The largest displacement, m; 0 when no cube was scored."""
        return max((d for _, d in self.per_cube), default=0.0)

    @property
    def key(self) -> str | None:
        """The cube that moved most (None when no cube was scored)."""
        if not self.per_cube:
            return None
        return max(self.per_cube, key=lambda kd: kd[1])[0]


def bystander_shift(start: Objects, end: Objects, used: Iterable[str] = ()) -> Shift:
    """How far a run pushed the cubes it was not asked to move: for each key of `start`
    not in `used`, the horizontal distance between its centre in `start` and in `end`
    ({key: frame or pose}: only the position is read). A cube absent from `end` counts
    as moved infinitely far."""
    skip = set(used)
    out = []
    for key, before in start.items():
        if key in skip:
            continue
        after = end.get(key)
        out.append((key, math.inf if after is None else horizontal_distance(after, before)))
    return Shift(tuple(out))


# --- servo episodes against ground truth -------------------------------------------------


class ServoSeries(Protocol):
    """A servo episode's ground-truth error series, as matrol.vision.session.Episode has it:
    sample times (s), position (m) and orientation (rad) errors, and its end time."""

    t: Sequence[float]
    pos_err: Sequence[float]
    ori_err: Sequence[float]
    t_end: float


@dataclass(frozen=True)
class ServoSteady:
    """A servo episode's steady-state errors (`servo_steady`)."""

    pos_err_m: float | None
    """Median ground-truth position error over the window, m (None: no samples)."""
    ori_err_rad: float | None
    """Median ground-truth orientation error over the window, rad (None: no samples)."""
    samples: int = 0

    @property
    def ok(self) -> bool:
        """Settled: pos_err_m < STEADY_POS_TOL (1 mm) and ori_err_rad < STEADY_ORI_TOL
        (1 deg); False without samples."""
        return (
            self.pos_err_m is not None
            and self.ori_err_rad is not None
            and self.pos_err_m < STEADY_POS_TOL
            and self.ori_err_rad < STEADY_ORI_TOL
        )


def servo_steady(episode: ServoSeries, window: float = STEADY_WINDOW_S) -> ServoSteady:
    """The medians of an episode's ground-truth position and orientation errors over its
    last `window` seconds (samples with t_end - window <= t <= t_end)."""
    t = np.asarray(episode.t, dtype=float)
    sel = (t >= episode.t_end - window) & (t <= episode.t_end + 1e-9)
    if not np.any(sel):
        return ServoSteady(None, None, 0)
    pos = float(np.median(np.asarray(episode.pos_err, dtype=float)[sel]))
    ori = float(np.median(np.asarray(episode.ori_err, dtype=float)[sel]))
    return ServoSteady(pos, ori, int(sel.sum()))


def servo_reached(summary: Mapping[str, object] | None) -> bool:
    """An episode reached its goal: from some time to its end the ground-truth error stayed
    within 5 mm and 6 deg, i.e. its run-report summary (the report's "servo" entry) has a
    t_5mm_6deg that is not null."""
    return summary is not None and summary.get("t_5mm_6deg") is not None
