"""Lab loops-stack (issue 13): the reference (a FOR loop calling a pick-and-place
subroutine) stacks the three cubes on every public and hidden seed; the starter earns at
most `lints` and `runs`; the wrong solution (the tower built on cube 1's place) loses
`stacked` alone, blamed on the GRIP 1 of its subroutine. A loop over one cube earns a
third of `grasped` and of `stacked`.

Graded in-process (grade_program, sandbox=False), on MuJoCo. MATROL_SEEDS (CI: 1) sets
how many public seeds and how many hidden ones (of two submissions, secret
"test-secret") the reference is graded on.
"""

from __future__ import annotations

from itertools import combinations
from types import SimpleNamespace

import numpy as np
import pytest
from acceptance import SOLUTIONS, assert_full_marks, assert_loses_only, hidden, public

from matrol.geometry.pose import frame_to_pose, pose_to_frame
from matrol.geometry.rotations import quat_to_matrix
from matrol.labs.checks import loops_stack
from matrol.labs.grade import grade_program
from matrol.labs.lab import load_lab
from matrol.language.ast import Span
from matrol.robots import scene
from matrol.session.build import constant

LAB = load_lab("loops-stack")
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
    assert result.score <= LAB.criterion("lints").points + LAB.criterion("runs").points
    assert "cubes A, B, C never grasped" in result.criteria["grasped"].messages[0]


@pytest.mark.slow
def test_the_wrong_solution_loses_stacked_alone_at_its_release() -> None:
    wrong = HERE / "wrong.mrl"
    line = wrong.read_text().split("\n").index("GRIP 1", 10) + 1  # the subroutine's
    result = grade_program(LAB, wrong, PUBLIC[:1])
    stacked = result.criteria["stacked"]
    assert stacked.points == 0
    message = stacked.messages[0]
    where = f"wrong.mrl:{line}:1: `GRIP 1`: "
    assert message.startswith(where + "0 of 3 levels filled (full marks: 3): levels 1, 2 and 3 ")
    assert "cube A, released here, ended" in message and "at level 1's height" in message
    assert_loses_only(result, "stacked")


def _report(objects: dict, grasps: list) -> SimpleNamespace:
    """The parts of a RunReport the checker reads: the cubes' final frames, the grasps."""
    return SimpleNamespace(objects=objects, grasps=grasps)


def _frame_at(xyz) -> list[float]:
    return pose_to_frame(np.concatenate((xyz, [1.0, 0.0, 0.0, 0.0]))).tolist()


def test_two_levels_of_three_earn_two_thirds_blamed_on_the_loose_cubes_release() -> None:
    checker = loops_stack.Checker()
    setup = checker.setup(1)
    spot = np.asarray(setup.truth["spot"])
    release = Span("two.mrl", 27, 1, 27, 7)
    checker._released = {"A": Span("two.mrl", 20, 1, 20, 7), "C": release}
    objects = {
        "A": _frame_at(spot + [0.004, 0.0, 0.0]),  # level 1, 4 mm off: in
        "B": _frame_at(spot + [0.0, 0.0, 0.051]),  # level 2
        "C": _frame_at(spot + [0.03, 0.0, 0.0]),  # beside the stack, on the bench
    }
    grasps = [{"object": k, "path": "two.mrl", "line": 19} for k in "ABC"]
    measured = checker.measure(None, _report(objects, grasps), setup)
    assert measured["grasped"].fraction == 1.0
    stacked = measured["stacked"]
    assert stacked.fraction == pytest.approx(2 / 3)
    assert stacked.value == "2 of 3 levels" and stacked.span == release
    assert stacked.message.startswith(
        "2 of 3 levels filled (full marks: 3): level 3 of the stack empty; cube C, released here, "
    )
    assert "ended 30 mm from the spot (at most 10 mm), at level 1's height" in stacked.message


def test_a_grip_that_closed_on_nothing_is_blamed_for_the_missing_cube() -> None:
    checker = loops_stack.Checker()
    setup = checker.setup(2)
    grasps = [{"object": "A", "path": "p.mrl", "line": 19},
              {"object": None, "path": "p.mrl", "line": 19}]  # fmt: skip
    grasped = checker.measure(None, _report({}, grasps), setup)["grasped"]
    assert grasped.fraction == pytest.approx(1 / 3)
    assert grasped.message == (
        "1 of 3 cubes grasped (full marks: 3): cubes B, C never grasped; "
        "this GRIP 0 closed on nothing"
    )
    assert (grasped.span.path, grasped.span.line) == ("p.mrl", 19)


def test_the_cell_is_the_seeds_alone_and_every_grasp_frame_fits_its_cube() -> None:
    setups = [loops_stack.Checker().setup(seed) for seed in (1, 2, 1, 2**32 - 1)]
    assert setups[0] == setups[2] and setups[0] != setups[1] != setups[3]
    for setup in setups:
        poses = setup.spec["cube_poses"]
        assert sorted(poses) == ["A", "B", "C"]
        grasps = np.asarray(constant(setup.globals["cubes"]), dtype=float)
        assert grasps.shape == (3, 7)
        spot = frame_to_pose(constant(setup.globals["spot"]))
        assert np.allclose(spot[:3], setup.truth["spot"], atol=1e-4)
        centres = [spot[:3]]
        for key, row in zip("ABC", grasps, strict=True):
            cube, grasp = np.asarray(poses[key]), frame_to_pose(row)
            assert np.allclose(grasp[:3], cube[:3], atol=1e-4)  # TCP at the centre
            assert cube[2] == pytest.approx(scene.BENCH_TOP + scene.CUBE_SIZE / 2)
            tool, faces = quat_to_matrix(grasp[3:]), quat_to_matrix(cube[3:])
            assert np.allclose(tool[:, 2], [0, 0, -1], atol=1e-3)  # tool down
            across = np.abs(faces[:, :2].T @ tool[:, 1])  # fingers along a cube axis
            assert max(across) == pytest.approx(1.0, abs=1e-3)
            centres.append(cube[:3])
        for a, b in combinations(centres, 2):
            assert np.linalg.norm(a[:2] - b[:2]) >= loops_stack.MIN_GAP
