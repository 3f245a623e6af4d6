"""`matrol run` with the camera: the tracker ticks under the progress view, --plot draws."""

from __future__ import annotations

import json
import os
from pathlib import Path

from matrol.cli import main

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering, headless
LISTING = Path(__file__).resolve().parents[2] / "programs" / "visual_servo.mrl"


def test_listing_servo_through_the_cli(tmp_path, capsys):
    report, plot = tmp_path / "run.json", tmp_path / "fig7.png"
    # 4.5 s simulated: `move 1` from home (2 s), the servo episode and the start of the
    # grasp (the limit then ends it).
    code = main(["run", str(LISTING), "--sim", "--seed", "2", "--max-time", "4.5",
                 "--camera-noise", "1", "--report", str(report), "--plot", str(plot)])  # fmt: skip
    assert code == 1  # the time limit
    r = json.loads(report.read_text())
    assert r["camera"]["frames"] > 20
    [ep] = r["servo"]
    assert ep["pattern"] == "A" and ep["t_5mm_6deg"] is not None
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_camera_options_are_checked(capsys):
    assert main(["run", str(LISTING), "--camera-rate", "0"]) == 2
    assert "--camera-rate must be above 0 and at most the control rate" in capsys.readouterr().err
    assert main(["run", str(LISTING), "--camera-noise", "-1"]) == 2
