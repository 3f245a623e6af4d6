"""Scene "word" (issue 5): seeded clutter on a low table, a free slot row, the observation frame.

Fast tests check the placement (exact footprint gaps, on the table, out of the slot strip,
seeded, repeated letters), the errors, the layout constants, the kinematics of the
observation frame and of tool-down picks. The slow ones render the wrist camera at
OBSERVATION_FRAME and detect every top marker with matrol.vision.detect.
"""

from __future__ import annotations

import math

import cv2
import mujoco
import numpy as np
import pytest

from matrol import cli
from matrol.geometry.pose import frame_to_pose, matrix_to_pose, pose_error, pose_to_matrix
from matrol.robots import create_backend, markers
from matrol.robots import scene as sc
from matrol.robots.model import RobotModel

SEEDS = range(100)
H = sc.CUBE_SIZE / 2


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load("pa10")


def _yaw(cube: sc.Cube) -> float:
    return 2.0 * math.atan2(cube.pose[6], cube.pose[3])


def _sampled_gap(a, ya, b, yb, n: int = 101) -> float:
    """Distance between two squares' outlines sampled at n points an edge: never below the
    exact gap, and above it by at most the sample spacing (50 mm / n)."""
    t = np.linspace(0.0, 1.0, n)[:, None]

    def outline(c, yaw):
        p = sc.square_corners(c, yaw)
        return np.concatenate([p[i] + t * (p[(i + 1) % 4] - p[i]) for i in range(4)])

    pa, pb = outline(a, ya), outline(b, yb)
    return float(np.sqrt(((pa[:, None] - pb[None]) ** 2).sum(-1)).min())


def _down(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """The pose of the tool-down frame [x y z 0 0 1 0] turned by `yaw` about the vertical."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([-1.0, 1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return matrix_to_pose(T)


# --- footprint geometry ----------------------------------------------------------------


def test_square_gap_is_exact() -> None:
    s = sc.CUBE_SIZE
    assert sc.square_gap([0, 0], 0.0, [s + 0.005, 0], 0.0) == pytest.approx(0.005, abs=1e-12)
    # A corner (turned 45 deg) pointing at a face: centre distance less the half side and
    # the half diagonal, though the centres are nearer than the circumscribed circles.
    d = 0.07
    assert sc.square_gap([0, 0], 0.0, [d, 0.01], math.pi / 4) == pytest.approx(
        d - H - H * math.sqrt(2), abs=1e-12
    )
    # Corner to corner along the diagonal.
    assert sc.square_gap([0, 0], 0.0, [0.06, 0.06], 0.0) == pytest.approx(
        0.01 * math.sqrt(2), abs=1e-12
    )
    assert sc.square_gap([0, 0], 0.3, [0.03, 0.02], -1.0) == 0.0  # overlapping
    assert sc.square_gap([0, 0], 0.0, [s, 0.0], 0.0) == 0.0  # touching
    # Random pairs against densely sampled outlines (an independent measurement).
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.05, 0.05, 2) + [0.06, 0.0]
        ya, yb = rng.uniform(-math.pi, math.pi, 2)
        exact = sc.square_gap(a, ya, b, yb)
        if exact > 0.0:
            assert exact - 1e-12 <= _sampled_gap(a, ya, b, yb) <= exact + 5e-4
            assert sc.square_gap(b, yb, a, ya) == pytest.approx(exact, abs=1e-12)


# --- placement --------------------------------------------------------------------------


def test_the_layout_constants_fit_together() -> None:
    x0, x1 = sc.SCATTER_X
    strip = (sc.SLOT_ROW_X - sc.SLOT_ROW_HALF_DEPTH, sc.SLOT_ROW_X + sc.SLOT_ROW_HALF_DEPTH)
    assert sc.BENCH_X[0] <= strip[0] and strip[1] < x0 < x1 <= sc.BENCH_X[1]
    assert sc.SCATTER_Y <= sc.BENCH_Y and sc.SLOT_ROW_Y <= sc.BENCH_Y
    # An open finger (59 mm from the axis) at a slot stays inside the strip along x.
    assert sc.FINGER_OPEN_GAP / 2 + 2 * sc.PAD_HALF[1] + 2 * sc.PLATE_HALF_XY[1] <= (
        sc.SLOT_ROW_HALF_DEPTH
    )
    slots = sc.slot_centres(sc.SLOT_ROW_MAX)
    np.testing.assert_allclose(np.diff(slots[:, 1]), sc.SLOT_PITCH)  # -y to +y
    assert np.all(slots[:, 0] == sc.SLOT_ROW_X) and abs(slots[:, 1].sum()) < 1e-12
    assert np.abs(slots[:, 1]).max() + H <= sc.SLOT_ROW_Y
    np.testing.assert_allclose(sc.slot_centres(1), [[sc.SLOT_ROW_X, 0.0]])
    for n in (0, sc.SLOT_ROW_MAX + 1):
        with pytest.raises(ValueError, match="holds 1 to 6 letters"):
            sc.slot_centres(n)
    assert pytest.approx(sc.BENCH_TOP + H) == sc.SLOT_Z


def test_compose_word_lays_out_the_scenes_slot_row() -> None:
    """programs/compose_word.mrl's `slots = [...]` line, run as the program runs it, puts
    slot i at (slot_centres(n)[i], SLOT_Z) with yaw 0, for every word length."""
    from matrol.language import ast
    from matrol.language.loader import load_program
    from matrol.resources import data_dir
    from matrol.runtime.builtins import frame_rpy

    program = load_program(data_dir("programs") / "compose_word.mrl")
    [line] = [
        line.code
        for stmt in ast.walk_statements(program.body)
        if isinstance(stmt, ast.Escape)
        for line in stmt.lines
        if line.code.startswith("slots = ")
    ]
    for n in range(1, sc.SLOT_ROW_MAX + 1):
        namespace = {"frame_rpy": frame_rpy, "n": n}
        exec(line, namespace)  # noqa: S102 - the program's own line
        poses = np.array([frame_to_pose(f) for f in namespace["slots"]])
        np.testing.assert_allclose(poses[:, :2], sc.slot_centres(n), atol=1e-12)
        np.testing.assert_allclose(poses[:, 2], sc.SLOT_Z, atol=1e-12)
        np.testing.assert_allclose(np.abs(poses[:, 3]), 1.0)  # yaw 0 (outcomes.word_row)


@pytest.mark.parametrize("count", [6, 7, 8])
def test_scattered_cubes_keep_the_gap_on_the_table_out_of_the_slot_strip(count: int) -> None:
    letters = sc.WORD_CUBES[:count]
    closest = []
    for seed in SEEDS:
        cubes = sc.scattered_cubes(letters, seed)
        assert [c.letter for c in cubes] == list(letters)
        for i, a in enumerate(cubes):
            assert a.pose[2] == pytest.approx(sc.BENCH_TOP + H)
            assert a.pose[4] == 0.0 and a.pose[5] == 0.0  # yaw only: resting on a face
            corners = sc.square_corners(a.pose[:2], _yaw(a))
            assert sc.in_scatter_region(corners), (seed, a.key)
            assert np.all(corners[:, 0] > sc.SLOT_ROW_X + sc.SLOT_ROW_HALF_DEPTH)
            assert np.all(corners[:, 0] >= sc.BENCH_X[0]) and np.all(corners[:, 0] <= sc.BENCH_X[1])
            assert np.all(np.abs(corners[:, 1]) <= sc.BENCH_Y)
            for b in cubes[:i]:
                gap = sc.square_gap(a.pose[:2], _yaw(a), b.pose[:2], _yaw(b))
                assert gap >= sc.WORD_MIN_GAP, (seed, a.key, b.key, gap)
                closest.append(gap)
    # The clutter is real: some neighbours stand within a centimetre of each other.
    assert min(closest) < 0.006 and np.mean(np.array(closest) < 0.01) > 0.01


def test_the_compiled_cubes_are_apart_as_mujoco_measures_them() -> None:
    """mj_geomDistance on the compiled boxes, an independent measure of the gap."""
    for seed in range(3):
        scene = sc.build_scene("word", seed=seed)
        m = scene.model
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        geoms = [m.geom(f"cube_{c.key}").id for c in scene.cubes]
        fromto = np.zeros(6)
        for i, g in enumerate(geoms):
            for h in geoms[:i]:
                dist = mujoco.mj_geomDistance(m, d, g, h, 0.2, fromto)
                assert dist >= sc.WORD_MIN_GAP - 1e-6, (seed, dist)


def test_placement_is_seeded_and_takes_min_gap() -> None:
    first = sc.scattered_cubes("MATROL", seed=4)
    again = sc.scattered_cubes("MATROL", seed=4)
    other = sc.scattered_cubes("MATROL", seed=5)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.pose, b.pose)
    assert any(not np.allclose(a.pose, b.pose) for a, b in zip(first, other, strict=True))
    wide = sc.build_scene("word", seed=4, cubes="MATROL", min_gap=0.03)
    assert wide.parameters()["min_gap"] == 0.03
    for i, a in enumerate(wide.cubes):
        for b in wide.cubes[:i]:
            assert sc.square_gap(a.pose[:2], _yaw(a), b.pose[:2], _yaw(b)) >= 0.03


def test_the_word_scene_names_repeated_letters_and_reports_its_layout() -> None:
    scene = sc.build_scene("word", seed=2, cubes="robot")
    assert [c.key for c in scene.cubes] == ["R", "O", "B", "O_2", "T"]
    for key in ("cube_O", "cube_O_2", "bench"):
        assert scene.model.body(key).id > 0
    p = scene.parameters()
    assert p["name"] == "word" and p["seed"] == 2 and p["cubes"] == "ROBOT"
    assert p["table_height"] == sc.BENCH_TOP and p["drop_height"] is None
    assert p["scatter_region"] == {"x": list(sc.SCATTER_X), "y": [-sc.SCATTER_Y, sc.SCATTER_Y]}
    assert p["slot_row"]["x"] == sc.SLOT_ROW_X and p["slot_row"]["pitch"] == sc.SLOT_PITCH
    assert p["slot_row"]["strip_x"] == [0.34, 0.46] and p["slot_row"]["max_letters"] == 6
    assert p["observation_frame"] == list(sc.OBSERVATION_FRAME) and p["min_gap"] == 0.005
    default = sc.build_scene("word")
    assert default.letters == sc.WORD_CUBES == "MATROLXY" and default.seed == 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cubes": "ABCDEFGHIJKLMN"}, "scene 'word' has room for at most 13 cubes, got 14"),
        ({"cubes": "MAT3"}, "no marker for '3'"),
        ({"cubes": "MATROL", "min_gap": 0.2}, "no room for 6 cubes in scene 'word' with seed 0"),
        ({"min_gap": -0.001}, "min_gap must be a distance >= 0 m"),
        ({"poses": {"A": [0.5, 0, 0.325]}}, "only in scene 'placed'"),
    ],
)
def test_bad_word_parameters_are_one_line_errors(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")) as info:
        sc.build_scene("word", **kwargs)
    assert "\n" not in str(info.value)


def test_min_gap_belongs_to_scene_word() -> None:
    with pytest.raises(ValueError, match="min_gap is an option of scene 'word' only"):
        sc.build_scene("placed", poses={"A": [0.5, 0, 0.325]}, min_gap=0.01)


def test_the_cli_builds_the_word_scene(tmp_path, capsys) -> None:
    prog = tmp_path / "p.mrl"
    prog.write_text("DELAY 0.01\n")
    bad = cli.main(["run", str(prog), "--quiet", "--scene", "word", "--cubes", "A" * 14])
    err = capsys.readouterr().err
    assert bad == cli.EXIT_USAGE and "at most 13 cubes, got 14" in err
    report = tmp_path / "r.json"
    code = cli.main(["run", str(prog), "--quiet", "--scene", "word", "--seed", "7",
                     "--cubes", "ROBOT", "--report", str(report)])  # fmt: skip
    assert code == 0
    import json

    data = json.loads(report.read_text())
    assert data["scene"]["name"] == "word" and data["scene"]["seed"] == 7
    assert sorted(data["objects"]) == ["B", "O", "O_2", "R", "T"]
    want = {c.key: c.pose for c in sc.scattered_cubes("ROBOT", 7)}
    for key, frame in data["objects"].items():  # at rest where they were put
        np.testing.assert_allclose(frame_to_pose(frame)[:2], want[key][:2], atol=2e-4)


def test_cubes_rest_where_they_were_put(model: RobotModel) -> None:
    backend = create_backend("mujoco", scene="word", seed=1, start="observation")
    try:
        np.testing.assert_allclose(backend.q, sc.OBSERVATION_Q)
        start = {k: v.copy() for k, v in backend.object_poses().items()}
        for _ in range(300):
            backend.step(np.zeros(model.nq))
        for key, pose in backend.object_poses().items():
            assert np.linalg.norm(pose[:2] - start[key][:2]) < 2e-4, key
        assert backend.arm_contact_ticks == 0
    finally:
        backend.close()


# --- the observation frame and the picks ------------------------------------------------


def _observation_q(model: RobotModel) -> np.ndarray:
    result = model.ik(frame_to_pose(np.array(sc.OBSERVATION_FRAME)), model.postures["bench"])
    assert result.ok
    return result.q


def test_the_observation_frame_is_reached_tool_down(model: RobotModel) -> None:
    q = _observation_q(model)
    assert abs(math.degrees(q[5])) < 112.0  # W1
    assert np.all(np.abs(q) < model.q_max - 0.2)
    scene = sc.build_scene("word", cubes="")
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[: model.nq] = q
    mujoco.mj_forward(m, d)  # the camera's pose is set by mj_camlight
    cam = m.camera(sc.CAMERA).id
    R = d.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])  # OpenCV camera frame
    np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-6)  # looking straight down
    np.testing.assert_allclose(R[:, 0], [0, 1, 0], atol=1e-6)  # image right = +y
    np.testing.assert_allclose(d.cam_xpos[cam], [0.56, 0.0, 0.769], atol=1e-3)


def test_every_top_marker_projects_inside_the_image(model: RobotModel) -> None:
    """From OBSERVATION_FRAME the top markers of the scatter region's extremes (every yaw)
    and of the six slots (yaw +-10 deg) project at least 15 px inside the image."""
    scene = sc.build_scene("word", cubes="")
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[: model.nq] = _observation_q(model)
    mujoco.mj_forward(m, d)  # the camera's pose is set by mj_camlight
    cam = m.camera(sc.CAMERA).id
    R = d.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    f = (sc.CAMERA_HEIGHT / 2) / math.tan(math.radians(sc.CAMERA_FOVY_DEG) / 2)
    c = np.array([(sc.CAMERA_WIDTH - 1) / 2, (sc.CAMERA_HEIGHT - 1) / 2])
    half = sc.CUBE_SIZE * markers.MARKER_FRACTION / 2
    marker = np.array([[-1, 1, 0], [1, 1, 0], [1, -1, 0], [-1, -1, 0]]) * half
    places = []
    for yaw in np.radians(np.arange(0, 90, 5)):
        e = H * (abs(math.cos(yaw)) + abs(math.sin(yaw)))
        for x in np.linspace(sc.SCATTER_X[0] + e, sc.SCATTER_X[1] - e, 5):
            for y in (-sc.SCATTER_Y + e, sc.SCATTER_Y - e):
                places.append((x, y, yaw))
    places += [(x, y, yaw) for x, y in sc.slot_centres(6) for yaw in np.radians([-10, 10])]
    for x, y, yaw in places:
        T = pose_to_matrix([x, y, sc.SLOT_Z, *sc.yaw_quat(yaw)])
        T = T @ markers.marker_in_cube("+z", sc.CUBE_SIZE)
        pc = (marker @ T[:3, :3].T + T[:3, 3] - d.cam_xpos[cam]) @ R
        uv = f * pc[:, :2] / pc[:, 2:] + c
        assert np.all(uv >= 15) and np.all(uv <= [sc.CAMERA_WIDTH - 16, sc.CAMERA_HEIGHT - 16])
        side = np.linalg.norm(uv[1] - uv[0])
        assert side == pytest.approx(46.1, abs=0.2)  # top markers face the camera


def test_tool_down_picks_reach_the_scatter_region_and_the_slots(model: RobotModel) -> None:
    """IK from the observation posture, the tool turned up to 45 deg (scatter) or 90 deg
    (slots) about the vertical: at the grasp and 20 cm above it W1 stays below 100 deg."""
    q_obs = _observation_q(model)
    xs = np.linspace(sc.SCATTER_X[0] + H, sc.SCATTER_X[1] - H, 3)
    ys = np.linspace(-sc.SCATTER_Y + H, sc.SCATTER_Y - H, 3)
    targets = [(x, y, yaw) for x in xs for y in ys for yaw in (-45, 0, 45)]
    targets += [(x, y, yaw) for x, y in sc.slot_centres(6)[[0, 2, 5]] for yaw in (-90, 0, 90)]
    for x, y, yaw in targets:
        for z in (sc.SLOT_Z, sc.SLOT_Z + 0.2):
            r = model.ik(_down(x, y, z, math.radians(yaw)), q_obs)
            assert r.ok, (x, y, z, yaw)
            assert abs(math.degrees(r.q[5])) < 100.0, (x, y, z, yaw)
            assert np.all(np.abs(r.q) < model.q_max - 0.2)


# --- rendered: every top marker is detected ----------------------------------------------


def _detect_from_observation(scene: sc.Scene, model: RobotModel, noise: float, seed: int):
    from matrol.robots.mujoco_backend import MujocoBackend
    from matrol.vision.detect import CameraIntrinsics, MarkerDetector

    backend = MujocoBackend(model, scene, q0=_observation_q(model))
    try:
        intrinsics = CameraIntrinsics.from_fovy(
            sc.CAMERA_WIDTH, sc.CAMERA_HEIGHT, sc.CAMERA_FOVY_DEG
        )
        detector = MarkerDetector(
            markers.DICTIONARY, intrinsics, sc.CUBE_SIZE * markers.MARKER_FRACTION
        )
        grey = cv2.cvtColor(backend.render_wrist_camera(), cv2.COLOR_RGB2GRAY)
        if noise:  # the tracker's camera noise model: blur, then sensor noise
            rng = np.random.default_rng(seed)
            grey = cv2.GaussianBlur(grey, (0, 0), 0.7 * noise)
            grey = np.clip(grey + rng.normal(0, 3 * noise, grey.shape), 0, 255).astype(np.uint8)
        detections = detector.detect_list(grey)
        K, T_cam = backend.camera_matrix(), backend.camera_pose()
    finally:
        backend.close()
    half = sc.CUBE_SIZE * markers.MARKER_FRACTION / 2
    marker = np.array([[-1, 1, 0], [1, 1, 0], [1, -1, 0], [-1, -1, 0]]) * half
    sizes = []
    for cube in scene.cubes:
        T = pose_to_matrix(cube.pose) @ markers.marker_in_cube("+z", sc.CUBE_SIZE)
        pc = (marker @ T[:3, :3].T + T[:3, 3] - T_cam[:3, 3]) @ T_cam[:3, :3]
        uv = pc[:, :2] / pc[:, 2:] * [K[0, 0], K[1, 1]] + K[:2, 2]
        found = [
            c for i, c in detections
            if i == markers.marker_id(cube.letter) and np.abs(c - uv).max() < 2.0
        ]  # fmt: skip
        assert found, (cube.key, "top marker not detected")
        sizes.append(np.linalg.norm(found[0] - np.roll(found[0], 1, axis=0), axis=1).mean())
    return sizes


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "noise"), [(0, 0.0), (1, 1.0), (2, 1.0)])
def test_the_observation_frame_sees_every_top_marker(model, seed: int, noise: float) -> None:
    scene = sc.build_scene("word", seed=seed, cubes="MATROLXY")
    sizes = _detect_from_observation(scene, model, noise, seed)
    assert min(sizes) > 44.0


@pytest.mark.slow
def test_the_observation_frame_sees_the_extremes(model: RobotModel) -> None:
    """Cubes at the scatter region's corners and edges (yaw 0 and 45 deg) and a full slot
    row (yaw +-10 deg), on scene "placed"'s identical bench: every top marker is detected."""
    x0, x1 = sc.SCATTER_X
    y1 = sc.SCATTER_Y
    d = H * math.sqrt(2)
    places = [(x0 + H, y1 - H, 0), (x1 - H, y1 - H, 0), (x0 + H, H - y1, 0), (x1 - H, H - y1, 0),
              (x1 - d, 0.1, 45), (x0 + d, 0.0, 45), ((x0 + x1) / 2, d - y1, 45),
              ((x0 + x1) / 2, y1 - d, 45)]  # fmt: skip
    places += [(x, y, 10 * (-1) ** i) for i, (x, y) in enumerate(sc.slot_centres(6))]
    letters = "ABCDEFGHIJKLMN"
    poses = {
        k: [x, y, sc.SLOT_Z, *sc.yaw_quat(math.radians(yaw))]
        for k, (x, y, yaw) in zip(letters, places, strict=True)
    }
    scene = sc.build_scene("placed", poses=poses)
    assert len(_detect_from_observation(scene, model, 1.0, 0)) == len(places)


def test_the_scene_offers_the_observation_posture():
    """A word program started there (`--start observation`) can look, and name a missing
    letter, before anything moves."""
    tcp = RobotModel.load().tcp_pose(np.array(sc.OBSERVATION_Q))
    dp, angle = pose_error(tcp, frame_to_pose(sc.OBSERVATION_FRAME))
    assert dp < 1e-5 and angle < 1e-4
    built = sc.build_scene("word", seed=0, cubes="ABC")
    np.testing.assert_array_equal(built.postures["observation"], sc.OBSERVATION_Q)
