"""Two programs on scene "pair" through the composition root: one MuJoCo world stepped
once a tick, each program's vision builtins on its own arm's camera, the report's robots,
and the recorder filming the whole cell."""

from __future__ import annotations

import numpy as np

from matrol.geometry.pose import frame_to_pose, pose_to_matrix
from matrol.session import RunSpec, build_run

LOOK = """! atks('A')
DELAY 0.4
! seen = np.ravel(atk_pos).copy()
MOVE HERE + [0 0 0.02]
"""


def test_each_program_sees_through_its_own_camera_in_one_world(tmp_path):
    left, right = tmp_path / "left.mrl", tmp_path / "right.mrl"
    left.write_text(LOOK)
    right.write_text(LOOK)
    film = tmp_path / "cell.gif"
    spec = RunSpec(programs=[str(left), str(right)], scene="pair", start="frame1", max_time=5,
                   record=str(film), record_size="64x48", record_fps=5)  # fmt: skip
    session = build_run(spec)
    world = session.world
    assert len(world.arms) == 2 and session.backend is world.arms[0]
    robots = session.run.robots
    assert robots[0].vision is not robots[1].vision
    captions = set()  # --record's caption: a line per robot, each its own program's
    session.scheduler.add_hook(lambda state: captions.add(tuple(session.recorder.captions())))
    assert session.execute() == "ok", session.report.error
    assert (f"robot 1 {left}:2: DELAY 0.4", f"robot 2 {right}:2: DELAY 0.4") in captions
    # Each program's camera is its own arm's: the same program, at the same posture in
    # its own base, sees cube A from two sides of the table (atk_pos: the camera frame).
    for r in robots:
        assert r.vision.arm is r.arm and r.vision.camera_stats()["frames"] >= 10
    seen = [r.namespace["seen"] for r in robots]
    assert all(s.size == 3 for s in seen) and np.linalg.norm(seen[0] - seen[1]) > 0.05
    report = session.report
    assert report.scene["name"] == "pair"
    assert [r["status"] for r in report.robots] == ["ok", "ok"]
    z0 = [r["final"]["tcp"][2] for r in report.robots]
    np.testing.assert_allclose(z0[0], z0[1], atol=1e-3)  # same program, same posture
    # Each robot's objects are in its own base frame: both name the same place in the world.
    a_world = [
        pose_to_matrix(frame_to_pose(r["base"])) @ pose_to_matrix(frame_to_pose(r["objects"]["A"]))
        for r in report.robots
    ]
    np.testing.assert_allclose(a_world[0], a_world[1], atol=1e-9)
    assert report.objects == report.robots[0]["objects"]
    assert world.time == report.sim_time_s and session.recorder.frames >= 3
    assert film.stat().st_size > 0
