"""The `matrol` command line as a user meets it: run, lint, --version, exit codes.

Exit codes: 0 ok, 1 a program error (syntax, lint, runtime; the diagnostic on stderr as
`path:line:col: error[CODE]: message` with the source line and a caret, never a
Python traceback), 2 bad usage (unknown option, missing file, --rate 0). A few cases
run `python -m matrol` in a subprocess, end to end; the rest call matrol.cli.main.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from matrol.cli import main

REPO = Path(__file__).resolve().parents[1]
F1 = "[0.5 0 0.8 0.7071 0 0.7071 0]"
DIAGNOSTIC_FIELDS = {"path", "line", "col", "end_line", "end_col", "severity", "code", "message"}


def matrol(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`python -m matrol ARGS` with this checkout importable, as a user would run it."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, "-m", "matrol", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ---- matrol run, in process ----------------------------------------------------------------


def test_run_diagnostics_go_to_the_current_stderr(tmp_path, capsys):
    """Diagnostics are written to sys.stderr as it is when they are printed (a default
    argument used to bind the stderr of import time, so a redirected stderr, here
    pytest's capture, never saw them)."""
    path = write(tmp_path, "bad.mrl", "a = 1\nMOVE )\n")
    assert main(["run", str(path), "--backend", "kinematic"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:2:6: error[E001]: unexpected ')'" in err
    assert "2 | MOVE )" in err


def test_run_time_limit_exits_1_with_r003(tmp_path, capsys):
    """--max-time: a program that never ends stops with R003 at its line, exit 1."""
    path = write(tmp_path, "loop.mrl", "LABEL x\nGOTO x\n")
    assert main(["run", str(path), "--backend", "kinematic", "--max-time", "0.05"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:2:1: error[R003]: time limit of 0.05 s (simulated) reached" in err


def test_run_refuses_a_program_with_lint_errors(tmp_path, capsys):
    """Lint runs first: an error it finds (E104, a frame never defined) stops the run
    before the robot moves, exit 1."""
    path = write(tmp_path, "frame.mrl", "MOVE 3\n")
    report = tmp_path / "r.json"
    assert main(["run", str(path), "--backend", "kinematic", "--report", str(report)]) == 1
    assert "error[E104]" in capsys.readouterr().err
    assert not report.exists()
