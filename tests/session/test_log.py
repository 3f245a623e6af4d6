"""The CSV log and the progress lines: what a person reads after (and during) a run."""

from __future__ import annotations

import io

import numpy as np
import pytest

from matrol.live import ProgressLines
from matrol.plot import read_log
from tests.runs import session

MOVE = "FRAME 1 = HERE + [0.1 0.2 -0.1]\nTRAJECTORY {mode}\nMOVE 1\nDELAY 0.2\n"


@pytest.mark.parametrize("mode", ["cartesian", "joint", "joint minjerk", "quintic"])
def test_the_logged_desired_pose_is_the_interpolated_one(tmp_path, mode):
    """Under TRAJECTORY joint the log's des_* used to be the goal from the first tick on
    (a 245 mm 'tracking error' in --plot); it is the trajectory's pose in every mode."""
    log = tmp_path / "l.csv"
    assert session(MOVE.format(mode=mode), "t.mrl", log=str(log)).execute() == "ok"
    columns = read_log(log)
    error = np.sqrt(sum((columns[f"tcp_{c}"] - columns[f"des_{c}"]) ** 2 for c in "xyz"))
    assert error.max() < 1e-3
    assert np.ptp(columns["des_y"]) > 0.19  # it did move


def test_the_log_names_its_robot_for_plot(tmp_path):
    log = tmp_path / "l.csv"
    session("DELAY 0.01\n", "t.mrl", log=str(log)).execute()
    assert read_log(log)["robot"] == "pa10"
    log.write_text(log.read_text().replace("robot=pa10", "robot=ur5"))
    from matrol.plot import PlotError, plot_log

    with pytest.raises(PlotError, match="the log names robot 'ur5'"):
        plot_log(read_log(log), tmp_path / "p.png")


def test_progress_lines_carry_file_line_and_text():
    run = session("FRAME 1 = HERE + [0 0 -0.2]\nSPEED 0.1\nMOVE 1\n", "slow.mrl")
    out = io.StringIO()
    run.scheduler.add_hook(ProgressLines(run.run, out).after_tick)
    assert run.execute() == "ok"
    lines = out.getvalue().splitlines()
    assert lines and lines[0].startswith("t=  1.000s slow.mrl:3 MOVE 1  tcp [")
