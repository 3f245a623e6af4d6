"""On a terminal, diagnostics are coloured and their source line highlighted by the
MatRoL Pygments lexer; piped, they are plain text."""

from __future__ import annotations

import subprocess
import sys

import pytest

pexpect = pytest.importorskip("pexpect")


def test_on_a_terminal_the_source_line_is_highlighted(tmp_path) -> None:
    prog = tmp_path / "syn.mrl"
    prog.write_text("FRAME 1 = [0.5 0 0.8 0.707 0 -0.707 0]\nMOVE )\n")
    child = pexpect.spawn(
        sys.executable,
        ["-m", "matrol", "lint", str(prog), "--no-reach"],
        encoding="utf-8",
        env={"TERM": "xterm-256color", "PATH": "/usr/bin:/bin"},
    )
    child.expect(pexpect.EOF)
    child.close()
    out = child.before
    assert child.exitstatus == 1
    assert "error[E001]: unexpected ')'" in out
    # The keyword MOVE on the source line carries its own colour escape right before it.
    source_line = out[out.index("2 | ") :]
    before_move = out[: out.index("2 | ") + source_line.index("MOVE")]
    assert before_move.endswith("m") and "\x1b[" in before_move[-12:]


def test_piped_diagnostics_are_plain(tmp_path) -> None:
    prog = tmp_path / "syn.mrl"
    prog.write_text("MOVE )\n")
    result = subprocess.run(
        [sys.executable, "-m", "matrol", "lint", str(prog), "--no-reach"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 1
    assert "\x1b[" not in result.stdout
    assert "1 | MOVE )" in result.stdout
