r"""The simulated work cell, generated from parameters: arm, gripper, sensor, camera, cubes.

`build_scene` loads models/pa10.xml into a mujoco.MjSpec unchanged (the arm's joints,
contact excludes, keyframe and robot parameters are not copied anywhere) and adds to it:

- at the arm's `flange` site, the tool: a wrist force/torque sensor body, a palm, the
  wrist camera on a bracket and two parallel fingers on slide joints, driven together by
  one force-limited servo. The pads are centred on the arm's `tcp` site, so the TCP is the
  grasp centre; the tool length is read from pa10.xml, never restated;
- the furniture of the scene and its letter cubes (5 cm, a marker on every face):
  "default": a cube table along -x, seeded random cubes on it, and a drop shelf between
  the robot and the table; "placed": a low bench, each cube at a stated pose (blind
  picks in tests and labs); "empty": the arm alone, as on the kinematic backend; "word":
  the placed scene's bench with seeded clutter (cubes as close as 5 mm, at any yaw) beyond
  a free slot row where a program lays out a word, all seen from OBSERVATION_FRAME.

The arm's velocity servos become integrating ones (`_integrating_servos`), and the scene
sets the physics options itself (step, integrator, friction cone, sleeping).

Default scene geometry (base frame = world, z up, m). The listing's FRAME 1 =
[0 0 1.1 | 0.707 0 0.707 0] puts the TCP 1.1 m up with tool z (the approach) along -x and
tool x up; the camera looks along tool z from 45 mm above the axis, so the cubes lie ahead
(-x) and below: table top 0.88, cube centres in x -0.69..-0.62, |y| <= 0.25, 17 to 19 deg
below the camera axis (their near lower corners 22 deg; half the vertical field of view is
25 deg). FRAME 2 = [-0.393 0 0.85 | same] holds the cube out over a narrow drop shelf
between the robot and the table, top 0.812: the held cube hangs tilted by the approach's
incline (15 deg), its lowest edge 31 mm below its centre, and slides in over the shelf
with 7 mm to spare. The table is that low, and the cube region that shallow, because on
`APPRO 2 + [0.05 0 0 0 0 0]` the held cube descends toward FRAME 2 as it crosses the
table's near edge (x -0.58); the arm starts at FRAME 1 (READY_Q, the scene's posture
"frame1"). docs/scene.md has the measurements.

Scene "word" geometry (issue 5). Bench top 0.30, x 0.30..0.90, |y| <= 0.40. The slot row:
slots on x = SLOT_ROW_X = 0.40 at SLOT_PITCH = 0.07 along y, up to 6 (|y| <= 0.175), in a
strip x 0.34..0.46, |y| <= 0.25 that no scattered cube enters. The scatter region: every
footprint corner in x 0.47..0.69, |y| <= 0.25; footprints (turned squares) at least
WORD_MIN_GAP = 5 mm apart, measured exactly (`square_gap`). OBSERVATION_FRAME =
[0.605 0 0.69 0 0 1 0] is tool-down with the camera 0.419 m above the top markers (46 px
wide); the far bound of the scatter region keeps its corners out of the image corners
that the open fingers hide. Tool-down picks there need W1 65..73 deg at the grasp and
below 95 deg 20 cm above it; the observation itself 110.7 deg (docs/scene.md). The arm
starts there (OBSERVATION_Q, the scene's posture "observation").

Tool frame (the flange frame: z = approach axis toward the object; x, y as link7): the
fingers close along y; the camera sits 45 mm to tool +x of the axis ("above" the fingers
at FRAME 1, where tool x is world up) and looks along +z, its image upright there.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from matrol.resources import model_path
from matrol.robots import markers

Array = NDArray[np.float64]

SCENES = ("default", "placed", "empty", "word")
"""default: random cubes on the table; placed: cubes at stated poses; empty: the arm alone;
word: cubes scattered on a low table with a free slot row (issue 5's word experiment)."""
PAIR = "pair"
"""The two-arm cell (issue 16, `build_pair_scene`): not one of SCENES, whose cells hold
one arm; a world of two arms (matrol.robots.mujoco_world) runs it."""
DEFAULT_CUBES = "ABC"

PHYSICS_DT_MAX = 0.001
"""Longest physics step, s: the control period is split into substeps no longer."""
SERVO_TAU = 0.01
"""s: the joint servos' velocity time constant kv / kp (integrating servos, below)."""

# --- the cell -------------------------------------------------------------------------

CUBE_SIZE = 0.05
CUBE_DENSITY = 600.0  # kg/m^3, wood: 75 g a cube
CUBE_TABLE_TOP = 0.88
CUBE_TABLE_X = (-1.0, -0.58)  # far and near edges
CUBE_TABLE_Y = 0.35  # half width
CUBE_REGION_X = (-0.69, -0.62)  # cube centres are drawn here
CUBE_REGION_Y = 0.25
CUBE_MIN_DISTANCE = 0.10
"""Centre to centre, m: an open finger (59 mm from the grasped cube's centre) clears a
neighbour's corner (35 mm from its centre)."""
GRASP_LANE = (0.30, 0.10)
"""Length and half width, m, of the strip a grasp sweeps, from the cube's centre out along
the normal of its face toward +x (the face the tracker picks from FRAME 1): the hand and
the pre-grasp pose 0.15 back lie in it, below the cubes' tops, and an open finger or the
palm reaches 60 mm to the side of the axis, a neighbour's corner 35 mm more."""
SIGHT_HALF_WIDTH = 0.07
"""m: no cube stands nearer than this to the line from another cube to the wrist camera at
FRAME 1 (OBSERVATION_XY): the faces the camera sees are 25 mm to either side of it, and
the cube in front up to 35 mm more."""
OBSERVATION_XY = (0.08, 0.0)
"""The wrist camera's position at FRAME 1 (x, y), m: 79 mm behind the TCP along tool z."""
PLACEMENT_TRIES = 2000
DROP_X = (-0.44, -0.36)
DROP_Y = 0.08
DROP_TOP = 0.812
"""Below FRAME 2's held cube, tilted by the 15 deg incline: lowest edge 0.85 - 0.031."""
LISTING_FRAME_2 = (-0.393, 0.0, 0.85, 0.707, 0.0, 0.707, 0.0)
"""The listing's FRAME 2 (programs/visual_servo.mrl), as the program writes it: the frame
[x y z qw qx qy qz] at which it releases cube A over the drop shelf (tests/test_outcomes.py
reads the program and checks that they agree)."""
READY_Q = (0.0, 0.850426, 0.0, -1.068558, 0.0, -1.352665, 0.0)
"""The listing's FRAME 1 posture (the default scene's posture "frame1"): the TCP at FRAME
1, the arm in its x-z plane with the elbow toward +x, away from the cubes (S2 48.7, E1
-61.2, W1 -77.5 deg). It keeps the listing's route clear: at FRAME 2 this branch bends W1
by 23 deg and its elbow stays high over the robot's base; the other branch (elbow toward
the cubes) needs W1 = 135 deg at FRAME 1 (the listing fails there: benchmarks/
bench_start.py). From the model's home (the tool up, the elbow in this branch) the
listing's `move 1` is a plain straight line that arrives in this posture; from the bench
posture (tool forward and down) it takes W1 past its limit, and the self-motion the plan
check then finds arrives at FRAME 1 in another posture."""
BENCH_TOP = 0.30
"""Scene "placed": a low work table, so that the tool can reach cubes from above."""
BENCH_X = (0.30, 0.90)
BENCH_Y = 0.40

# Scene "word" (issue 5: sort scattered cubes into a word). The table is the placed scene's
# bench; the slot row lies across it nearest the robot, the scatter region beyond it.
WORD_CUBES = "MATROLXY"
"""Scene "word"'s default cubes: the word MATROL and two letters that are not in it."""
SLOT_ROW_X = 0.40
"""x of the slot row's centre line, m: the word is laid out along y here."""
SLOT_ROW_Y = 0.25
"""Half length of the slot strip along y, m: |y| <= 0.25."""
SLOT_ROW_HALF_DEPTH = 0.06
"""Half depth of the slot strip along x, m: x 0.34 .. 0.46 holds no scattered cube. An open
finger reaches 59 mm from the tool axis, so a cube put in a slot with the fingers closing
along x still clears the strip's edge."""
SLOT_PITCH = 0.07
"""Slot spacing along y, centre to centre, m (a 20 mm gap between cubes)."""
SLOT_ROW_MAX = 6
"""Letters the slot row holds: 6 x 0.07 spans |y| <= 0.175 (cube faces to 0.20)."""
SLOT_Z = BENCH_TOP + CUBE_SIZE / 2
"""Height of a cube's centre resting on the table (0.325): the TCP at a tool-down put."""
SCATTER_X = (0.47, 0.69)
"""Scene "word": the x range the scattered cubes' footprints lie in, m. The near bound
leaves the slot strip a centimetre; the far one is where the open fingers start to hide
the corners of the image from OBSERVATION_FRAME."""
SCATTER_Y = 0.25
"""Half width of the scatter region, m: every footprint corner has |y| <= 0.25."""
WORD_MIN_GAP = 0.005
"""m: the least distance between two scattered cubes' footprints (rotated squares)."""
WORD_MAX_CUBES = 13
"""Scene "word" takes at most this many cubes: every seed 0 .. 99 places 13 (14 fail for
5 seeds in 100, 16 for 39)."""
OBSERVATION_FRAME = (0.605, 0.0, 0.69, 0.0, 0.0, 1.0, 0.0)
"""Scene "word": the MatRoL frame [x y z qw qx qy qz] from which the wrist camera sees every
top marker in the scatter region and the slot row. Tool-down as the picks are (tool z
down, tool x along -x, tool y along +y), so a pick turns the tool about the vertical only.
The camera is 45 mm from the TCP toward the robot, at (0.56, 0, 0.769), 0.419 above the
markers, looking straight down: the image's top is toward the robot (the slot row), its
right is +y, a top marker is 46 px wide anywhere in it. The open fingers hide the image's
bottom corners (the table beyond x 0.70 at |y| >= 0.19), outside the scatter region. The
arm reaches it from the bench posture with W1 at 110.7 deg (IK)."""
OBSERVATION_Q = (0.0, 0.309716, 0.0, 0.900495, 0.0, 1.931382, 0.0)
"""Scene "word"'s posture "observation", at OBSERVATION_FRAME (in the arm's vertical plane),
where it starts the arm: a word program can look, and name a missing letter, before
anything moves."""
POSTURES: dict[str, dict[str, tuple[float, ...]]] = {
    "default": {"frame1": READY_Q},
    "word": {"observation": OBSERVATION_Q},
}
"""Named start postures each scene offers besides the model's (its home, where every scene
starts, and pa10.xml's other keyframes: create_backend(..., start=NAME))."""
# Scene "pair" (issue 16): two PA10s face each other across one table, 1.5 m apart. Each
# arm's base frame is the default scene's: its front (the table) along its own -x.
PAIR_BASES = ((-0.75, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), (0.75, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0))
"""The arms' base poses in the world [x y z qw qx qy qz]: arm 1 at x = -0.75 turned half a
turn about z (its -x is the world's +x), arm 2 at x = +0.75 unturned (its -x is the
world's -x). The world origin is on the floor under the middle of the table."""
PAIR_PREFIXES = ("r1_", "r2_")
"""The name prefix of each arm's joints, actuators, sensors, bodies, geoms and camera in the
pair's MJCF (r1_S1, r2_wrist_camera, ...): the MuJoCo backend finds its arm by them."""
PAIR_TABLE_X = (-0.17, 0.17)
"""The shared table's extent along the world x, m: 0.58 m to 0.92 m ahead of either base
(the default scene's near edge), top CUBE_TABLE_TOP, half width CUBE_TABLE_Y. Arm 1's
cubes are drawn as the default scene's (CUBE_REGION_*, in arm 1's base frame): world x
-0.13 .. -0.06."""
PAIR_HANDOVER = (0.0, 0.0, 1.0)
"""The handover zone's centre in the world, m: where the held cube's centre is when the
arms pass it, 12 cm above the table's middle, 0.75 m ahead of both bases."""
PAIR_DROP = (0.10, 0.0, CUBE_TABLE_TOP + CUBE_SIZE / 2)
"""The drop spot in the world: the centre of a cube resting on the table on arm 2's side,
0.65 m ahead of arm 2's base."""
PAIR_DROP_TOLERANCE = 0.02
"""m: a cube rests on the drop spot when its centre lies this near PAIR_DROP across the
table and within 5 mm of its height (`on_drop_spot`)."""
PAIR_DEFAULT_CUBES = "ABC"
TABLE_THICKNESS = 0.03
LEG_INSET = 0.03
FRICTION_SURFACE = 0.6  # wood on wood, tables and cubes

# --- the tool (flange frame) -------------------------------------------------------------

SENSOR_RADIUS, SENSOR_LENGTH, SENSOR_MASS = 0.045, 0.03, 0.25
PALM_HALF = (0.02, 0.06, 0.02)
PALM_MASS = 0.35
CAMERA_OFFSET_X = 0.045
"""The camera's distance from the tool axis along tool x (the +x side: up at FRAME 1)."""
CAMERA_HOUSING_HALF = (0.012, 0.016, 0.012)
CAMERA_MASS = 0.05
CAMERA_FOVY_DEG = 50.0
CAMERA_WIDTH, CAMERA_HEIGHT = 640, 480
FINGER_OPEN_GAP = 0.09
"""Distance between the pads when open: a 5 cm cube with 2 cm to spare each side."""
FINGER_TRAVEL = 0.044
"""Each finger's stroke; at full closure the pads are 2 mm apart."""
PAD_HALF = (0.012, 0.003, 0.02)
"""Pad half sizes: 24 mm wide (tool x), 6 mm thick, 40 mm long along the tool axis."""
PLATE_HALF_XY = (0.012, 0.004)
FINGER_TIP_BEYOND_TCP = 0.02
FINGER_MASS = 0.08
FRICTION_PAD = 1.2  # rubber pads
PAD_TIMECONST = 0.002
"""s, the pad contacts' solref time constant (the least MuJoCo allows at a 1 ms step).
The default 0.02 makes a held 75 g cube sit on a tangential spring of about
m / 0.02^2 = 190 N/m: 5 mm of give at 1 N of inertia. Pads have contact priority, so
their friction and stiffness, not the cube's, govern a grasp."""
GRIP_FORCE = 30.0
"""N, the squeeze of each pad when closed on an object (the drive's force limit)."""
GRIP_KP = 3000.0
"""N/m on the total closure (saturates at GRIP_FORCE 1 cm before the closed position)."""
FINGER_DAMPING = 300.0
"""N s/m per finger joint: closing speed about GRIP_FORCE / 300 = 0.1 m/s a finger."""
EQUALITY_TIMECONST = 0.002
"""s, the finger coupling's constraint time constant: stiff, so the fingers stay even."""

WRIST_BODY = "wrist_ft"
FT_SITE = "ft"
ACCEL_SITE = "tool_com"
CAMERA = "wrist_camera"
FINGER_JOINTS = ("finger_left", "finger_right")
FINGER_BODIES = ("finger_body_left", "finger_body_right")
GRIPPER_ACTUATOR = "gripper"
FORCE_SENSOR, TORQUE_SENSOR, ACCEL_SENSOR = "wrist_force", "wrist_torque", "tool_accel"


@dataclass(frozen=True)
class Cube:
    key: str
    """Report name: the letter, with _2, _3, ... for repeats (A, B, A_2)."""
    letter: str
    pose: Array
    """Initial pose [x y z qw qx qy qz] of the centre."""


@dataclass
class Scene:
    """A compiled cell: the MuJoCo model plus what was asked for and where things are."""

    name: str
    seed: int | None
    letters: str
    cubes: list[Cube]
    model: object  # mujoco.MjModel (typed loosely: mujoco is imported lazily)
    tool_mass: float
    tool_com: Array
    """Tool centre of mass in the ft site frame (fingers move symmetrically: it is fixed)."""
    tcp_in_ft: Array
    """TCP position in the ft site frame."""
    postures: dict[str, Array] = field(default_factory=dict)
    """Named start postures the scene offers besides home (POSTURES), joint positions."""
    camera_in_tool: Array = field(default_factory=lambda: np.eye(4))
    """4x4 pose of the OpenCV camera frame (x right, y down, z forward) in the TCP frame."""

    min_gap: float | None = None
    """Scene "word": the least distance between scattered footprints it was built with."""
    prefixes: tuple[str, ...] = ("",)
    """Each arm's name prefix in the model (PAIR_PREFIXES in scene "pair")."""
    bases: tuple[Array, ...] = (np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),)
    """Each arm's base pose in the world [x y z qw qx qy qz]; cube poses are in the world."""

    def parameters(self) -> dict:
        """The report's "scene" entry; scene "word" adds its table, scatter region, slot
        row and observation frame (word_parameters)."""
        table = {"default": CUBE_TABLE_TOP, "placed": BENCH_TOP, "word": BENCH_TOP,
                 PAIR: CUBE_TABLE_TOP}  # fmt: skip
        entry = {
            "name": self.name,
            "seed": self.seed,
            "cubes": self.letters,
            "table_height": table.get(self.name),
            "drop_height": DROP_TOP if self.name == "default" else None,
            "cube_size": CUBE_SIZE,
        }
        if self.name == "word":
            entry.update(word_parameters(WORD_MIN_GAP if self.min_gap is None else self.min_gap))
        if self.name == PAIR:
            entry.update(pair_parameters())
        return entry


def pair_parameters() -> dict:
    """Scene "pair"'s layout as plain numbers (m, world frame): the bases, the shared table,
    the handover zone's centre and the drop spot, and the latter two in each arm's base
    frame (`to_base`)."""
    return {
        "bases": [list(b) for b in PAIR_BASES],
        "table": {"x": list(PAIR_TABLE_X), "y": [-CUBE_TABLE_Y, CUBE_TABLE_Y]},
        "handover": list(PAIR_HANDOVER),
        "drop": list(PAIR_DROP),
        "handover_in_base": [_rounded(to_base(b, PAIR_HANDOVER)) for b in PAIR_BASES],
        "drop_in_base": [_rounded(to_base(b, PAIR_DROP)) for b in PAIR_BASES],
    }


def on_drop_spot(point: ArrayLike) -> bool:
    """Whether a cube centred at `point` (world, m) rests on scene "pair"'s drop spot:
    within PAIR_DROP_TOLERANCE of PAIR_DROP across the table, and at its height to 5 mm
    (on the table, not held above it or fallen)."""
    p, drop = np.asarray(point, dtype=float)[:3], np.asarray(PAIR_DROP)
    return bool(
        math.hypot(*(p[:2] - drop[:2])) <= PAIR_DROP_TOLERANCE and abs(p[2] - drop[2]) <= 0.005
    )


def _rounded(v: Array) -> list[float]:
    """A point as a report writes it: to the nanometre (no -9e-17 for a zero)."""
    return [round(float(x), 9) + 0.0 for x in v]


def yaw_of(base: ArrayLike) -> float:
    """The turn about z of a base pose [x y z qw qx qy qz] that turns about z only, rad."""
    b = np.asarray(base, dtype=float)
    return 2.0 * math.atan2(b[6], b[3])


def to_base(base: ArrayLike, point: ArrayLike) -> Array:
    """A world point (x, y, z) in the base frame of an arm standing at `base` (a pose turned
    about z only, as the pair's bases are)."""
    b = np.asarray(base, dtype=float)
    c, s = math.cos(yaw_of(b)), math.sin(yaw_of(b))
    d = np.asarray(point, dtype=float) - b[:3]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def to_world(base: ArrayLike, pose: ArrayLike) -> Array:
    """A pose [x y z qw qx qy qz] in the base frame of the arm at `base` (turned about z
    only), in the world."""
    b, p = np.asarray(base, dtype=float), np.asarray(pose, dtype=float)
    yaw = yaw_of(b)
    c, s = math.cos(yaw), math.sin(yaw)
    xyz = b[:3] + np.array([c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]])
    w, z = yaw_quat(yaw)[[0, 3]]
    q = p[3:]  # (w + z k) q, the yaw composed before the pose's own rotation
    quat = np.array([w * q[0] - z * q[3], w * q[1] - z * q[2], w * q[2] + z * q[1],
                     w * q[3] + z * q[0]])  # fmt: skip
    return np.concatenate((xyz, quat))


def word_parameters(min_gap: float = WORD_MIN_GAP) -> dict:
    """Scene "word"'s layout as plain numbers (m; frames as MatRoL writes them): the table,
    the scatter region of the footprints, the slot row and the observation frame."""
    return {
        "table": {"top": BENCH_TOP, "x": list(BENCH_X), "y": [-BENCH_Y, BENCH_Y]},
        "scatter_region": {"x": list(SCATTER_X), "y": [-SCATTER_Y, SCATTER_Y]},
        "min_gap": min_gap,
        "slot_row": {
            "x": SLOT_ROW_X,
            "y": [-SLOT_ROW_Y, SLOT_ROW_Y],
            "strip_x": [SLOT_ROW_X - SLOT_ROW_HALF_DEPTH, SLOT_ROW_X + SLOT_ROW_HALF_DEPTH],
            "pitch": SLOT_PITCH,
            "max_letters": SLOT_ROW_MAX,
            "z": SLOT_Z,
        },
        "observation_frame": list(OBSERVATION_FRAME),
    }


def cube_keys(letters: str) -> list[str]:
    """Report keys for a cube list: the letter, then A_2, A_3, ... for repeats."""
    seen: dict[str, int] = {}
    keys = []
    for c in letters:
        seen[c] = seen.get(c, 0) + 1
        keys.append(c if seen[c] == 1 else f"{c}_{seen[c]}")
    return keys


def normalise_letters(cubes: str) -> str:
    """Upper-case cube letters; ValueError naming the first one without a marker."""
    letters = cubes.replace(",", "").replace(" ", "").upper()
    for c in letters:
        markers.marker_id(c)
    return letters


def yaw_quat(yaw: float) -> Array:
    """The quaternion [w x y z] of a turn by `yaw` rad about the base z axis."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def random_cubes(letters: str, seed: int) -> list[Cube]:
    """Cubes at seeded random, non-overlapping positions and yaws on the cube table.

    Dart throwing: each centre is drawn uniformly in CUBE_REGION_*, its yaw uniformly in
    [-pi, pi), and the draw is kept if it is at least CUBE_MIN_DISTANCE from the cubes
    already placed and neither it nor they stand in another's grasp lane or line of sight
    (`_in_the_way`). ValueError if there is no room."""
    rng = np.random.default_rng(seed)

    def draw() -> tuple[Array, float]:
        xy = np.array([rng.uniform(*CUBE_REGION_X), rng.uniform(-CUBE_REGION_Y, CUBE_REGION_Y)])
        return xy, rng.uniform(-math.pi, math.pi)

    def fits(xy: Array, yaw: float, placed: list[tuple[Array, float]]) -> bool:
        return all(
            np.hypot(*(xy - p)) >= CUBE_MIN_DISTANCE
            and not _in_the_way(p, w, xy)
            and not _in_the_way(xy, yaw, p)
            for p, w in placed
        )

    z = CUBE_TABLE_TOP + CUBE_SIZE / 2
    return _throw_darts(letters, z, draw, fits, f"on the table with seed {seed}")


def _throw_darts(
    letters: str,
    z: float,
    draw: Callable[[], tuple[Array, float]],
    fits: Callable[[Array, float, list[tuple[Array, float]]], bool],
    where: str,
) -> list[Cube]:
    """Dart throwing: for each cube up to PLACEMENT_TRIES draws (xy, yaw) = draw(), the
    first that fits the cubes already placed is kept. ValueError when one finds no room."""
    placed: list[tuple[Array, float]] = []
    cubes = []
    for key, letter in zip(cube_keys(letters), letters, strict=True):
        for _ in range(PLACEMENT_TRIES):
            xy, yaw = draw()
            if fits(xy, yaw, placed):
                break
        else:
            raise ValueError(
                f"no room for {len(letters)} cubes {where} "
                f"(placed {len(placed)}); use fewer cubes or another seed"
            )
        placed.append((xy, yaw))
        cubes.append(Cube(key, letter, np.concatenate((xy, [z], yaw_quat(yaw)))))
    return cubes


def _in_the_way(a: Array, yaw: float, b: Array) -> bool:
    """Whether a cube at `b` (x, y) stands where grasping or seeing the cube at `a` (yaw
    `yaw`) needs room. Its grasp lane: along u, the normal of a's side face nearest +x
    (at yaw wrapped into [-pi/4, pi/4]), 0 <= (b - a).u <= GRASP_LANE[0] and
    |(b - a).v| < GRASP_LANE[1] with v = u turned +90 deg. Its line of sight: b lies
    between a and OBSERVATION_XY, within SIGHT_HALF_WIDTH of the line joining them."""
    face = yaw - (math.pi / 2) * round(yaw / (math.pi / 2))
    d = b - a
    u = np.array([math.cos(face), math.sin(face)])
    along, side = float(d @ u), float(d[1] * u[0] - d[0] * u[1])
    if 0.0 <= along <= GRASP_LANE[0] and abs(side) < GRASP_LANE[1]:
        return True
    sight = np.asarray(OBSERVATION_XY) - a
    length = float(np.hypot(*sight))
    along = float(d @ sight) / length
    side = float(d[1] * sight[0] - d[0] * sight[1]) / length
    return 0.0 <= along <= length and abs(side) < SIGHT_HALF_WIDTH


def square_corners(xy: ArrayLike, yaw: float, side: float = CUBE_SIZE) -> Array:
    """The corners (4, 2) of a square footprint of `side` centred at `xy` (x, y), turned by
    `yaw` rad about z, counter-clockwise: xy + R(yaw) (+-side/2, +-side/2)."""
    c, s = math.cos(yaw), math.sin(yaw)
    h = side / 2
    local = np.array([[h, h], [-h, h], [-h, -h], [h, -h]])
    return np.asarray(xy, dtype=float)[:2] + local @ np.array([[c, s], [-s, c]])


def square_gap(
    a: ArrayLike, yaw_a: float, b: ArrayLike, yaw_b: float, side: float = CUBE_SIZE
) -> float:
    """The exact distance, m, between two square footprints of `side` (centres a, b; yaws
    yaw_a, yaw_b); 0 when they touch or overlap.

    Separating axes: two convex polygons are disjoint iff their projections on one of
    their edge normals (here the two sides' directions of each square) do not overlap.
    Disjoint, their distance is the least distance from a corner of one to an edge of
    the other, over both ways round (a polygon's nearest point to the other is a corner
    or lies on an edge whose nearest point to it is a corner)."""
    pa, pb = square_corners(a, yaw_a, side), square_corners(b, yaw_b, side)
    for yaw in (yaw_a, yaw_b):
        axes = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]])
        ra, rb = pa @ axes.T, pb @ axes.T
        if np.any((ra.max(axis=0) < rb.min(axis=0)) | (rb.max(axis=0) < ra.min(axis=0))):
            break
    else:
        return 0.0
    return min(_corners_to_edges(pa, pb), _corners_to_edges(pb, pa))


def _corners_to_edges(points: Array, polygon: Array) -> float:
    """The least distance from any of `points` (n, 2) to an edge of `polygon` (m, 2)."""
    a = polygon
    e = np.roll(polygon, -1, axis=0) - a  # edge i runs from a[i] to a[i] + e[i]
    d = points[:, None, :] - a[None, :, :]  # (n, m, 2)
    t = np.clip(np.einsum("nmk,mk->nm", d, e) / np.einsum("mk,mk->m", e, e), 0.0, 1.0)
    r = d - t[..., None] * e[None]
    return float(np.sqrt(np.min(np.einsum("nmk,nmk->nm", r, r))))


def in_scatter_region(corners: Array) -> bool:
    """Whether a footprint (corners (n, 2)) lies in scene "word"'s scatter region:
    SCATTER_X[0] <= x <= SCATTER_X[1] and |y| <= SCATTER_Y at every corner."""
    x, y = corners[:, 0], corners[:, 1]
    return bool(
        np.all(x >= SCATTER_X[0]) and np.all(x <= SCATTER_X[1]) and np.all(np.abs(y) <= SCATTER_Y)
    )


def scattered_cubes(letters: str, seed: int, min_gap: float = WORD_MIN_GAP) -> list[Cube]:
    """Scene "word": cubes at seeded random positions and yaws in the scatter region, as
    close as `min_gap` to each other.

    Dart throwing: each centre is drawn uniformly in SCATTER_X x [-SCATTER_Y, SCATTER_Y]
    shrunk by half a cube side, its yaw uniformly in [-pi, pi); the draw is kept if its
    footprint (the cube's bottom face, a turned square) lies in the region
    (`in_scatter_region`) and is at least `min_gap` from every footprint already placed
    (`square_gap`, exact). Up to PLACEMENT_TRIES draws a cube. ValueError beyond
    WORD_MAX_CUBES cubes or when a seed finds no room."""
    if not (math.isfinite(min_gap) and min_gap >= 0.0):
        raise ValueError(f"min_gap must be a distance >= 0 m, got {min_gap:g}")
    if len(letters) > WORD_MAX_CUBES:
        raise ValueError(
            f"scene 'word' has room for at most {WORD_MAX_CUBES} cubes, got {len(letters)}"
        )
    rng = np.random.default_rng(seed)
    h = CUBE_SIZE / 2
    clear = CUBE_SIZE * math.sqrt(2.0) + min_gap  # centres this far apart never conflict

    def draw() -> tuple[Array, float]:
        xy = np.array([rng.uniform(SCATTER_X[0] + h, SCATTER_X[1] - h),
                       rng.uniform(-SCATTER_Y + h, SCATTER_Y - h)])  # fmt: skip
        return xy, rng.uniform(-math.pi, math.pi)

    def fits(xy: Array, yaw: float, placed: list[tuple[Array, float]]) -> bool:
        return in_scatter_region(square_corners(xy, yaw)) and all(
            math.hypot(*(xy - p)) >= clear or square_gap(p, w, xy, yaw) >= min_gap
            for p, w in placed
        )

    return _throw_darts(letters, BENCH_TOP + h, draw, fits, f"in scene 'word' with seed {seed}")


def slot_centres(n: int) -> Array:
    """Scene "word": the (x, y) of n slots (n = 1 .. SLOT_ROW_MAX), SLOT_PITCH apart along
    y on the line x = SLOT_ROW_X, centred on y = 0, in the order -y to +y: left to right
    in the image from OBSERVATION_FRAME, so a word laid out in this order reads there."""
    if not 1 <= n <= SLOT_ROW_MAX:
        raise ValueError(f"the slot row holds 1 to {SLOT_ROW_MAX} letters, not {n}")
    y = SLOT_PITCH * (np.arange(n) - (n - 1) / 2)
    return np.column_stack((np.full(n, SLOT_ROW_X), y))


def placed_cubes(letters: str, poses: Mapping[str, ArrayLike]) -> list[Cube]:
    """Cubes at stated poses {key: [x y z qw qx qy qz]} (keys as cube_keys gives them)."""
    cubes = []
    for key, letter in zip(cube_keys(letters), letters, strict=True):
        if key not in poses:
            raise ValueError(f"scene 'placed' needs a pose for cube {key}")
        pose = np.asarray(poses[key], dtype=float).ravel()
        if pose.shape == (3,):
            pose = np.concatenate((pose, [1.0, 0.0, 0.0, 0.0]))
        if pose.shape != (7,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"cube {key}: a pose is [x y z qw qx qy qz], got {pose.tolist()}")
        norm = np.linalg.norm(pose[3:])
        if norm < 1e-9:
            raise ValueError(f"cube {key}: the quaternion is zero")
        pose[3:] /= norm
        cubes.append(Cube(key, letter, pose))
    extra = sorted(set(poses) - set(cube_keys(letters)))
    if extra:
        raise ValueError(f"scene 'placed': poses for cubes not in the scene: {', '.join(extra)}")
    for i, a in enumerate(cubes):
        for b in cubes[:i]:
            if np.linalg.norm(a.pose[:3] - b.pose[:3]) < CUBE_SIZE:
                raise ValueError(f"cubes {b.key} and {a.key} overlap")
    return cubes


def build_scene(
    name: str = "default",
    *,
    seed: int | None = 0,
    cubes: str | None = None,
    poses: Mapping[str, ArrayLike] | None = None,
    min_gap: float | None = None,
) -> Scene:
    """Generate and compile a scene (see the module docstring). `cubes` defaults to
    DEFAULT_CUBES in "default", to WORD_CUBES in "word" and to the keys of `poses` in
    "placed"; `min_gap` (scene "word", default WORD_MIN_GAP) is the least distance
    between scattered footprints. Errors are ValueError with a one-line message: unknown
    scene, a letter without a marker, no room."""

    if name == PAIR:
        raise ValueError(
            "scene 'pair' holds two arms: run one program for each "
            "(matrol run left.mrl right.mrl --scene pair)"
        )
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; choose one of: {', '.join(SCENES)}")
    if poses and name != "placed":
        raise ValueError("cube poses are stated only in scene 'placed'")
    if min_gap is not None and name != "word":
        raise ValueError("min_gap is an option of scene 'word' only")
    if name == "placed":
        poses = {k.upper(): v for k, v in (poses or {}).items()}  # FRAME cube_a is cube A
        letters = normalise_letters("".join(k[0] for k in poses) if cubes is None else cubes)
        cube_list = placed_cubes(letters, poses)
    elif name == "default":
        letters = normalise_letters(DEFAULT_CUBES if cubes is None else cubes)
        cube_list = random_cubes(letters, 0 if seed is None else seed)
    elif name == "word":
        letters = normalise_letters(WORD_CUBES if cubes is None else cubes)
        min_gap = WORD_MIN_GAP if min_gap is None else float(min_gap)
        cube_list = scattered_cubes(letters, 0 if seed is None else seed, min_gap)
    else:
        if cubes:
            raise ValueError("scene 'empty' has no cubes")
        letters, cube_list = "", []

    spec, tool = _arm_spec()
    spec.modelname = f"pa10_{name}"
    _physics_options(spec)
    _add_world(spec, name)
    for cube in cube_list:
        _add_cube(spec, cube)
    model = spec.compile()
    return Scene(
        name=name,
        seed=seed if name in ("default", "word") else None,
        letters=letters,
        cubes=cube_list,
        model=model,
        tool_mass=tool["mass"],
        tool_com=tool["com"],
        tcp_in_ft=tool["tcp"],
        camera_in_tool=tool["camera_in_tool"],
        postures={k: np.array(q) for k, q in POSTURES.get(name, {}).items()},
        min_gap=min_gap if name == "word" else None,
    )


def build_pair_scene(*, seed: int | None = 0, cubes: str | None = None) -> Scene:
    """Generate and compile scene "pair" (issue 16): two PA10s, each with its own tool
    (gripper, wrist force sensor, wrist camera) under its prefix (PAIR_PREFIXES), at
    PAIR_BASES, facing each other across one table; `cubes` (default PAIR_DEFAULT_CUBES)
    on arm 1's side, drawn as the default scene draws them in arm 1's base frame (seeded;
    their poses here are in the world). Both arms start at home, and offer the default
    scene's FRAME 1 posture (READY_Q, "frame1"), each in its own base frame. ValueError
    with a one-line message for a letter without a marker or no room."""
    import mujoco

    letters = normalise_letters(PAIR_DEFAULT_CUBES if cubes is None else cubes)
    seed = 0 if seed is None else seed
    local = random_cubes(letters, seed)  # in arm 1's base frame
    cube_list = [Cube(c.key, c.letter, to_world(PAIR_BASES[0], c.pose)) for c in local]
    spec = mujoco.MjSpec()
    spec.modelname = "pa10_pair"
    _physics_options(spec)
    tool: dict = {}
    for prefix, base in zip(PAIR_PREFIXES, PAIR_BASES, strict=True):
        frame = spec.worldbody.add_frame(pos=list(base[:3]), quat=list(base[3:]))
        arm, tool = _arm_spec()
        spec.attach(arm, prefix=prefix, frame=frame)
    _add_world(spec, PAIR)
    for cube in cube_list:
        _add_cube(spec, cube)
    model = spec.compile()
    return Scene(
        name=PAIR,
        seed=seed,
        letters=letters,
        cubes=cube_list,
        model=model,
        tool_mass=tool["mass"],
        tool_com=tool["com"],
        tcp_in_ft=tool["tcp"],
        camera_in_tool=tool["camera_in_tool"],
        postures={k: np.array(q) for k, q in POSTURES["default"].items()},
        prefixes=PAIR_PREFIXES,
        bases=tuple(np.array(b) for b in PAIR_BASES),
    )


# --- construction -------------------------------------------------------------------------


def _arm_spec() -> tuple[object, dict]:
    """pa10.xml with integrating servos and the tool at its flange, as a mujoco.MjSpec, and
    the tool's mass properties and frames (`_add_tool`)."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(model_path("pa10")))
    _integrating_servos(spec)
    return spec, _add_tool(spec)


def _physics_options(spec) -> None:
    import mujoco

    # Set here, not inherited: the scene owns the physics settings (and an attached
    # model's <option> would not survive attachment). The backend refines the step.
    spec.option.timestep = PHYSICS_DT_MAX
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Elliptic friction cones with a high impratio make friction much stiffer than the
    # default pyramid: a cube held by friction creeps (soft-contact slip) far less.
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    # Island sleeping: cubes at rest drop out of the contact solver (about 4 us a cube a
    # step otherwise) until something touches them; actuated trees never sleep.
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    spec.visual.global_.offwidth = max(CAMERA_WIDTH, 1280)
    spec.visual.global_.offheight = max(CAMERA_HEIGHT, 960)


def _integrating_servos(spec) -> None:
    """Turn pa10.xml's velocity servos into integrating ones (PI on velocity): MuJoCo
    intvelocity actuators, tau = kp (r - q) - kv qdot with r' = qdot_cmd, keeping each
    drive's kv, speed range and torque limit, with kp = kv / SERVO_TAU. A constant
    commanded velocity is then tracked exactly (the tool's weight no longer makes the arm
    droop), and a contact force held by force control is steady (docs/scene.md).
    Called before the tool is added: every actuator in the spec is one of the arm's."""
    for act in spec.actuators:
        kv = float(act.gainprm[0])
        if act.biasprm[2] != -kv:
            raise ValueError(f"pa10.xml: actuator {act.name} is not a velocity servo")
        ctrlrange, forcerange = list(act.ctrlrange), list(act.forcerange)
        act.set_to_intvelocity(kp=kv / SERVO_TAU, kv=kv, inheritrange=True)
        act.ctrlrange, act.forcerange = ctrlrange, forcerange


def _box(body, name: str, half, pos, mass: float | None = None, **kw):
    import mujoco

    g = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half), pos=list(pos))
    if mass is not None:
        g.mass = mass
    for k, v in kw.items():
        setattr(g, k, v)
    return g


def _add_tool(spec) -> dict:
    """Sensor, palm, camera and fingers at the flange site; returns the tool's mass
    properties and frames in the ft site frame (= the flange frame)."""
    import mujoco

    flange, tcp = spec.site("flange"), spec.site("tcp")
    link7 = spec.body("link7")
    if flange.parent.name != "link7" or tcp.parent.name != "link7":
        raise ValueError("pa10.xml: the flange and tcp sites must sit on link7")
    if np.any(np.asarray(flange.quat) != [1, 0, 0, 0]) or np.any(
        np.asarray(tcp.quat) != [1, 0, 0, 0]
    ):
        raise ValueError("pa10.xml: the flange and tcp sites must be aligned with link7")
    tcp_in_ft = np.asarray(tcp.pos, dtype=float) - np.asarray(flange.pos, dtype=float)
    if abs(tcp_in_ft[0]) > 1e-12 or abs(tcp_in_ft[1]) > 1e-12 or tcp_in_ft[2] <= 0.1:
        raise ValueError("pa10.xml: the tcp site must lie on the flange axis, beyond it")
    tool_z = float(tcp_in_ft[2])  # flange to TCP along the approach axis

    # The wrist body is welded (no joint) to link7: MuJoCo's force/torque sensors at its
    # site read the interaction with link7, i.e. everything the tool carries.
    root = link7.add_body(name=WRIST_BODY, pos=list(flange.pos))
    root.add_site(name=FT_SITE, size=[0.005])
    dark = [0.15, 0.15, 0.17, 1.0]
    metal = [0.6, 0.62, 0.65, 1.0]
    sensor = root.add_geom(
        name="ft_sensor",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[SENSOR_RADIUS, SENSOR_LENGTH / 2, 0],
        pos=[0, 0, SENSOR_LENGTH / 2],
        rgba=dark,
    )
    sensor.mass = SENSOR_MASS
    palm_z = SENSOR_LENGTH + PALM_HALF[2]
    palm_front = SENSOR_LENGTH + 2 * PALM_HALF[2]
    _box(root, "palm", PALM_HALF, (0, 0, palm_z), PALM_MASS, rgba=metal)
    cam_z = palm_front - CAMERA_HOUSING_HALF[2]
    _box(root, "camera_housing", CAMERA_HOUSING_HALF, (CAMERA_OFFSET_X, 0, cam_z), CAMERA_MASS,
         rgba=dark)  # fmt: skip
    cam_pos = np.array([CAMERA_OFFSET_X, 0.0, palm_front + 0.001])
    # MuJoCo cameras look along their -z with y up in the image: camera x = tool y,
    # y = tool x, z = -tool z, so the image's right is +tool y and its up is +tool x.
    cam_R = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    cam_quat = np.zeros(4)
    mujoco.mju_mat2Quat(cam_quat, cam_R.ravel())
    cam = root.add_camera(name=CAMERA, pos=cam_pos.tolist(), quat=cam_quat.tolist())
    cam.fovy = CAMERA_FOVY_DEG
    cam.resolution = [CAMERA_WIDTH, CAMERA_HEIGHT]

    # Fingers: each a body on a slide joint whose positive direction closes (toward the
    # axis); pads centred on the TCP along z, their inner faces FINGER_OPEN_GAP apart.
    plate_len = tool_z + FINGER_TIP_BEYOND_TCP - palm_front
    plate_z = palm_front + plate_len / 2
    for side, jname, bname in zip((1.0, -1.0), FINGER_JOINTS, FINGER_BODIES, strict=True):
        finger = root.add_body(name=bname)
        j = finger.add_joint(name=jname, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, -side, 0])
        j.range = [0.0, FINGER_TRAVEL]
        j.damping = [FINGER_DAMPING, 0.0, 0.0]
        j.armature = 0.01
        pad_y = side * (FINGER_OPEN_GAP / 2 + PAD_HALF[1])
        plate_y = side * (FINGER_OPEN_GAP / 2 + 2 * PAD_HALF[1] + PLATE_HALF_XY[1])
        _box(finger, jname + "_plate", (*PLATE_HALF_XY, plate_len / 2), (0, plate_y, plate_z),
             FINGER_MASS * 0.8, rgba=metal)  # fmt: skip
        _box(finger, jname + "_pad", PAD_HALF, (0, pad_y, tool_z), FINGER_MASS * 0.2,
             rgba=[0.1, 0.1, 0.1, 1.0], friction=[FRICTION_PAD, 0.02, 0.0001], condim=4,
             priority=1, solref=[PAD_TIMECONST, 1.0])  # fmt: skip
    # One drive for both fingers, like a rack and pinion: a position servo on the tendon
    # s = q_left + q_right (the total closure) pushes each finger with the same force,
    # at most GRIP_FORCE; the equality q_left = q_right keeps them symmetric, so a
    # grasped cube is centred on the TCP.
    tendon = spec.add_tendon(name=GRIPPER_ACTUATOR)
    for jname in FINGER_JOINTS:
        tendon.wrap_joint(jname, 1.0)
    eq = spec.add_equality(
        type=mujoco.mjtEq.mjEQ_JOINT, name1=FINGER_JOINTS[0], name2=FINGER_JOINTS[1]
    )
    eq.data[:5] = [0.0, 1.0, 0.0, 0.0, 0.0]
    eq.solref = [EQUALITY_TIMECONST, 1.0]
    act = spec.add_actuator(name=GRIPPER_ACTUATOR, target=GRIPPER_ACTUATOR)
    act.trntype = mujoco.mjtTrn.mjTRN_TENDON
    act.set_to_position(kp=GRIP_KP)
    act.ctrlrange = [0.0, 2 * FINGER_TRAVEL]
    act.forcerange = [-GRIP_FORCE, GRIP_FORCE]
    spec.add_exclude(bodyname1=FINGER_BODIES[0], bodyname2=FINGER_BODIES[1])
    # The forearm capsule ends in a 55 mm hemisphere on the W1 axis, fuller than the real
    # wrist housing; as pa10.xml excludes link5/link7, the tool's root body (sensor, palm,
    # camera) does not collide with link5 (it would from W1 = 110 deg on). The fingers do.
    spec.add_exclude(bodyname1="link5", bodyname2=WRIST_BODY)
    # link1's capsule reaches down to z = 0 inside the base: it would rub on the floor.
    spec.add_exclude(bodyname1="world", bodyname2="link1")

    # Mass properties, in the ft frame; the fingers are symmetric in y, their x and z fixed.
    parts = [
        (SENSOR_MASS, (0.0, 0.0, SENSOR_LENGTH / 2)),
        (PALM_MASS, (0.0, 0.0, palm_z)),
        (CAMERA_MASS, (CAMERA_OFFSET_X, 0.0, cam_z)),
        (2 * FINGER_MASS * 0.8, (0.0, 0.0, plate_z)),
        (2 * FINGER_MASS * 0.2, (0.0, 0.0, tool_z)),
    ]
    mass = sum(m for m, _ in parts)
    com = sum(m * np.array(p) for m, p in parts) / mass
    root.add_site(name=ACCEL_SITE, pos=com.tolist(), size=[0.004])
    for stype, sname, site in (
        (mujoco.mjtSensor.mjSENS_FORCE, FORCE_SENSOR, FT_SITE),
        (mujoco.mjtSensor.mjSENS_TORQUE, TORQUE_SENSOR, FT_SITE),
        (mujoco.mjtSensor.mjSENS_ACCELEROMETER, ACCEL_SENSOR, ACCEL_SITE),
    ):
        spec.add_sensor(name=sname, type=stype, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=site)

    cam_in_tool = np.eye(4)
    cam_in_tool[:3, :3] = cam_R @ np.diag([1.0, -1.0, -1.0])  # MuJoCo -> OpenCV camera
    cam_in_tool[:3, 3] = cam_pos - tcp_in_ft
    return {"mass": mass, "com": com, "tcp": tcp_in_ft, "camera_in_tool": cam_in_tool}


def _add_world(spec, name: str) -> None:
    import mujoco

    wb = spec.worldbody
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    wb.add_light(name="sun", pos=[0.3, -0.4, 3.0], dir=[0.0, 0.1, -1.0], castshadow=False,
                 type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.5, 0.5, 0.5])  # fmt: skip
    # No skybox: on software Mesa it triples the wrist camera's render time.
    grid = spec.add_texture(name="floor", type=mujoco.mjtTexture.mjTEXTURE_2D, width=256,
                            height=256, rgb1=[0.32, 0.34, 0.36],
                            rgb2=[0.26, 0.28, 0.3])  # fmt: skip
    grid.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
    floor_mat = spec.add_material(name="floor", texrepeat=[8, 8])
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor"
    wb.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05],
                material="floor")  # fmt: skip
    # The cube table and the bench stand on four legs, the drop shelf on two.
    tables = {
        "default": (
            ("cube_table", CUBE_TABLE_X, CUBE_TABLE_Y, CUBE_TABLE_TOP, (-1, 1)),
            ("drop_shelf", DROP_X, DROP_Y, DROP_TOP, (0,)),
        ),
        "placed": (("bench", BENCH_X, BENCH_Y, BENCH_TOP, (-1, 1)),),
        "word": (("bench", BENCH_X, BENCH_Y, BENCH_TOP, (-1, 1)),),
        PAIR: (("pair_table", PAIR_TABLE_X, CUBE_TABLE_Y, CUBE_TABLE_TOP, (-1, 1)),),
        "empty": (),
    }[name]
    for table, (x0, x1), half_y, top, legs_x in tables:
        body = wb.add_body(name=table)
        hx = (x1 - x0) / 2
        cx = (x0 + x1) / 2
        _box(body, table + "_top", (hx, half_y, TABLE_THICKNESS / 2),
             (cx, 0.0, top - TABLE_THICKNESS / 2), rgba=[0.72, 0.58, 0.42, 1.0],
             friction=[FRICTION_SURFACE, 0.005, 0.0001])  # fmt: skip
        leg_h = (top - TABLE_THICKNESS) / 2
        for sx in legs_x:
            for sy in (-1, 1):
                _box(body, f"{table}_leg{sx:+d}{sy:+d}", (0.02, 0.02, leg_h),
                     (cx + sx * (hx - LEG_INSET), sy * (half_y - LEG_INSET), leg_h),
                     rgba=[0.35, 0.3, 0.25, 1.0])  # fmt: skip


def _add_cube(spec, cube: Cube) -> None:
    import mujoco

    tex = f"cube_{cube.key}"
    files = markers.face_pngs(cube.letter)
    names = [f"{tex}_{face}.png" for face in markers.FACES]
    assets = dict(spec.assets)
    assets.update(zip(names, files, strict=True))
    spec.assets = assets
    t = spec.add_texture(name=tex, type=mujoco.mjtTexture.mjTEXTURE_CUBE)
    t.cubefiles = names
    mat = spec.add_material(name=tex)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex
    body = spec.worldbody.add_body(
        name=tex, pos=cube.pose[:3].tolist(), quat=cube.pose[3:].tolist()
    )
    body.add_freejoint(name=tex)
    h = CUBE_SIZE / 2
    g = _box(body, tex, (h, h, h), (0, 0, 0), material=tex,
             friction=[FRICTION_SURFACE, 0.005, 0.0001])  # fmt: skip
    g.density = CUBE_DENSITY
