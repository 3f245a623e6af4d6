"""RobotModel: the PA10 figures, pinocchio/MuJoCo parity, the update cache, IK."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from matrol.geometry.rotations import quat_to_matrix
from matrol.robots.model import RobotModel

TOOL = 0.08 + 0.15  # wrist to flange, flange to TCP


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load("pa10")


@pytest.fixture(scope="module")
def mj(model: RobotModel) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(model.mjcf_path))


def test_pa10_figures(model: RobotModel) -> None:
    assert model.name == "pa10" and model.nq == 7
    assert model.joint_names == ["S1", "S2", "S3", "E1", "E2", "W1", "W2"]
    limits_deg = [177, 94, 174, 137, 255, 165, 255]
    np.testing.assert_allclose(model.q_max, np.radians(limits_deg), rtol=1e-12)
    np.testing.assert_allclose(model.q_min, -np.radians(limits_deg), rtol=1e-12)
    np.testing.assert_allclose(model.qd_max, [1, 1, 2, 2, 2 * np.pi, 2 * np.pi, 2 * np.pi])
    for value in (model.v_max, model.w_max, model.a_max, model.alpha_max, model.j_max):
        assert value > 0.0


@pytest.mark.parametrize(
    ("q", "tcp"),
    [
        # Straight up: all the link lengths add up.
        ({}, [0, 0, 0.315 + 0.45 + 0.50 + TOOL]),
        # S2 at 90 deg: the arm lies along +x at shoulder height.
        ({1: np.pi / 2}, [0.45 + 0.50 + TOOL, 0, 0.315]),
        # E1 at 90 deg: forearm and tool along +x at elbow height.
        ({3: np.pi / 2}, [0.50 + TOOL, 0, 0.315 + 0.45]),
        # W1 at 90 deg: the tool along +x at wrist height.
        ({5: np.pi / 2}, [TOOL, 0, 0.315 + 0.45 + 0.50]),
    ],
)
def test_link_lengths(model: RobotModel, q: dict[int, float], tcp: list[float]) -> None:
    qv = np.zeros(model.nq)
    for i, v in q.items():
        qv[i] = v
    pos, _ = model.fk(qv)
    np.testing.assert_allclose(pos, tcp, atol=1e-12)


def test_tool_z_is_the_approach_axis(model: RobotModel) -> None:
    # With W1 at 90 deg the tool points along +x, away from the wrist.
    q = np.zeros(model.nq)
    q[5] = np.pi / 2
    _, R = model.fk(q)
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)


def test_home_and_bench_are_sensible_ready_postures(model: RobotModel) -> None:
    """home: the tool straight up at [0.1 0 1.2], every joint 0.2 rad inside its limits;
    bench: in front (x 0.5 to 0.7) at table height (z 0.6 to 1), the tool down."""
    assert set(model.postures) == {"bench"}
    for name, q in (("home", model.q_home), ("bench", model.postures["bench"])):
        assert np.all(q > model.q_min + 0.2) and np.all(q < model.q_max - 0.2), name
        # Median manipulability over the joint space is about 0.08.
        assert model.manipulability(q) > 0.1, name
    pos, rot = model.fk(model.q_home)
    np.testing.assert_allclose(pos, [0.1, 0.0, 1.2], atol=1e-6)
    np.testing.assert_allclose(rot[:, 2], [0.0, 0.0, 1.0], atol=1e-6)  # tool z up
    pos, rot = model.fk(model.postures["bench"])
    assert 0.5 <= np.hypot(pos[0], pos[1]) <= 0.7 and pos[0] > 0.0
    assert 0.6 <= pos[2] <= 1.0 and rot[2, 2] < -0.5  # tool z down


def test_mjcf_carries_the_same_limits_for_mujoco(model: RobotModel, mj: mujoco.MjModel) -> None:
    names = [mj.joint(i).name for i in range(mj.njnt)]
    assert names == model.joint_names
    np.testing.assert_allclose(mj.jnt_range[:, 0], model.q_min, rtol=1e-12)
    np.testing.assert_allclose(mj.jnt_range[:, 1], model.q_max, rtol=1e-12)
    # Velocity actuators a1..a7 on S1..W2, saturating at the joint speed limits.
    assert [mj.actuator(i).name for i in range(mj.nu)] == [f"a{i}" for i in range(1, 8)]
    np.testing.assert_array_equal(mj.actuator_trnid[:, 0], np.arange(7))
    np.testing.assert_allclose(mj.actuator_ctrlrange[:, 1], model.qd_max, rtol=1e-12)
    np.testing.assert_allclose(mj.actuator_ctrlrange[:, 0], -model.qd_max, rtol=1e-12)
    np.testing.assert_allclose(mj.key("home").qpos, model.q_home)


def test_every_site_is_on_a_jointed_body(mj: mujoco.MjModel) -> None:
    # pinocchio 4.1.0 loses an offset for a site two jointless bodies deep (DESIGN.md).
    for i in range(mj.nsite):
        assert mj.body_jntnum[mj.site_bodyid[i]] > 0, mj.site(i).name


def test_pinocchio_and_mujoco_agree(model: RobotModel, mj: mujoco.MjModel) -> None:
    data = mujoco.MjData(mj)
    site = mj.site("tcp").id
    jp, jr = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = model.random_q(rng)
        data.qpos[:] = q
        mujoco.mj_kinematics(mj, data)
        mujoco.mj_comPos(mj, data)
        mujoco.mj_jacSite(mj, data, jp, jr, site)
        model.update(q)
        np.testing.assert_allclose(model.tcp_pos, data.site_xpos[site], rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            model.tcp_rot, data.site_xmat[site].reshape(3, 3), rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(model.jacobian, np.vstack((jp, jr)), rtol=0, atol=1e-9)


def test_jacobian_matches_finite_differences(model: RobotModel) -> None:
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(20):
        q = model.random_q(rng)
        model.update(q)
        fd = np.empty((6, model.nq))
        for i in range(model.nq):
            dq = np.zeros(model.nq)
            dq[i] = h
            p1, R1 = model.fk(q + dq)
            p0, R0 = model.fk(q - dq)
            fd[:3, i] = (p1 - p0) / (2 * h)
            fd[3:, i] = pin.log3(R1 @ R0.T) / (2 * h)
        np.testing.assert_allclose(model.jacobian, fd, rtol=0, atol=1e-8)


def test_update_refreshes_the_cache_in_place(model: RobotModel) -> None:
    pos, rot, jac = model.tcp_pos, model.tcp_rot, model.jacobian
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = model.random_q(rng)
        model.update(q)
        p, R = model.fk(q)
        # The references taken before update() see the new values.
        np.testing.assert_allclose(pos, p, atol=1e-15)
        np.testing.assert_allclose(rot, R, atol=1e-15)
        np.testing.assert_allclose(jac, model.tcp_jacobian(q), atol=1e-15)
    assert pos is model.tcp_pos and rot is model.tcp_rot and jac is model.jacobian


def test_convenience_calls_leave_the_cache_alone(model: RobotModel) -> None:
    model.update(model.q_home)
    before = model.tcp_pos.copy(), model.tcp_rot.copy(), model.jacobian.copy()
    q = np.zeros(model.nq)
    model.fk(q)
    model.tcp_pose(q)
    model.manipulability(q)
    model.ik(model.tcp_pose(model.q_home + 0.1))
    for cached, saved in zip((model.tcp_pos, model.tcp_rot, model.jacobian), before, strict=True):
        np.testing.assert_array_equal(cached, saved)


def test_tcp_pose_is_scalar_first_with_w_nonnegative(model: RobotModel) -> None:
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = model.random_q(rng)
        pose = model.tcp_pose(q)
        p, R = model.fk(q)
        assert pose.shape == (7,) and pose[3] >= 0.0
        np.testing.assert_allclose(pose[:3], p, atol=1e-15)
        np.testing.assert_allclose(quat_to_matrix(pose[3:]), R, atol=1e-12)


def test_manipulability_vanishes_stretched_up(model: RobotModel) -> None:
    assert model.manipulability(np.zeros(model.nq)) < 1e-12


def test_ik_reaches_random_poses(model: RobotModel) -> None:
    rng = np.random.default_rng(4)
    for _ in range(30):
        target = model.tcp_pose(model.random_q(rng, margin=0.05))
        result = model.ik(target)
        assert result.ok, result
        assert np.all(result.q >= model.q_min) and np.all(result.q <= model.q_max)
        p, R = model.fk(result.q)
        assert np.linalg.norm(p - target[:3]) < 1e-5
        assert np.linalg.norm(pin.log3(quat_to_matrix(target[3:]) @ R.T)) < 1e-4
        assert result.pos_err < 1e-5 and result.ori_err < 1e-4


def test_ik_starts_near_q0(model: RobotModel) -> None:
    q0 = model.q_home
    result = model.ik(model.tcp_pose(q0 + 0.02), q0)
    assert result.ok and np.max(np.abs(result.q - q0)) < 0.2


def test_ik_reports_an_unreachable_pose(model: RobotModel) -> None:
    target = model.tcp_pose(model.q_home)
    target[0] += 3.0
    result = model.ik(target, restarts=3)
    assert not result.ok
    assert result.pos_err > 1.0
    assert np.all(result.q >= model.q_min) and np.all(result.q <= model.q_max)
