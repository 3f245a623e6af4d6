"""Regression tests for runtime bugs found while writing the conformance suite.

Each test names the bug it pins down; the conformance programs cover the same ground
from the language side (tests/conformance/programs).
"""

from __future__ import annotations

import functools

import pytest

from matrol.language.diagnostics import MatrolError
from matrol.language.parser import parse
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.runner import Run, RunOptions


@functools.cache
def _model() -> RobotModel:
    return RobotModel.load()


def _run(source: str) -> Run:
    return Run(parse(source, "regress.mrl"), KinematicBackend(_model()), RunOptions(max_time=5))


def test_invalid_escape_python_is_a_load_diagnostic_not_a_syntaxerror():
    """A `!` block that is not valid Python used to escape Run() as a raw SyntaxError
    (IndentationError); it is now a MatrolError E107 at the offending `!` line."""
    source = "a = 1\n! x = 1\n!   y = 2\n"
    with pytest.raises(MatrolError) as info:
        _run(source)
    (diag,) = info.value.diagnostics
    assert (diag.code, diag.span.line, diag.span.col) == ("E107", 3, 3)
    assert "unexpected indent" in diag.message
    assert info.value.source == source  # so the CLI can show the line and a caret


@pytest.mark.parametrize(
    ("source", "name", "col"),
    [("lambda = 3\nb = lambda + 1\n", "lambda", 5), ("x = robot.class\n", "class", 5)],
)
def test_python_keyword_as_a_name_is_a_load_diagnostic(source, name, col):
    """MatRoL names that Python reserves used to crash compiling the expression with a
    raw SyntaxError; they are now E003 at the name."""
    with pytest.raises(MatrolError) as info:
        _run(source)
    (diag,) = info.value.diagnostics
    assert diag.code == "E003"
    assert f"'{name}'" in diag.message
    assert diag.span.col == col
