"""The ROS habit: a frame written as a Hamilton quaternion. MatRoL reads [qw qx qy qz] as
Matlab's quat2dcm does, the mirror image; when the frame the program wrote cannot be
reached by a straight line but its mirror can, the error says so and shows the mirror."""

from __future__ import annotations

from tests.runs import session


def test_a_refused_line_names_the_mirrored_frame_that_would_work():
    # From the bench posture (tool forward and down), as a ROS user's first program runs.
    run = session("FRAME 1 = [0.5 0 0.8 0.707 0 0.707 0]\nMOVE 1\n", "ros.mrl", start="bench")
    assert run.execute() == "error"
    message = run.error.message
    assert (run.error.span.line, run.error.span.col) == (2, 1)
    assert "takes joint W1 past its limit" in message
    assert (
        "if the quaternion was written as ROS or Eigen write one, the frame meant is "
        "[0.500 0.000 0.800 0.707 0.000 -0.707 0.000], and that one works" in message
    )
    assert "quat2dcm" in message
    ok = session("FRAME 1 = [0.5 0 0.8 0.707 0 -0.707 0]\nMOVE 1\n", "mirror.mrl", start="bench")
    assert ok.execute() == "ok"  # and it does


def test_no_mirror_is_offered_when_it_would_not_work_either():
    run = session("FRAME 1 = [3 0 0.8 0.707 0 0.707 0]\nMOVE 1\n", "far.mrl")
    assert run.execute() == "error"
    assert "out of reach" in run.error.message and "ROS" not in run.error.message
