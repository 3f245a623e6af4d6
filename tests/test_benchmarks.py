"""The benchmarks' own programs still lint clean, reach included (they do not run in CI:
a frame convention change once left bench_tick asking for a frame out of reach)."""

from __future__ import annotations

import importlib

import pytest

from matrol.language.lint import lint_source


def _programs():
    yield "bench_tick", importlib.import_module("bench_tick").PROGRAM
    yield "bench_sim", importlib.import_module("bench_sim").PROGRAM
    yield "bench_servo", importlib.import_module("bench_servo").PROGRAM
    yield "bench_startup", importlib.import_module("bench_startup").SMALL
    yield "bench_parse", importlib.import_module("bench_parse").program(200)


@pytest.mark.parametrize(("name", "source"), list(_programs()), ids=lambda v: str(v)[:12])
def test_a_benchmark_program_lints_clean(name, source):
    errors = [d for d in lint_source(source, f"{name}.mrl") if d.is_error]
    assert errors == [], errors
