"""`matrol plot` draws a run log into a real figure, and Ctrl-C during `matrol run`
brakes the robot, writes the report as "interrupted" and exits 130."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from matrol.cli import main

PROGRAM = """FRAME 1 = [0.5 0 0.8 0.707 0 -0.707 0]
FRAME 2 = 1 + [0 0.2 -0.1]
SPEED 0.3
MOVE 1
MOVE 2
MOVE 1
"""


def test_plot_of_a_run_log_is_a_real_image(tmp_path) -> None:
    prog, log = tmp_path / "p.mrl", tmp_path / "run.csv"
    prog.write_text(PROGRAM)
    assert main(["run", str(prog), "--backend", "kinematic", "--log", str(log), "--quiet"]) == 0
    for suffix in (".png", ".svg"):
        out = tmp_path / f"run{suffix}"
        assert main(["plot", str(log), "-o", str(out)]) == 0
        assert out.stat().st_size > 10_000
    import matplotlib.image as mpimg

    image = mpimg.imread(tmp_path / "run.png")
    assert image.shape[0] > 400 and image.shape[1] > 600
    assert float(np.std(image[..., :3])) > 0.05  # not blank: curves, axes, text
    svg = (tmp_path / "run.svg").read_text()
    assert svg.count("<path") > 20


@pytest.mark.parametrize(
    ("content", "message"),
    [("t,x\n1,2\n", "not a matrol run log"), ("", "no logged ticks")],
)
def test_plot_of_a_bad_log_is_a_usage_error(tmp_path, capsys, content, message) -> None:
    log = tmp_path / "bad.csv"
    log.write_text(content)
    assert main(["plot", str(log)]) == 2
    assert message in capsys.readouterr().err


def test_plot_needs_a_known_format(tmp_path, capsys) -> None:
    prog, log = tmp_path / "p.mrl", tmp_path / "run.csv"
    prog.write_text("x = 1\n")
    main(["run", str(prog), "--backend", "kinematic", "--log", str(log), "--quiet"])
    assert main(["plot", str(log), "-o", str(tmp_path / "run.jpg")]) == 2
    assert ".png or .svg" in capsys.readouterr().err


def test_ctrl_c_during_a_run_brakes_reports_interrupted_and_exits_130(tmp_path) -> None:
    prog, report = tmp_path / "long.mrl", tmp_path / "r.json"
    # A long motion paced only by the CPU: interrupt it part way.
    prog.write_text("FRAME 1 = [0.5 0 0.8 0.707 0 -0.707 0]\nFRAME 2 = 1 + [0 0.3 0]\n"
                    "SPEED 0.01\nREPEAT\n MOVE 2\n MOVE 1\nUNTIL 0\n")  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-m", "matrol", "run", str(prog), "--backend", "kinematic",
         "--report", str(report)],
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip
    time.sleep(3.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    data = json.loads(report.read_text())
    assert data["status"] == "interrupted" and data["error"] is None
    assert data["sim_time_s"] > 0.5
