"""Scene "pair" and MujocoWorld: two PA10s in one physics world, stepped once per tick, each
arm on its own joints, sensors and camera in its own base frame, and arm contact."""

from __future__ import annotations

import numpy as np
import pytest

from matrol.robots import create_mujoco_world, markers
from matrol.robots import scene as sc
from matrol.robots.backend import (
    ArmContact,
    Backend,
    ForceSensing,
    GripperSensing,
    ObjectPoses,
    SafetyStop,
    World,
    WristCamera,
)
from matrol.robots.model import RobotModel
from matrol.robots.mujoco_world import MujocoWorld

STRETCH = np.array([0.0, -0.55, 0.0, 0.0, 0.0, 0.0, 0.0])
"""Both arms leaning 32 deg toward each other, the tools 0.25 m apart above the table."""


@pytest.fixture(scope="module")
def world() -> MujocoWorld:
    w = create_mujoco_world()
    yield w
    w.close()


def test_the_pair_scene_layout() -> None:
    s = sc.build_pair_scene(seed=3, cubes="AB")
    assert s.name == "pair" and s.prefixes == ("r1_", "r2_") and s.letters == "AB"
    np.testing.assert_allclose(np.array(s.bases), np.array(sc.PAIR_BASES))
    # The cubes lie on arm 1's side of the table, where the default scene draws them.
    for cube, local in zip(s.cubes, sc.random_cubes("AB", 3), strict=True):
        assert sc.PAIR_TABLE_X[0] < cube.pose[0] < 0.0
        np.testing.assert_allclose(sc.to_base(sc.PAIR_BASES[0], cube.pose[:3]), local.pose[:3])
    params = s.parameters()
    assert params["name"] == "pair" and params["table_height"] == sc.CUBE_TABLE_TOP
    # The handover zone is 0.75 m ahead (along -x) of both arms; the drop spot on arm 2's side.
    assert params["handover_in_base"] == [[-0.75, 0.0, 1.0], [-0.75, 0.0, 1.0]]
    assert params["drop_in_base"][1] == [-0.65, 0.0, 0.905]
    assert params["drop"][0] > 0.0


def test_bad_input_is_one_line_each() -> None:
    with pytest.raises(ValueError, match="holds two arms: run one program for each"):
        sc.build_scene("pair")
    with pytest.raises(ValueError, match="scene 'pair' takes no option poses"):
        create_mujoco_world(poses={"A": [0, 0, 1]})
    with pytest.raises(ValueError, match="builds scene 'pair', not 'default'"):
        create_mujoco_world(scene="default")
    with pytest.raises(ValueError, match="no marker|letter"):
        create_mujoco_world(cubes="A%")


def test_the_world_and_its_arms_keep_the_protocols(world: MujocoWorld) -> None:
    assert isinstance(world, World) and len(world.arms) == 2
    for arm in world.arms:
        for protocol in (Backend, ForceSensing, WristCamera, GripperSensing, ObjectPoses):
            assert isinstance(arm, protocol)
        assert arm.mj_data is world.mj_data and arm.dt == world.dt
        with pytest.raises(RuntimeError, match="stepped by its world"):
            arm.step(np.zeros(7))


@pytest.mark.parametrize(("rate", "substeps"), [(1000.0, 1), (500.0, 2)])
def test_the_physics_steps_once_per_tick(rate: float, substeps: int) -> None:
    w = create_mujoco_world(rate_hz=rate, cubes="")
    calls = []
    real = w._mj

    class Counting:
        def __getattr__(self, name):
            return getattr(real, name)

        def mj_step(self, m, d):
            calls.append(d.time)
            real.mj_step(m, d)

    w._mj = Counting()
    for _ in range(10):
        w.step([np.zeros(7), np.zeros(7)])
    assert len(calls) == 10 * substeps
    assert w.mj_data.time == pytest.approx(w.time) and w.time == pytest.approx(10 / rate)
    assert all(arm.time == w.time for arm in w.arms)
    w.close()


def test_each_arm_moves_under_its_own_command_only(world: MujocoWorld) -> None:
    """The integrating servos track each arm's own commands: an arm's joints end where the
    integral of its commands puts them (within the servo's lag while one runs), whatever
    the other arm is told."""
    world.reset([sc.READY_Q, sc.READY_Q])
    q0 = [arm.q.copy() for arm in world.arms]
    turn = np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0, -0.5])
    lagged = turn * (0.2 - sc.SERVO_TAU)  # 0.2 s of it, the servo's first-order lag behind
    for _ in range(200):
        world.step([turn, np.zeros(7)])
    np.testing.assert_allclose(world.arms[0].q - q0[0], lagged, atol=1e-3)
    np.testing.assert_allclose(world.arms[1].q, q0[1], atol=5e-4)  # W1 settles under the tool
    for _ in range(200):
        world.step([np.zeros(7), turn])
    np.testing.assert_allclose(world.arms[0].q - q0[0], turn * 0.2, atol=5e-4)
    np.testing.assert_allclose(world.arms[1].q - q0[1], lagged, atol=1e-3)
    # The gripper too: arm 2's closes, arm 1's stays open.
    world.arms[1].set_gripper(0.0)
    for _ in range(800):
        world.step([np.zeros(7), np.zeros(7)])
    assert world.arms[0].grip_width() == pytest.approx(sc.FINGER_OPEN_GAP, abs=1e-3)
    assert world.arms[1].grip_width() < 0.01


def test_each_camera_sees_from_its_own_wrist(world: MujocoWorld) -> None:
    """Both arms at FRAME 1 in their own base frames: each camera's picture, read with that
    arm's camera pose, puts every cube it sees where the simulator has it in that arm's
    base frame (arm 1 sees them 0.65 m ahead, arm 2 0.85 m ahead)."""
    import cv2

    from matrol.vision.detect import MarkerDetector
    from matrol.vision.scan import scan_cubes
    from matrol.vision.session import BackendCamera

    world.reset([sc.READY_Q, sc.READY_Q])
    for arm in world.arms:
        np.testing.assert_allclose(arm.model.tcp_pose(arm.q)[:3], [0.0, 0.0, 1.1], atol=1e-3)
        camera = BackendCamera(arm)
        gray = cv2.cvtColor(camera.capture(), cv2.COLOR_RGB2GRAY)
        detector = MarkerDetector(markers.DICTIONARY, camera.intrinsics, 0.0375)
        seen = scan_cubes(gray, detector, arm.camera_pose(), sc.CUBE_SIZE, markers.letter_of)
        truth = arm.object_poses()
        assert sorted(c.letter for c in seen) == ["A", "B", "C"]
        for cube in seen:
            np.testing.assert_allclose(cube.pos, truth[cube.letter][:3], atol=0.01)
    a1, a2 = (arm.object_poses()["A"] for arm in world.arms)
    assert a1[0] == pytest.approx(-0.75 - a2[0] - 0.75, abs=1e-9)  # turned about z, 1.5 m


def test_touching_arms_stop_both() -> None:
    w = MujocoWorld(sc.build_pair_scene(cubes=""), q0s=[STRETCH, STRETCH])
    lean = np.array([0.0, -0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ArmContact) as caught:
        for _ in range(2000):
            w.step([lean, lean])
    assert caught.value.arms == (0, 1)
    assert "arms 1 and 2 touched" in str(caught.value)
    assert 0.2 < w.time < 0.6  # the tools meet, no sooner
    for arm in w.arms:
        np.testing.assert_array_equal(arm._ctrl, 0.0)  # both halted, holding where they are
        np.testing.assert_allclose(arm._act, arm.q)
    fields = w.report_fields()
    [contact] = fields["limits"]["arm_contacts"]
    assert [sorted(a) for a in fields["limits"]["arms"]] == [
        sorted(w.arms[0].report_fields()["limits"])
    ] * 2  # each arm's own limits, as one arm reports them
    assert contact["arms"] == [1, 2] and all(g.startswith(("r1_", "r2_")) for g in contact["geoms"])
    w.close()


def _put_cube_on(w: MujocoWorld, geom: str) -> None:
    """Cube A moved onto `geom` (overlapping it), at rest, and the contacts found."""
    m, d = w.mj_model, w.mj_data
    adr = int(m.jnt_qposadr[m.joint("cube_A").id])
    d.qpos[adr : adr + 3] = d.geom_xpos[m.geom(geom).id]
    d.qvel[:] = 0.0
    w._mj.mj_forward(m, d)


def test_a_cube_one_arm_holds_may_touch_only_the_other_arms_fingers(monkeypatch) -> None:
    w = MujocoWorld(sc.build_pair_scene(cubes="A"))
    held = {"key": "A"}
    monkeypatch.setattr(w.arms[0], "held_object", lambda: held["key"])
    monkeypatch.setattr(w.arms[1], "held_object", lambda: None)
    _put_cube_on(w, "r2_finger_left_pad")  # the handover: arm 2's fingers on arm 1's cube
    assert w.mj_data.ncon > 0
    w._check_contacts()
    _put_cube_on(w, "r2_link4")  # arm 1's cube on arm 2's forearm
    with pytest.raises(ArmContact, match="arms 1 and 2 touched \\(cube_A on r2_link4\\)"):
        w._check_contacts()
    held["key"] = None  # a cube nobody holds is the cell's: the single backend's rules
    w._check_contacts()
    w.close()


def test_each_wrench_is_in_its_own_base_frame() -> None:
    """The same push in the world on both tools: arm 2 (unturned) reads it as it is, arm 1
    (turned half a turn about z) with x and y reversed."""
    w = MujocoWorld(sc.build_pair_scene(cubes=""))
    m, d = w.mj_model, w.mj_data
    for prefix in sc.PAIR_PREFIXES:
        d.xfrc_applied[m.body(prefix + sc.WRIST_BODY).id, :3] = [5.0, 1.0, 2.0]
    for _ in range(50):
        w.step([np.zeros(7), np.zeros(7)])
    np.testing.assert_allclose(w.arms[1].wrench[:3], [5.0, 1.0, 2.0], atol=0.02)
    np.testing.assert_allclose(w.arms[0].wrench[:3], [-5.0, -1.0, 2.0], atol=0.02)
    w.close()


def test_one_arms_protective_stop_names_that_arm() -> None:
    """A 0.1 mN limit (a free tool reads 1e-15 N at rest, mN while it moves): only the arm
    that moves trips it, and the SafetyStop says which."""
    w = MujocoWorld(sc.build_pair_scene(cubes=""), max_force=1e-4)
    shake = np.array([0.0, 0.0, 0.0, 0.0, 3.0, 3.0, 3.0])
    with pytest.raises(SafetyStop, match="passed the 0.0001 N limit") as caught:
        for _ in range(200):
            w.step([np.zeros(7), shake])
    assert not isinstance(caught.value, ArmContact) and caught.value.arm == 1
    w.close()


def test_start_postures_for_both_arms_or_one_each() -> None:
    home = RobotModel.load("pa10").q_home
    w = create_mujoco_world(cubes="", start="home")
    for arm in w.arms:
        np.testing.assert_allclose(arm.q, home)
    w.close()
    w = create_mujoco_world(cubes="", start=[None, "frame1"])
    np.testing.assert_allclose(w.arms[0].q, home)
    np.testing.assert_allclose(w.arms[1].q, sc.READY_Q)
    w.close()
    with pytest.raises(ValueError, match="no start posture 'sideways' on scene 'pair'"):
        create_mujoco_world(start="sideways")
