"""Lab pick-place (issue 13, item 3): the reference picks the cube at `cube` and sets it
down at `goal`, within 10 mm and upright, without arm contact, on every public and hidden
seed; the starter earns at most `lints` and `runs`; the wrong solution (released 40 mm
along +x of the goal) loses `placed` alone, at its GRIP 1. The interface is the issue's:
GLOBAL cube goal, set by the lab, never written into the program.

Graded in-process (grade_program, sandbox=False); MATROL_SEEDS (CI: 1) sizes the seeds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from acceptance import SOLUTIONS, assert_full_marks, assert_loses_only, hidden, public

from matrol.geometry.pose import frame_to_pose
from matrol.geometry.rotations import quat_to_matrix
from matrol.labs.cell import tool_z_axis
from matrol.labs.checks import pick_place
from matrol.labs.grade import grade_program
from matrol.labs.lab import load_lab
from matrol.robots.model import RobotModel
from matrol.session.build import parse_value

LAB = load_lab("pick-place")
FOLDER = SOLUTIONS / LAB.id


@pytest.mark.slow
@pytest.mark.parametrize("hidden_seeds", [False, True], ids=["public", "hidden"])
def test_the_reference_gets_full_marks(hidden_seeds: bool) -> None:
    seeds = hidden(LAB) if hidden_seeds else public(LAB)
    assert_full_marks(grade_program(LAB, FOLDER / "solution.mrl", seeds, hidden=hidden_seeds))


@pytest.mark.slow
def test_the_starter_earns_at_most_lints_and_runs() -> None:
    result = grade_program(LAB, LAB.starter, public(LAB)[:1])
    assert result.score <= LAB.criterion("lints").points + LAB.criterion("runs").points
    assert "no GRIP 0 closed on the cube" in result.criteria["grasped"].messages[0]


@pytest.mark.slow
def test_the_wrong_solution_loses_placed_alone_at_its_grip() -> None:
    wrong = FOLDER / "wrong.mrl"
    result = grade_program(LAB, wrong, public(LAB)[:1])
    assert result.criteria["placed"].points == 0
    assert_loses_only(result, "placed")
    message = result.criteria["placed"].messages[0]
    lines = wrong.read_text().split("\n")
    release = max(n for n, text in enumerate(lines, 1) if text.startswith("GRIP 1"))
    assert message.startswith(f"wrong.mrl:{release}:1: `GRIP 1`"), message
    assert "40." in message and "within 10 mm" in message


def test_the_lab_sets_the_issues_interface() -> None:
    """`cube` grasps the cube from straight above at its centre, turned to its yaw;
    `goal` holds it at the goal spot's height; the cube is placed by RunSpec.cube_poses."""
    checker = pick_place.Checker()
    model = RobotModel.load()
    for seed in (1, 2, 3, 101):
        setup = checker.setup(seed)
        assert setup == checker.setup(seed)
        assert set(setup.globals) == {"cube", "goal"}
        start = np.array(setup.spec["cube_poses"]["A"])
        cube = frame_to_pose(parse_value("cube", setup.globals["cube"]))
        goal = frame_to_pose(parse_value("goal", setup.globals["goal"]))
        assert np.allclose(cube[:3], start[:3], atol=1e-4)
        assert math.isclose(goal[2], pick_place.CUBE_Z, abs_tol=1e-4)
        assert np.allclose(goal[:2], setup.truth["goal_spot"], atol=1e-6)
        for pose in (cube, goal):  # the tool points straight down
            assert np.allclose(tool_z_axis(pose), [0, 0, -1], atol=1e-3)
            assert model.ik(pose).ok
        yaw_cube = 2 * math.atan2(start[6], start[3])
        # the grasp frame's x axis is turned by the cube's yaw (modulo the square's 90 deg)
        x_axis = quat_to_matrix(cube[3:])[:, 0]
        turn = math.atan2(x_axis[1], x_axis[0]) - yaw_cube
        assert abs((math.degrees(turn) + 45) % 90 - 45) < 0.1
        assert np.linalg.norm(goal[:2] - start[:2]) >= pick_place.MIN_APART
