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
        ("observation", "no start posture 'observation' on the kinematic backend; it offers: home"),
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
    with pytest.raises(ValueError, match="it offers: home, frame1, or a frame"):
        create_backend("mujoco", start="observation")
    with pytest.raises(ValueError, match="on scene 'empty'; it offers: home, or a frame"):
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


def test_mujoco_scenes_start_where_asked() -> None:
    model = RobotModel.load()
    backends = {
        "default": create_backend("mujoco"),
        "home": create_backend("mujoco", start="home"),
        "frame1": create_backend("mujoco", start="frame1"),
        "word": create_backend("mujoco", scene="word", start="observation"),
        "empty": create_backend("mujoco", scene="empty"),
    }
    try:
        np.testing.assert_allclose(backends["default"].q, sc.READY_Q)  # the scene's own
        np.testing.assert_allclose(backends["frame1"].q, sc.READY_Q)
        np.testing.assert_allclose(backends["home"].q, model.q_home)
        np.testing.assert_allclose(backends["word"].q, sc.OBSERVATION_Q)
        np.testing.assert_allclose(backends["empty"].q, model.q_home)
    finally:
        for b in backends.values():
            b.close()
