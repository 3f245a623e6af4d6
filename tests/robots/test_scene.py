"""Scene generation: parameters, cube placement, the tool's frames, the cube markers."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
import pytest

from matrol.geometry.pose import pose_to_matrix
from matrol.robots import markers
from matrol.robots import scene as sc
from matrol.robots.model import RobotModel

CORNERS = np.array([[-1, 1, 0], [1, 1, 0], [1, -1, 0], [-1, -1, 0]], float)
"""ArUco corner order in the marker frame (times half the marker side)."""


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load("pa10")


def _detector() -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, markers.DICTIONARY))
    return cv2.aruco.ArucoDetector(dictionary, params)


def _project(K: np.ndarray, T_world_cam: np.ndarray, points: np.ndarray) -> np.ndarray:
    pc = (points - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]
    uv = pc[:, :2] / pc[:, 2:3]
    return uv * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]


def _marker_corners(cube_pose: np.ndarray, face: str) -> np.ndarray:
    T = pose_to_matrix(cube_pose) @ markers.marker_in_cube(face, sc.CUBE_SIZE)
    half = sc.CUBE_SIZE * markers.MARKER_FRACTION / 2
    return (half * CORNERS) @ T[:3, :3].T + T[:3, 3]


# --- parameters and errors -------------------------------------------------------------


def test_letters_map_to_markers() -> None:
    assert markers.marker_id("A") == 0 and markers.marker_id("z") == 25
    assert all(markers.letter_of(markers.marker_id(c)) == c for c in markers.LETTER_IDS)
    assert markers.letter_of(26) is None
    for bad in ("1", "?", "AB", ""):
        with pytest.raises(ValueError, match="no marker"):
            markers.marker_id(bad)


def test_cube_keys_number_repeats() -> None:
    assert sc.cube_keys("ABA") == ["A", "B", "A_2"]
    assert sc.cube_keys("AAA") == ["A", "A_2", "A_3"]
    assert sc.normalise_letters("m, a t") == "MAT"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"name": "moon"}, "unknown scene 'moon'; choose one of: default, placed, empty, word"),
        ({"cubes": "AB3"}, "no marker for '3'"),
        ({"cubes": "A" * 30}, "no room for 30 cubes"),
        ({"name": "empty", "cubes": "A"}, "scene 'empty' has no cubes"),
        ({"name": "default", "poses": {"A": [0.5, 0, 0.4]}}, "only in scene 'placed'"),
        ({"name": "placed", "cubes": "AB", "poses": {"A": [0.5, 0, 0.4]}}, "pose for cube B"),
        (
            {"name": "placed", "cubes": "A", "poses": {"A": [0.5, 0, 0.4], "B": [0.6, 0, 0.4]}},
            "poses for cubes not in the scene: B",
        ),
        ({"name": "placed", "poses": {"A": [0.5, 0, 0.4], "B": [0.51, 0, 0.4]}}, "overlap"),
        ({"name": "placed", "poses": {"A": [0.5, 0, 0.4, 0, 0, 0, 0]}}, "quaternion is zero"),
    ],
)
def test_bad_parameters_are_one_line_errors(kwargs: dict, message: str) -> None:
    name = kwargs.pop("name", "default")
    with pytest.raises(ValueError, match=message.replace("(", r"\(")) as info:
        sc.build_scene(name, **kwargs)
    assert "\n" not in str(info.value)


def test_random_cubes_are_seeded_apart_and_on_the_table() -> None:
    first = sc.random_cubes("MATR", seed=5)
    again = sc.random_cubes("MATR", seed=5)
    other = sc.random_cubes("MATR", seed=6)
    assert [c.key for c in first] == ["M", "A", "T", "R"]
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a.pose, b.pose)
    assert any(not np.allclose(a.pose, b.pose) for a, b in zip(first, other, strict=True))
    for seed in range(20):
        cubes = sc.random_cubes(sc.DEFAULT_CUBES, seed)
        xy = np.array([c.pose[:2] for c in cubes])
        assert np.all(xy[:, 0] >= sc.CUBE_REGION_X[0]) and np.all(xy[:, 0] <= sc.CUBE_REGION_X[1])
        assert np.all(np.abs(xy[:, 1]) <= sc.CUBE_REGION_Y)
        gaps = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy))
        assert gaps.min() >= sc.CUBE_MIN_DISTANCE
        for c in cubes:
            assert c.pose[2] == pytest.approx(sc.CUBE_TABLE_TOP + sc.CUBE_SIZE / 2)
            assert np.linalg.norm(c.pose[3:]) == pytest.approx(1.0)
            assert c.pose[4] == 0.0 and c.pose[5] == 0.0  # yaw only: resting on a face
        for a in cubes:
            yaw = 2 * np.arctan2(a.pose[6], a.pose[3])
            assert not any(sc._in_the_way(a.pose[:2], yaw, b.pose[:2]) for b in cubes if b is not a)


def test_a_neighbour_in_the_grasp_lane_or_the_line_of_sight_is_in_the_way() -> None:
    a = np.array([-0.65, 0.0])
    # The face toward +x at yaw 0 and at every quarter turn of it; 30 deg: the lane turns.
    for yaw in (0.0, np.pi / 2, -np.pi, 3.0):
        assert sc._in_the_way(a, yaw, a + [0.12, 0.06])
        assert not sc._in_the_way(a, yaw, a + [0.0, 0.12])
        assert not sc._in_the_way(a, yaw, a + [-0.12, 0.0])  # behind it, away from the robot
    turned = np.radians(30.0)
    assert sc._in_the_way(a, turned, a + 0.2 * np.array([np.cos(turned), np.sin(turned)]))
    # Out of the lane (the face looks 40 deg to the side) but between the cube and the camera.
    assert sc._in_the_way(a, np.radians(40.0), a + [0.2, 0.0])


def test_scenes_compile_with_their_parameters() -> None:
    default = sc.build_scene("default", seed=3, cubes="ABA")
    assert default.parameters() == {
        "name": "default",
        "seed": 3,
        "cubes": "ABA",
        "table_height": sc.CUBE_TABLE_TOP,
        "drop_height": sc.DROP_TOP,
        "cube_size": sc.CUBE_SIZE,
    }
    m = default.model
    for name in ("cube_A", "cube_B", "cube_A_2", "cube_table", "drop_shelf"):
        assert m.body(name).id > 0
    placed = sc.build_scene("placed", poses={"a": [0.5, 0.0, 0.325]})
    assert placed.letters == "A" and placed.parameters()["table_height"] == sc.BENCH_TOP
    assert placed.postures == {} and list(default.postures) == ["frame1"]
    empty = sc.build_scene("empty")
    assert empty.cubes == [] and empty.model.nbody == 12  # world, base, 7 links, tool (3)


def test_the_arm_is_pa10_xml_with_integrating_servos() -> None:
    arm = mujoco.MjModel.from_xml_path(str(RobotModel.load().mjcf_path))
    m = sc.build_scene("empty").model
    n = arm.nu
    np.testing.assert_array_equal(m.actuator_ctrlrange[:n], arm.actuator_ctrlrange)
    np.testing.assert_array_equal(m.actuator_forcerange[:n], arm.actuator_forcerange)
    kv = arm.actuator_gainprm[:n, 0]
    np.testing.assert_allclose(m.actuator_biasprm[:n, 2], -kv)
    np.testing.assert_allclose(m.actuator_gainprm[:n, 0], kv / sc.SERVO_TAU)
    assert np.all(m.actuator_dyntype[:n] == mujoco.mjtDyn.mjDYN_INTEGRATOR)
    np.testing.assert_array_equal(m.actuator_actrange[:n], arm.jnt_range)
    assert m.opt.timestep == sc.PHYSICS_DT_MAX
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


# --- the tool ----------------------------------------------------------------------------


def test_tcp_and_flange_match_the_robot_model(model: RobotModel) -> None:
    m = sc.build_scene("empty").model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    tcp, ft = m.site("tcp").id, m.site(sc.FT_SITE).id
    for _ in range(20):
        q = model.random_q(rng)
        d.qpos[: model.nq] = q
        mujoco.mj_kinematics(m, d)
        p, R = model.fk(q)
        np.testing.assert_allclose(d.site_xpos[tcp], p, atol=1e-12)
        np.testing.assert_allclose(d.site_xmat[tcp].reshape(3, 3), R, atol=1e-12)
        # The sensor frame is the flange: the tool axis, tcp_in_ft behind the TCP.
        R_ft = d.site_xmat[ft].reshape(3, 3)
        np.testing.assert_allclose(R_ft, R, atol=1e-12)
        np.testing.assert_allclose(d.site_xpos[ft] + R_ft @ [0, 0, 0.15], p, atol=1e-12)


def test_the_pads_are_centred_on_the_tcp() -> None:
    s = sc.build_scene("empty")
    m = s.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    tcp = d.site_xpos[m.site("tcp").id]
    left, right = (d.geom_xpos[m.geom(f"{j}_pad").id] for j in sc.FINGER_JOINTS)
    np.testing.assert_allclose((left + right) / 2, tcp, atol=1e-12)
    inner = np.linalg.norm(left - right) - 2 * sc.PAD_HALF[1]
    assert inner == pytest.approx(sc.FINGER_OPEN_GAP)
    np.testing.assert_allclose(s.tcp_in_ft, [0, 0, 0.15])


def test_tool_mass_properties_match_the_compiled_model() -> None:
    s = sc.build_scene("empty")
    m = s.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    root = m.body(sc.WRIST_BODY).id
    assert m.body_subtreemass[root] == pytest.approx(s.tool_mass)
    ft = m.site(sc.FT_SITE).id
    com_in_ft = d.site_xmat[ft].reshape(3, 3).T @ (d.subtree_com[root] - d.site_xpos[ft])
    np.testing.assert_allclose(com_in_ft, s.tool_com, atol=1e-12)
    np.testing.assert_allclose(m.site(sc.ACCEL_SITE).pos, s.tool_com, atol=1e-12)


def test_camera_mount_looks_along_the_approach_axis() -> None:
    s = sc.build_scene("empty")
    T = s.camera_in_tool
    np.testing.assert_allclose(T[:3, 2], [0, 0, 1], atol=1e-12)  # optical axis = tool z
    np.testing.assert_allclose(T[:3, 0], [0, 1, 0], atol=1e-12)  # image right = +tool y
    np.testing.assert_allclose(T[:3, 1], [-1, 0, 0], atol=1e-12)  # image down = -tool x
    assert T[0, 3] == pytest.approx(sc.CAMERA_OFFSET_X) and T[1, 3] == 0.0
    assert T[2, 3] < -0.05  # behind the TCP, at the palm
    m = s.model
    cam = m.camera(sc.CAMERA).id
    assert m.cam_fovy[cam] == sc.CAMERA_FOVY_DEG
    np.testing.assert_array_equal(m.cam_resolution[cam], [sc.CAMERA_WIDTH, sc.CAMERA_HEIGHT])


# --- markers -----------------------------------------------------------------------------


def test_every_face_shows_its_marker_as_documented() -> None:
    """Render each face of a cube from outside, at a random roll, and compare the
    detected corners with the projection of marker_in_cube's corners."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 320, 240
    pose = np.array([0.0, 0.0, 0.0, *sc.yaw_quat(0.3)])
    sc._add_cube(spec, sc.Cube("K", "K", pose))
    spec.worldbody.add_light(
        pos=[0, 0, 2], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    rng = np.random.default_rng(7)
    R_cube = pose_to_matrix(pose)[:3, :3]
    for face in markers.FACES:
        n = R_cube @ markers.marker_in_cube(face, sc.CUBE_SIZE)[:3, 2]
        up = rng.normal(size=3)
        up -= n * (up @ n)
        x = np.cross(up, n)
        x /= np.linalg.norm(x)
        R = np.column_stack((x, np.cross(n, x), n))  # MuJoCo camera: looks along -z = -n
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.ravel())
        spec.worldbody.add_camera(name=face, pos=(0.22 * n).tolist(), quat=quat.tolist(), fovy=45)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    f = 120 / np.tan(np.radians(45 / 2))
    K = np.array([[f, 0, 159.5], [0, f, 119.5], [0, 0, 1]])
    detector = _detector()
    with mujoco.Renderer(m, 240, 320) as renderer:
        for face in markers.FACES:
            cam = m.camera(face).id
            renderer.update_scene(d, camera=cam)
            grey = cv2.cvtColor(renderer.render(), cv2.COLOR_RGB2GRAY)
            corners, ids, _ = detector.detectMarkers(grey)
            assert ids is not None and ids.ravel().tolist() == [markers.marker_id("K")], face
            T_cam = np.eye(4)
            T_cam[:3, :3] = d.cam_xmat[cam].reshape(3, 3) @ np.diag([1, -1, -1])
            T_cam[:3, 3] = d.cam_xpos[cam]
            expected = _project(K, T_cam, _marker_corners(pose, face))
            assert np.abs(corners[0][0] - expected).max() < 0.6, face


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frame_1_sees_the_cubes_and_their_markers(seed: int) -> None:
    """From the listing's FRAME 1 every cube lies inside the image, and each marker the
    detector finds sits where the documented intrinsics and mount project it."""
    from matrol.robots.mujoco_backend import MujocoBackend

    scene = sc.build_scene("default", seed=seed, cubes="ABC")
    backend = MujocoBackend(RobotModel.load(), scene, q0=scene.postures["frame1"])
    try:
        # FRAME 1 as the listing means it: tool z (the approach) along -x, tool x up.
        np.testing.assert_allclose(
            backend.model.tcp_pose(backend.q), [0, 0, 1.1, 0.7071, 0, -0.7071, 0], atol=1e-4
        )
        K, T_cam = backend.camera_matrix(), backend.camera_pose()
        np.testing.assert_allclose(T_cam[:2, 3], sc.OBSERVATION_XY, atol=0.002)
        np.testing.assert_allclose(T_cam[:3, 1], [0, 0, -1], atol=1e-4)  # the image is upright
        w, h = backend.camera_size
        for cube in scene.cubes:
            for face in markers.FACES:
                uv = _project(K, T_cam, _marker_corners(cube.pose, face))
                assert np.all((uv > 0) & (uv < [w, h])), (cube.key, face)
        grey = cv2.cvtColor(backend.render_wrist_camera(), cv2.COLOR_RGB2GRAY)
        corners, ids, _ = _detector().detectMarkers(grey)
        found = {markers.letter_of(int(i)) for i in ids.ravel()}
        assert len(found) >= 2, found
        for c, i in zip(corners, ids.ravel(), strict=True):
            cube = next(cb for cb in scene.cubes if cb.letter == markers.letter_of(int(i)))
            errors = sorted(
                np.abs(c[0] - _project(K, T_cam, _marker_corners(cube.pose, f))).max()
                for f in markers.FACES
            )
            # A few px on the grazing top faces; the other faces are tens of px off.
            assert errors[0] < 4.0 and errors[0] < 0.2 * errors[1]
    finally:
        backend.close()
