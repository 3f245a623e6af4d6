"""A run as data: `RunSpec` -> `build_run` -> `Session.execute()` -> `RunReport`.

The composition root that `matrol run`, the REPL and everything after build their runs
through (docs/architecture.md, "The composition root"). The names are imported on first
use, so that the command line's `--help` loads nothing but `matrol.session.spec`.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matrol.session.build import ProgramRefused, Session, build_run, prepare
    from matrol.session.report import REPORT_SCHEMA, RunError, RunReport
    from matrol.session.spec import RANGES, RunSpec, UsageError

_HOMES = {
    "ProgramRefused": "build", "Session": "build", "build_run": "build", "prepare": "build",
    "REPORT_SCHEMA": "report", "RunError": "report", "RunReport": "report",
    "RANGES": "spec", "RunSpec": "spec", "UsageError": "spec",
}  # fmt: skip

__all__ = [
    "RANGES",
    "REPORT_SCHEMA",
    "ProgramRefused",
    "RunError",
    "RunReport",
    "RunSpec",
    "Session",
    "UsageError",
    "build_run",
    "prepare",
]


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(import_module(f"matrol.session.{_HOMES[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
