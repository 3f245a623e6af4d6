"""FORCE tells the truth: a motion under FORCE that ends without contact is warned at its
line (W302), with the distance left and the force measured; one that reaches contact, the
listing's zero-force FORCE and the kinematic backend (no sensor) are not."""

from __future__ import annotations

import json

from matrol.cli import main
from matrol.robots import scene as sc

SURFACE_TCP_Z = sc.BENCH_TOP + sc.FINGER_TIP_BEYOND_TCP
ABOVE = f"MOVE [0.5 0 {SURFACE_TCP_Z + 0.03:.4f} 0 0 1 0]\n"


def _run(tmp_path, capsys, source: str, *args: str) -> tuple[dict, str]:
    path = tmp_path / "force.mrl"
    path.write_text(source)
    report = tmp_path / "r.json"
    main(["run", str(path), "--scene", "placed", "--start", "bench", "--report", str(report),
          "--quiet", *args])  # fmt: skip
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return json.loads(report.read_text()), err


def test_a_force_motion_that_stops_short_of_contact_is_warned(tmp_path, capsys):
    # 2 cm down from 3 cm above the bench: never touches
    source = "FRAME cube_A = [0.8 0.35 0.325 1 0 0 0]\nSPEED 0.5\n" + ABOVE + \
        "FORCE 1, [0 0 -10]\nMOVE HERE + [0 0 -0.02]\n"  # fmt: skip
    report, err = _run(tmp_path, capsys, source)
    assert report["status"] == "ok"
    [w] = report["warnings"]
    assert (w["code"], w["line"], w["col"]) == ("W302", 5, 1)
    assert w["message"].startswith("the motion under FORCE ended without contact: ")
    assert w["message"].endswith(" mm from its target, 0.0 N measured of the 10.0 N asked")
    assert "force.mrl:5:1: warning[W302]: the motion under FORCE ended without contact" in err


def test_a_force_motion_into_the_bench_is_not_warned(tmp_path, capsys):
    below = f"MOVE [0.5 0 {SURFACE_TCP_Z - 0.05:.4f} 0 0 1 0]\n"
    source = "FRAME cube_A = [0.8 0.35 0.325 1 0 0 0]\nSPEED 0.5\n" + ABOVE + \
        "SPEED 0.05\nFORCE 1, [0 0 -10]\n" + below  # fmt: skip
    report, _ = _run(tmp_path, capsys, source)
    assert report["status"] == "ok" and report["warnings"] == []


def test_zero_force_and_no_sensor_are_not_warned(tmp_path, capsys):
    source = "FRAME cube_A = [0.8 0.35 0.325 1 0 0 0]\nSPEED 0.5\n" + ABOVE + \
        "FORCE 1, [0 0 0]\nMOVE HERE + [0 0 -0.02]\n"  # fmt: skip
    report, _ = _run(tmp_path, capsys, source)
    assert report["warnings"] == []
    path = tmp_path / "k.mrl"
    path.write_text("FORCE 1, [0 0 -10]\nMOVE HERE + [0 0 -0.02]\n")
    out = tmp_path / "k.json"
    assert main(["run", str(path), "--backend", "kinematic", "--report", str(out)]) == 0
    assert json.loads(out.read_text())["warnings"] == []


def test_waiting_for_the_contact_after_the_motion_is_not_warned(tmp_path, capsys):
    """The motion ends 1 cm above the bench, then the program waits while the force loop
    brings the tool down (W302's own hint): the contact comes, no warning."""
    short = f"MOVE [0.5 0 {SURFACE_TCP_Z + 0.01:.4f} 0 0 1 0]\n"
    source = "FRAME cube_A = [0.8 0.35 0.325 1 0 0 0]\nSPEED 0.5\n" + ABOVE + \
        "SPEED 0.05\nFORCE 1, [0 0 -10]\n" + short + \
        "REPEAT\n  DELAY 0.05\nUNTIL norm(robot.wrench(1:3)) > 9\n"  # fmt: skip
    report, _ = _run(tmp_path, capsys, source, "--max-time", "20")
    assert report["status"] == "ok" and report["warnings"] == []


def test_the_next_motion_before_the_contact_is_warned_at_the_first(tmp_path, capsys):
    """Each motion that found no contact is warned when the next one starts (or FORCE
    changes), at its own line."""
    moves = "MOVE HERE + [0 0 -0.01]\nMOVE HERE + [0 0.02 0]\n"
    source = "FRAME cube_A = [0.8 0.35 0.325 1 0 0 0]\nSPEED 0.5\n" + ABOVE + \
        "FORCE 1, [0 0 -10]\n" + moves + "FORCE 0\n"  # fmt: skip
    report, _ = _run(tmp_path, capsys, source)
    assert [(w["code"], w["line"]) for w in report["warnings"]] == [("W302", 5), ("W302", 6)]
