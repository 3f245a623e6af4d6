"""A plain (non-editable) install finds grammar/, stdlib/ and programs/ inside the wheel."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    subprocess.run(
        [sys.executable, "-m", "build", "--wheel", "--outdir", str(out), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("matrol-*.whl")
    return path


def test_wheel_carries_the_data(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "matrol/_data/grammar/matrol.lark" in names
    assert "matrol/_data/programs/visual_servo.mrl" in names
    assert "matrol/robots/models/pa10.xml" in names
    assert any(n.startswith("matrol/_data/stdlib/") for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "matrol = matrol.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


def test_installed_wheel_parses_and_lints_the_listing(wheel: Path, tmp_path: Path) -> None:
    """Install the wheel alone (dependencies come from this environment) and use it from
    a directory that is not the checkout, so only the installed data can be found."""
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--target",
         str(target), str(wheel)],
        check=True,
        capture_output=True,
    )  # fmt: skip
    code = (
        "import matrol.resources as r, matrol.language.parser as p;"
        f"assert str(r.grammar_path()).startswith({str(target)!r}), r.grammar_path();"
        "src = (r.data_dir('programs') / 'visual_servo.mrl').read_text();"
        "print(len(p.parse(src, 'visual_servo.mrl').body))"
    )
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert int(result.stdout) > 30
