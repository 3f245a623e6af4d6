"""create_backend(..., start=...): where the arm starts (issue 11), bad values first."""

from __future__ import annotations

import numpy as np
import pytest

from matrol.geometry.pose import frame_to_pose, pose_error
from matrol.robots import create_backend
from matrol.robots import scene as sc
from matrol.robots.model import RobotModel


@pytest.mark.parametrize(
    ("start", "message"),
    [
        (
            "bnech",
            "no start posture 'bnech' on the kinematic backend; it offers: home, bench, "
            "frame1, observation, or a frame",
        ),
        ("[3 0 1 1 0 0 0]", "start frame [3 0 1 1 0 0 0] is out of reach"),
        ("[1 2 3]", "start frame [1 2 3]: a pose is [x y z qw qx qy qz]"),
        ("[0.1 0 x 1 0 0 0]", "is not [x y z qw qx qy qz] (7 numbers)"),
        ([0.1, 0, 1.2, 0, 0, 0, 0], "cannot normalise quaternion"),
        ("", "no start posture ''"),
    ],
)
def test_a_bad_start_is_one_line_value_error(start, message) -> None:
    with pytest.raises(ValueError) as info:
        create_backend("kinematic", start=start)
    text = str(info.value)
    assert message in text and "\n" not in text


def test_a_scene_names_its_postures_in_the_message() -> None:
    with pytest.raises(ValueError, match="it offers: home, bench, frame1, or a frame"):
        create_backend("mujoco", start="observation")
    with pytest.raises(ValueError, match="on scene 'empty'; it offers: home, bench, or a frame"):
        create_backend("mujoco", scene="empty", start="frame1")


def test_home_names_and_frames() -> None:
    model = RobotModel.load()
    assert np.array_equal(create_backend("kinematic").q, model.q_home)
    assert np.array_equal(create_backend("kinematic", start="HOME").q, model.q_home)
    frame = [0.1, 0.0, 1.2, 1.0, 0.0, 0.0, 0.0]
    for start in (frame, "[0.1, 0, 1.2, 1, 0, 0, 0]'", "0.1 0 1.2 1 0 0 0"):
        q = create_backend("kinematic", start=start).q
        dp, angle = pose_error(model.tcp_pose(q), frame_to_pose(frame))
        assert dp < 1e-4 and angle < 1e-3


def test_every_backend_and_scene_starts_at_home() -> None:
    """One start posture (issue 11): pa10.xml's home, the tool up at [0.1 0 1.2], on the
    kinematic backend and in every MuJoCo scene, both arms of "pair" included."""
    from matrol.robots import create_mujoco_world

    model = RobotModel.load()
    home = [0.1, 0.0, 1.2, 1.0, 0.0, 0.0, 0.0]
    dp, angle = pose_error(model.tcp_pose(model.q_home), frame_to_pose(home))
    assert dp < 1e-5 and angle < 1e-5
    assert np.array_equal(create_backend("kinematic").q, model.q_home)
    for scene in ("default", "placed", "empty", "word"):
        options = {"poses": {"A": [0.5, 0.0, 0.325]}} if scene == "placed" else {}
        backend = create_backend("mujoco", scene=scene, **options)
        try:
            np.testing.assert_allclose(backend.q, model.q_home, atol=1e-9, err_msg=scene)
        finally:
            backend.close()
    world = create_mujoco_world()
    try:
        for arm in world.arms:
            np.testing.assert_allclose(arm.q, model.q_home, atol=1e-9)
    finally:
        world.close()


def test_the_named_postures_on_both_backends() -> None:
    """bench (pa10.xml's keyframe) on every backend and scene; a scene's own postures
    (frame1, observation) there and on the kinematic backend, which runs any program."""
    model = RobotModel.load()
    bench = np.array([0.0, -0.1, 0.0, 1.4, 0.0, 1.2, 0.0])
    np.testing.assert_allclose(model.postures["bench"], bench)
    for name, q in (("bench", bench), ("frame1", sc.READY_Q), ("observation", sc.OBSERVATION_Q)):
        np.testing.assert_allclose(create_backend("kinematic", start=name).q, q)
    backends = {
        "frame1": create_backend("mujoco", start="frame1"),
        "bench": create_backend("mujoco", scene="empty", start="bench"),
        "word": create_backend("mujoco", scene="word", start="observation"),
    }
    try:
        np.testing.assert_allclose(backends["frame1"].q, sc.READY_Q)
        np.testing.assert_allclose(backends["bench"].q, bench)
        np.testing.assert_allclose(backends["word"].q, sc.OBSERVATION_Q)
    finally:
        for b in backends.values():
            b.close()


PICK_FROM_HOME = """FRAME cube_A = [0.5 -0.2 0.325 1 0 0 0]
FRAME 1 = [0.5 -0.2 0.325 0 0 1 0]
SPEED 0.3
GRIP 1
APPRO 1, 0.1
MOVE 1
"""


def test_a_bench_program_left_at_home_is_told_to_start_at_bench(tmp_path, capsys) -> None:
    """The tutorial's pick without its `% matrol run: --start bench` line: from home the
    tool-down line ends in a protective stop, whose hint says where such a program
    starts; with the line, the same program runs."""
    from matrol.cli import main

    path = tmp_path / "pick.mrl"
    path.write_text(PICK_FROM_HOME)
    assert main(["run", str(path), "--scene", "placed", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "error[R002]: safety stop: wrist force" in err and "Traceback" not in err
    assert "the arm started at home, the tool up" in err and "--start bench" in err
    path.write_text("% matrol run: --scene placed --start bench\n" + PICK_FROM_HOME)
    assert main(["run", str(path), "--quiet"]) == 0, capsys.readouterr().err
