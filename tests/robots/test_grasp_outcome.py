"""Grasp outcome: robot.holding, robot.grip_width, the report's "grasps" and W301.

A GRIP 0 is decided once the fingers have settled (matrol.session.grasps): the object
both pads touch (the MuJoCo backend's held_object), or nothing, which warns W301 at the
GRIP statement's line. On the kinematic backend nothing is felt: robot.holding is False
and robot.grip_width is the gap the commanded opening gives with nothing in the fingers.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from matrol.cli import main
from matrol.geometry.pose import pose_to_frame
from matrol.language.diagnostics import CODES
from matrol.robots import create_backend
from matrol.robots import scene as sc
from matrol.robots.backend import GripperSensing
from matrol.session import build_run
from matrol.session.spec import RunSpec

CUBE = (0.5, -0.2, sc.BENCH_TOP + sc.CUBE_SIZE / 2)
"""Cube A's centre on the bench of scene "placed", yaw 0."""
GRIP_LINE = 7


def _fmt(values) -> str:
    return " ".join(f"{v:.6f}" for v in values)


def pick(grasp_z: float = CUBE[2]) -> str:
    """Cube A on the bench; the tool pointing down at height `grasp_z` over its centre
    (CUBE[2]: the grasp; higher: the fingers close in the air above it), reached by a
    straight line down from 10 cm above (where `_run` starts the arm). GRIP 0 is on line
    GRIP_LINE; after it the escape reads what the hand holds."""
    return f"""FRAME cube_A = [{_fmt([*CUBE, 1, 0, 0, 0])}]
FRAME 5 = [{_fmt(pose_to_frame(_tool_down(grasp_z)))}]
SPEED 0.5
GRIP 1
MOVE 5
DELAY 0.1
GRIP 0
DELAY 0.5
! held = robot.holding; width = robot.grip_width
DEPART 0.1
! still = robot.holding
"""


def _tool_down(z: float) -> np.ndarray:
    return np.array([CUBE[0], CUBE[1], z, 0.0, 0.0, 1.0, 0.0])  # a pose: tool z down


def _run(source: str, **spec):
    """The run of `source`; in scene "placed" the arm starts 10 cm above the grasp, tool
    down (the test is about the grasp, not the way to it from the start posture)."""
    backend = None
    if spec.get("scene") == "placed":
        backend = create_backend("mujoco", scene="placed", poses={"A": [*CUBE, 1, 0, 0, 0]})
        elbow_up = [math.atan2(CUBE[1], CUBE[0]), 0.4, 0.0, 1.6, 0.0, 1.2, 0.0]
        result = backend.model.ik(_tool_down(CUBE[2] + 0.1), q0=elbow_up)
        assert result.ok
        backend.reset(result.q)
    session = build_run(RunSpec(program="pick.mrl", source=source, **spec), backend=backend)
    status = session.execute()
    return session, status


# --- bad inputs first ---------------------------------------------------------------------


def test_an_escape_cannot_set_what_the_gripper_feels() -> None:
    session, status = _run("! robot.holding = True\n", backend="kinematic")
    assert status == "error"
    assert session.error.code == "R001" and session.error.span.line == 1
    session, status = _run("! robot.grip_width = 0.05\n", backend="kinematic")
    assert status == "error" and session.error.span.line == 1


def test_w301_is_a_listed_code() -> None:
    assert CODES["W301"] == "GRIP 0 closed on nothing"


# --- the kinematic backend ------------------------------------------------------------------


def test_kinematic_backend_feels_nothing() -> None:
    backend = create_backend("kinematic")
    assert not isinstance(backend, GripperSensing)
    source = """GRIP 0
! h0 = robot.holding; w0 = robot.grip_width
GRIP 0.5
! w5 = robot.grip_width
GRIP 1
! w1 = robot.grip_width
"""
    session, status = _run(source, backend="kinematic")
    assert status == "ok"
    ns = session.namespace
    assert ns["h0"] is False
    assert ns["w0"] == pytest.approx(0.002)
    assert ns["w5"] == pytest.approx(0.046)
    assert ns["w1"] == pytest.approx(0.09)
    report = session.report.to_json()
    assert report["grasps"] == [] and report["warnings"] == []


# --- the MuJoCo backend ---------------------------------------------------------------------


def test_a_grip_on_a_cube_holds_it() -> None:
    session, status = _run(pick(), scene="placed")
    assert status == "ok", session.error
    ns = session.namespace
    assert ns["held"] is True and ns["still"] is True
    assert ns["width"] == pytest.approx(sc.CUBE_SIZE, abs=5e-4)  # squeezed 0.1 mm
    report = session.report.to_json()
    assert report["warnings"] == []
    (grasp,) = report["grasps"]
    assert grasp["object"] == "A"
    assert grasp["path"] == "pick.mrl" and grasp["line"] == GRIP_LINE
    assert grasp["grip_width_m"] == pytest.approx(sc.CUBE_SIZE, abs=5e-4)
    # Decided once the fingers settled: they touch the cube 0.2 s after the command.
    assert 0.15 < grasp["t_settled"] - grasp["t"] < 0.5


def test_a_grip_in_the_air_warns_at_its_line() -> None:
    session, status = _run(pick(CUBE[2] + 0.08), scene="placed")  # fingertips above the cube
    assert status == "ok", session.error  # the program carries on, as it asked
    ns = session.namespace
    assert ns["held"] is False and ns["still"] is False
    assert ns["width"] < 0.004  # closed: 3.1 mm 0.5 s after the command, then 2 mm
    report = session.report.to_json()
    (grasp,) = report["grasps"]
    assert grasp["object"] is None and grasp["line"] == GRIP_LINE
    (warning,) = report["warnings"]
    assert warning["code"] == "W301" and warning["severity"] == "warning"
    assert warning["path"] == "pick.mrl" and warning["line"] == GRIP_LINE
    assert "closed on nothing" in warning["message"]


def test_grips_in_a_row_and_at_the_end() -> None:
    """A GRIP 0 opened again before the fingers settled is decided at the next GRIP; one
    that ends the program is decided when the report is made; GRIP 0.5 is no grasp."""
    source = "GRIP 0\nDELAY 0.1\nGRIP 1\nDELAY 0.3\nGRIP 0.5\nDELAY 0.5\nGRIP 0\n"
    session, status = _run(source, scene="empty")
    assert status == "ok"
    report = session.report.to_json()
    first, last = report["grasps"]
    assert (first["line"], last["line"]) == (1, 7)
    assert first["object"] is None and last["object"] is None
    assert first["t_settled"] == pytest.approx(0.1, abs=2e-3)  # when GRIP 1 came
    assert first["grip_width_m"] > 0.06  # still closing
    assert last["t_settled"] == pytest.approx(last["t"], abs=2e-3)  # the run ended
    assert [w["line"] for w in report["warnings"]] == [1, 7]


def test_the_listing_grasp_reports_cube_a_without_a_warning() -> None:
    """The listing's GRIP 0 (line 36) closes on cube A: its meaning does not change."""
    session, status = _run_listing()
    assert status == "ok", session.error
    report = session.report.to_json()
    assert report["warnings"] == []
    (grasp,) = report["grasps"]
    assert grasp["object"] == "A" and grasp["line"] == 36
    assert grasp["path"].endswith("visual_servo.mrl")


def _run_listing():
    session = build_run(RunSpec(program="programs/visual_servo.mrl", seed=0))
    return session, session.execute()


def test_the_report_has_the_grasps_through_the_cli(tmp_path, capsys) -> None:
    prog = tmp_path / "air.mrl"
    prog.write_text("GRIP 1\nDELAY 0.1\nGRIP 0\nDELAY 0.6\n")
    out = tmp_path / "run.json"
    code = main(["run", str(prog), "--scene", "empty", "--report", str(out), "--quiet"])
    assert code == 0
    report = json.loads(out.read_text())
    (grasp,) = report["grasps"]
    assert grasp["object"] is None and grasp["path"] == str(prog) and grasp["line"] == 3
    assert grasp["t"] == pytest.approx(0.1, abs=2e-3)
    assert grasp["grip_width_m"] == pytest.approx(0.002, abs=1e-3)
    assert [w["code"] for w in report["warnings"]] == ["W301"]
    err = capsys.readouterr().err
    assert "warning[W301]" in err and f"{prog}:3:" in err
    assert "Traceback" not in err
