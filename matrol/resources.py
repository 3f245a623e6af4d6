"""Where the shipped data lives: grammar/, stdlib/, programs/ and the robot models.

In a source checkout (or an editable install) they sit at the top of the repository;
a wheel carries them inside the package as matrol/_data/ (pyproject.toml).
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


@cache
def data_dir(name: str) -> Path:
    """The directory `name` (grammar, stdlib or programs), installed or in the checkout."""
    for candidate in (_PACKAGE / "_data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"matrol data directory {name!r} is missing from the installation")


def grammar_path() -> Path:
    return data_dir("grammar") / "matrol.lark"


def model_path(name: str) -> Path:
    """An MJCF robot model shipped with the package (matrol/robots/models/NAME.xml)."""
    return _PACKAGE / "robots" / "models" / f"{name}.xml"
