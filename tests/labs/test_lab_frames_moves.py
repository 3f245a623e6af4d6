"""Lab frames-moves (issue 13): the reference passes p1, p2, p3 within 2 mm at 0.2 m/s on
every public and hidden seed; the starter earns at most `lints` and `runs`; the wrong
solution (no SPEED) loses `slow` alone, at the MOVE that went too fast. Every seed's
points are reachable, apart from each other, and drawn purely from the seed.

Graded in-process (grade_program, sandbox=False); MATROL_SEEDS (CI: 1) sizes the seeds.
"""

from __future__ import annotations

import numpy as np
import pytest
from acceptance import SOLUTIONS, assert_full_marks, assert_loses_only, hidden, line_of, public

from matrol.geometry.pose import frame_to_pose
from matrol.labs.checks import frames_moves
from matrol.labs.grade import grade_program
from matrol.labs.lab import load_lab
from matrol.robots.model import RobotModel
from matrol.session.build import parse_value

LAB = load_lab("frames-moves")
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
    assert "was not passed" in result.criteria["passed"].messages[0]


@pytest.mark.slow
def test_the_wrong_solution_loses_slow_alone_at_a_move() -> None:
    wrong = FOLDER / "wrong.mrl"
    result = grade_program(LAB, wrong, public(LAB)[:1])
    assert result.criteria["slow"].points == 0
    assert_loses_only(result, "slow")
    message = result.criteria["slow"].messages[0]
    moves = {line_of(wrong, f"MOVE {p}") for p in ("p2", "p3")}
    assert any(message.startswith(f"wrong.mrl:{n}:1: `MOVE") for n in moves), message
    assert "m/s" in message and "0.25" in message


def test_setup_is_pure_and_every_point_is_reachable_and_apart() -> None:
    checker = frames_moves.Checker()
    model = RobotModel.load()
    for seed in (1, 2, 3, 101, 2**32 - 1):
        first, again = checker.setup(seed), checker.setup(seed)
        assert first == again
        points = [frame_to_pose(parse_value(n, first.globals[n])) for n in frames_moves.NAMES]
        for pose in points:
            assert model.ik(pose).ok, (seed, pose)
        for a in range(3):
            for b in range(a + 1, 3):
                assert np.linalg.norm(points[a][:3] - points[b][:3]) >= frames_moves.MIN_APART
    assert checker.setup(1).globals != checker.setup(2).globals
