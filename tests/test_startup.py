"""The command line loads heavy libraries only when a subcommand needs them
(start-up time is measured by benchmarks/bench_startup.py, not here)."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("mujoco", "cv2", "pinocchio", "matplotlib", "scipy", "prompt_toolkit")


def _modules_after(code: str) -> set[str]:
    probe = f"import sys\n{code}\nprint(' '.join(sorted(sys.modules)))"
    out = subprocess.run(
        [sys.executable, "-c", probe], check=True, capture_output=True, text=True
    ).stdout
    return set(out.split())


def test_help_imports_nothing_heavy() -> None:
    loaded = _modules_after("from matrol.cli import build_parser\nbuild_parser().format_help()")
    assert not {m for m in HEAVY if m in loaded}


def test_lint_without_reach_needs_no_robot_libraries(tmp_path) -> None:
    src = tmp_path / "p.mrl"
    src.write_text("FRAME 1 = [0.5 0 0.8 1 0 0 0]\nMOVE 1\n")
    loaded = _modules_after(
        f"from matrol.cli import main\nmain(['lint', '--no-reach', {str(src)!r}])"
    )
    assert not {m for m in HEAVY if m in loaded}
