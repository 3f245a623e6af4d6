"""Property-based fuzz of the whole pipeline: parse -> lint -> Run on the kinematic arm.

Generated programs (tests/runtime/strategies_runtime.py: mostly valid, built to run a
while and reach the interpreter's corners), random mutations of them, and the
grammar-driven programs of tests/language/strategies.py when that module is there, go
through load_program, lint (without the inverse-kinematics reach check, which would
dominate the time) and a Run of at most 0.3 s simulated. Each must end in a MatRoL
diagnostic: a MatrolError when loading, or a Run whose status is "ok" or "error" with
an R-code at a line of the program, a JSON-clean report and a finite robot state.
Never an uncaught exception, never a hang (a wall-clock alarm per example).

Reproducible: derandomized, no example database. 3,100 examples in all, about 40 s of
CPU; `pytest --hypothesis-show-statistics` shows how they ended (ok, R001, R003, ...).
"""

from __future__ import annotations

import functools
import json
import math

import numpy as np
from hypothesis import event, given
from strategies_runtime import mutated_runnable_programs, runnable_programs

from matrol.language.diagnostics import CODES, MatrolError
from matrol.language.lint import lint
from matrol.language.loader import load_program
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.runner import Run, RunOptions
from matrol.session.report import of_run
from tests.fuzz_support import fuzz_settings as _fuzz_settings
from tests.fuzz_support import time_limit
from tests.language.strategies import any_programs

MAX_TIME = 0.3
HANG_S = 20.0


@functools.cache
def _model() -> RobotModel:
    return RobotModel.load()


def fuzz_settings(examples: int):
    return _fuzz_settings(examples, deadline_s=10)


def _check_span(diag, source: str) -> None:
    assert diag.code in CODES, diag
    assert 0 <= diag.span.line <= source.count("\n") + 2, diag
    assert diag.message, diag


def run_pipeline(source: str) -> str:
    """parse -> lint -> Run; return how it ended, or fail the example."""
    with time_limit(HANG_S):
        try:
            program = load_program("fuzz.mrl", source)
        except MatrolError as exc:
            assert exc.diagnostics
            for d in exc.diagnostics:
                _check_span(d, source)
            exc.render()
            return "load:" + exc.diagnostics[0].code
        for d in lint(program, check_reach=False):
            _check_span(d, source)
        try:
            run = Run(program, KinematicBackend(_model()), RunOptions(max_time=MAX_TIME))
        except MatrolError as exc:  # a `!` block that is not Python, a reserved name
            _check_span(exc.diagnostics[0], source)
            return "load:" + exc.diagnostics[0].code
        status = run.execute()
        assert status in ("ok", "error"), status
        if status == "error":
            assert run.error is not None and run.error.code in ("R001", "R002", "R003")
            _check_span(run.error, source)
            assert 1 <= run.error.span.line <= source.count("\n") + 1
            run.error.render(source)
        else:
            assert run.error is None
        report = of_run(run).to_json()
        json.dumps(report, allow_nan=False)  # NaN/inf values are reported as strings
        assert report["status"] == status
        q = run.backend.q
        assert np.all(np.isfinite(q)) and math.isfinite(run.backend.time)
        assert run.backend.time <= MAX_TIME + 3.5  # the limit, plus at most the stop
        return f"{status}:{run.error.code}" if run.error else status


@fuzz_settings(1500)
@given(runnable_programs())
def test_generated_programs_end_in_a_diagnostic(source):
    """Mostly valid programs built to run: every one ends ok or in a diagnostic."""
    event(run_pipeline(source))  # the mix shows with --hypothesis-show-statistics


@fuzz_settings(1200)
@given(mutated_runnable_programs())
def test_mutated_programs_end_in_a_diagnostic(source):
    """The same programs after random edits (mostly broken): still a diagnostic."""
    event(run_pipeline(source))  # the mix shows with --hypothesis-show-statistics


@fuzz_settings(400)
@given(any_programs())
def test_grammar_programs_end_in_a_diagnostic(source):
    """The language fuzz's programs (valid along the grammar, and mutated) run too."""
    event(run_pipeline(source))  # the mix shows with --hypothesis-show-statistics
