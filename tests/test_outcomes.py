"""matrol.outcomes on hand-made objects dicts: the listing's release, the word row, the
bystanders, servo episodes. No MuJoCo: frames are written as a program writes them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from matrol import outcomes, resources
from matrol.geometry.pose import frame_to_pose, pose_to_frame
from matrol.geometry.rotations import quat_from_axis_angle, quat_mul
from matrol.language import ast
from matrol.language.loader import load_program
from matrol.robots import scene as sc


def _frame(x: float, y: float, z: float = sc.SLOT_Z, yaw_deg: float = 0.0, tilt_deg=0.0):
    """The MatRoL frame of a cube at (x, y, z), turned by yaw about the vertical, then
    tipped by tilt about its own x axis."""
    q = quat_mul(
        quat_from_axis_angle([0, 0, 1], math.radians(yaw_deg)),
        quat_from_axis_angle([1, 0, 0], math.radians(tilt_deg)),
    )
    return pose_to_frame(np.concatenate(([x, y, z], q))).tolist()


def _row(word: str, offsets=None) -> dict:
    """Cubes exactly in the slots of `word` (keys as scene.cube_keys), each moved by
    offsets[i] = (dx, dy, yaw_deg, tilt_deg) when given."""
    out = {}
    for i, (key, (x, y)) in enumerate(
        zip(sc.cube_keys(word), sc.slot_centres(len(word)), strict=True)
    ):
        dx, dy, yaw, tilt = (offsets or {}).get(i, (0.0, 0.0, 0.0, 0.0))
        out[key] = _frame(x + dx, y + dy, yaw_deg=yaw, tilt_deg=tilt)
    return out


# --- measures ----------------------------------------------------------------------------


def test_frames_are_read_as_frames_not_poses():
    frame = _frame(0.4, 0.0, yaw_deg=30.0)
    assert outcomes.yaw_deg(frame_to_pose(frame)) == pytest.approx(30.0)
    assert outcomes.cube_pose({"A": frame}, "A") == pytest.approx(frame_to_pose(frame))
    assert outcomes.cube_pose({"A": frame}, "B") is None


def test_quarter_turns():
    for angle, want in [(0, 0), (89, 1), (-89, 1), (91, 1), (45, 45), (180, 0), (-10, 10)]:
        assert outcomes.quarter_turn_deg(angle) == pytest.approx(want), angle


def test_tilt_either_way_up_and_small_angles_kept():
    pose = frame_to_pose(_frame(0, 0, tilt_deg=1e-6))
    assert outcomes.tilt_deg(pose) == pytest.approx(1e-6, rel=1e-6)  # atan2, not acos
    assert outcomes.tilt_deg(frame_to_pose(_frame(0, 0, tilt_deg=180.0))) == pytest.approx(0.0)
    assert outcomes.tilt_deg(frame_to_pose(_frame(0, 0, tilt_deg=30.0))) == pytest.approx(30.0)
    assert outcomes.tilt_deg(frame_to_pose(_frame(0, 0, tilt_deg=90.0))) == pytest.approx(90.0)


# --- the listing's release -------------------------------------------------------------


def test_listing_frame_2_is_the_programs():
    program = load_program(resources.data_dir("programs") / "visual_servo.mrl")
    [frame_2] = [s for s in program.body if isinstance(s, ast.FrameDef) and s.key == 2]
    from matrol.runtime.compiler import compile_expr
    from matrol.runtime.values import OPERATORS

    value = eval(compile_expr(frame_2.value), dict(OPERATORS))  # noqa: S307 - a constant
    np.testing.assert_allclose(np.ravel(value), sc.LISTING_FRAME_2)


def test_a_cube_released_at_frame_2():
    x, y, z = sc.LISTING_FRAME_2[:3]
    r = outcomes.listing_release({"A": _frame(x, y, sc.DROP_TOP + 0.025), "B": _frame(0, 0)})
    assert r.ok and r.why == "" and r.err_m == pytest.approx(0.0, abs=1e-12)
    assert r.tilt_deg == pytest.approx(0.0, abs=1e-9)
    assert r.position == pytest.approx((x, y, sc.DROP_TOP + 0.025))


def test_the_release_is_horizontal_and_toleranced():
    x, y, _ = sc.LISTING_FRAME_2[:3]
    r = outcomes.listing_release({"A": _frame(x + 0.009, y - 0.012, 0.2)})  # 15 mm off
    assert r.err_m == pytest.approx(0.015) and not r.ok
    assert outcomes.listing_release({"A": _frame(x + 0.014, y, 0.2)}).ok  # height ignored
    tilted = outcomes.listing_release({"A": _frame(x, y, yaw_deg=40.0, tilt_deg=12.0)})
    assert not tilted.ok and tilted.tilt_deg == pytest.approx(12.0)
    assert "tilted 12.0 deg" in tilted.why and tilted.why.startswith("A at [")


def test_a_missing_cube_is_no_release():
    r = outcomes.listing_release({"B": _frame(*sc.LISTING_FRAME_2[:3])})
    assert not r.ok and r.position is None and r.err_m == math.inf
    assert r.why == "cube A is not among the objects"


# --- the word row ------------------------------------------------------------------------


def test_cubes_exactly_in_the_slots_score_zero():
    row = outcomes.word_row("robot", _row("ROBOT"))
    assert row.ok and row.why == "" and row.word == "ROBOT"
    assert row.max_pos_err_m == pytest.approx(0.0, abs=1e-12)
    assert row.max_yaw_err_deg == pytest.approx(0.0, abs=1e-9)
    assert [s.key for s in row.slots] == ["R", "O", "B", "O_2", "T"]
    assert row.used == {"R", "O", "B", "O_2", "T"}
    assert [s.target[1] for s in row.slots] == pytest.approx(sc.slot_centres(5)[:, 1])


def test_a_cube_11_mm_off_fails():
    row = outcomes.word_row("CUBE", _row("CUBE", {2: (0.0, 0.011, 0.0, 0.0)}))
    assert not row.ok and [s.ok for s in row.slots] == [True, True, False, True]
    assert row.slots[2].pos_err_m == pytest.approx(0.011)
    assert "slot 3 (B): B 11.0 mm" in row.why
    assert outcomes.word_row("CUBE", _row("CUBE", {2: (0.007, 0.007, 0.0, 0.0)})).ok  # 9.9 mm


def test_yaw_counts_modulo_a_quarter_turn():
    row = outcomes.word_row("AB", _row("AB", {0: (0, 0, 89.0, 0), 1: (0, 0, -171.0, 0)}))
    assert [s.yaw_err_deg for s in row.slots] == pytest.approx([1.0, 9.0])
    assert row.ok
    assert not outcomes.word_row("AB", _row("AB", {1: (0, 0, 100.5, 0)})).ok  # 10.5 deg


def test_a_tilted_cube_fails():
    row = outcomes.word_row("AB", _row("AB", {1: (0, 0, 0, 11.0)}))
    assert not row.ok and row.slots[1].tilt_deg == pytest.approx(11.0)
    assert outcomes.word_row("AB", _row("AB", {1: (0, 0, 0, 9.0)})).ok


def test_repeated_letters_are_matched_by_the_nearest_assignment():
    (x0, y0), (_, y1), (_, y2) = sc.slot_centres(3)
    # O_2 sits in slot 0 and O in slot 2: crossing them is the nearest assignment.
    objects = {"O": _frame(x0, y2 + 0.004), "X": _frame(x0, y1), "O_2": _frame(x0, y0)}
    row = outcomes.word_row("OXO", objects)
    assert [s.key for s in row.slots] == ["O_2", "X", "O"] and row.ok
    assert row.slots[2].pos_err_m == pytest.approx(0.004)
    # A third O far away is left over, a bystander.
    objects["O_3"] = _frame(0.6, 0.0)
    row = outcomes.word_row("OXO", objects)
    assert row.used == {"O", "O_2", "X"} and row.ok


def test_the_assignment_minimises_the_sum_not_each_cube_greedily():
    (x, ya), _ = sc.slot_centres(2)  # slot 1 is 70 mm along +y
    # P lies 40 mm from slot 0 and 30 mm from slot 1, P_2 110 and 40 mm: P taking its
    # nearest slot (1) would leave P_2 110 mm from slot 0; the least sum is 40 + 40.
    objects = {"P": _frame(x, ya + 0.040), "P_2": _frame(x, ya + 0.110)}
    row = outcomes.word_row("PP", objects)
    assert [s.key for s in row.slots] == ["P", "P_2"]
    assert [s.pos_err_m for s in row.slots] == pytest.approx([0.040, 0.040])


def test_a_missing_cube_fails_clearly():
    objects = _row("ROBOT")
    del objects["O_2"]
    row = outcomes.word_row("ROBOT", objects)
    assert not row.ok and row.missing == "O"
    assert sum(s.key is None for s in row.slots) == 1
    empty = next(s for s in row.slots if s.key is None)
    assert empty.errors == (math.inf, math.inf, math.inf)
    assert f"slot {empty.index + 1} (O): no cube O" in row.why
    nothing = outcomes.word_row("AB", {})
    assert not nothing.ok and nothing.missing == "AB" and nothing.used == frozenset()


def test_the_row_holds_one_to_six_letters():
    with pytest.raises(ValueError, match="1 to 6"):
        outcomes.word_row("LETTERS", {})


# --- bystanders --------------------------------------------------------------------------


def test_bystander_shift():
    start = {"A": _frame(0.5, 0.0), "B": _frame(0.6, 0.1), "C": _frame(0.6, -0.1)}
    end = {"A": _frame(0.4, 0.0), "B": _frame(0.6, 0.103, 0.4), "C": _frame(0.6, -0.1)}
    shift = outcomes.bystander_shift(start, end, used={"A"})
    assert shift.max_m == pytest.approx(0.003) and shift.key == "B"  # height ignored
    assert dict(shift.per_cube) == pytest.approx({"B": 0.003, "C": 0.0})
    gone = outcomes.bystander_shift(start, {"A": start["A"]})
    assert gone.max_m == math.inf
    assert outcomes.bystander_shift(start, end, used="ABC").max_m == 0.0
    assert outcomes.bystander_shift(start, end, used="ABC").key is None


# --- servo episodes ----------------------------------------------------------------------


@dataclass
class _Episode:
    t_end: float
    t: list = field(default_factory=list)
    pos_err: list = field(default_factory=list)
    ori_err: list = field(default_factory=list)


def test_servo_steady_is_the_median_of_the_last_second():
    t = np.arange(0.0, 3.0 + 1e-9, 0.1)
    ep = _Episode(2.0, t.tolist(), (1e-3 * np.exp(-t)).tolist(), (0.01 * np.exp(-t)).tolist())
    s = outcomes.servo_steady(ep)
    in_window = (t >= 1.0 - 1e-9) & (t <= 2.0 + 1e-9)
    assert s.samples == in_window.sum()  # the samples after t_end are not in it
    assert s.pos_err_m == pytest.approx(float(np.median(1e-3 * np.exp(-t[in_window]))))
    assert s.ok
    assert not outcomes.ServoSteady(2e-3, 0.0).ok and not outcomes.ServoSteady(0.0, 0.02).ok
    none = outcomes.servo_steady(_Episode(1.0))
    assert none == outcomes.ServoSteady(None, None, 0) and not none.ok


def test_servo_reached():
    assert outcomes.servo_reached({"t_5mm_6deg": 0.4})
    assert not outcomes.servo_reached({"t_5mm_6deg": None})
    assert not outcomes.servo_reached({}) and not outcomes.servo_reached(None)
