"""Lab trajectory (issue 13): the reference (TRAJECTORY JOINT at full speed) reaches the
target on every public and hidden seed; the starter earns at most `lints` and `runs`;
the wrong solution (the right move at SPEED 0.1) loses `in_time` alone. Every seed's
target is one a straight MOVE refuses from the lab's start and the IK reaches.

Graded in-process (grade_program, sandbox=False). MATROL_SEEDS (CI: 1) sets how many
public seeds and how many hidden ones (of two submissions, secret "test-secret") the
reference is graded on.
"""

from __future__ import annotations

import numpy as np
import pytest
from acceptance import SOLUTIONS, assert_full_marks, assert_loses_only, hidden, public

from matrol.geometry.pose import frame_to_pose
from matrol.labs.checks import trajectory
from matrol.labs.grade import grade_program
from matrol.labs.lab import load_lab
from matrol.robots import start_posture
from matrol.session.build import constant

LAB = load_lab("trajectory")
HERE = SOLUTIONS / LAB.id
PUBLIC = public(LAB)


@pytest.mark.slow
@pytest.mark.parametrize("hidden_scenes", [False, True], ids=["public", "hidden"])
def test_the_reference_gets_full_marks(hidden_scenes) -> None:
    seeds = hidden(LAB) if hidden_scenes else PUBLIC
    assert_full_marks(grade_program(LAB, HERE / "solution.mrl", seeds, hidden=hidden_scenes))


@pytest.mark.slow
def test_the_starter_earns_at_most_lints_and_runs() -> None:
    result = grade_program(LAB, LAB.starter, PUBLIC[:1])
    lints, runs = LAB.criterion("lints").points, LAB.criterion("runs").points
    assert result.score <= lints + runs
    message = result.criteria["reached"].messages[0]  # blamed on its last motion
    assert message.startswith("starter.mrl:3:1: `MOVE [0.5 0 0.7 0 0 1 0]`: the TCP ended ")


@pytest.mark.slow
def test_the_wrong_solution_loses_in_time_alone() -> None:
    result = grade_program(LAB, HERE / "wrong.mrl", PUBLIC[:1])
    assert result.criteria["in_time"].points == 0
    assert "over the budget of 8 s" in result.criteria["in_time"].messages[0]
    assert_loses_only(result, "in_time")


def test_a_straight_move_to_the_target_is_refused_at_its_line(tmp_path) -> None:
    naive = tmp_path / "naive.mrl"
    naive.write_text("GLOBAL target\nSPEED 1\nMOVE target\n")
    result = grade_program(LAB, naive, [1])
    runs, reached = result.criteria["runs"], result.criteria["reached"]
    assert runs.points == 0 and reached.points == 0
    assert runs.messages[0].startswith("naive.mrl:3:1: `MOVE target`: error[R001]")
    assert "TRAJECTORY JOINT gets there" in runs.messages[0]
    assert "the TCP ended" in reached.messages[0] and "(seed 1)" in reached.messages[0]


def test_stopping_short_is_blamed_on_the_last_motion(tmp_path) -> None:
    short = tmp_path / "short.mrl"
    short.write_text("GLOBAL target\nSPEED 1\nTRAJECTORY joint\nAPPRO target, 0.02\n")
    reached = grade_program(LAB, short, [2]).criteria["reached"]
    assert reached.points == 0
    where = "short.mrl:4:1: `APPRO target, 0.02`: "
    assert reached.messages[0].startswith(where + "the TCP ended 20.0 mm")


def test_a_program_without_the_global_is_graded_not_crashed(tmp_path) -> None:
    blind = tmp_path / "blind.mrl"
    blind.write_text("MOVE [0.5 0 0.7 0 0 1 0]\n")
    result = grade_program(LAB, blind, [3])
    assert result.criteria["runs"].points == LAB.criterion("runs").points
    assert result.criteria["reached"].points == 0
    assert result.score == LAB.criterion("lints").points + LAB.criterion("runs").points


def test_every_target_is_the_seeds_alone_refused_straight_and_reachable() -> None:
    model = trajectory._model()
    q0 = start_posture(model, trajectory.START, {}, "the kinematic backend")
    setups = [trajectory.Checker().setup(seed) for seed in (1, 2, 1, 2**32 - 1)]
    assert setups[0] == setups[2] and setups[0] != setups[1] != setups[3]
    for setup in setups:
        assert setup.spec == {"start": LAB.run["start"]}
        pose = frame_to_pose(constant(setup.globals["target"]))  # what the program reads
        assert np.allclose(pose, setup.truth["pose"])
        x, y, z = pose[:3]
        assert -0.45 <= x <= -0.30 and abs(y) <= 0.35 and 0.40 <= z <= 0.65
        assert model.ik(pose, q0=q0).ok
        assert trajectory.straight_refused(model, q0, pose)
