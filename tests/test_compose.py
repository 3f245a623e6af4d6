"""programs/compose_word.mrl, the paper's word experiment, on scene "word" (issue 5).

The full runs are slow (a minute of simulated time each): CI runs MATROL_SEEDS of them
(default 3, fewer than benchmarks/bench_compose.py's 10, which gives the figures).
"""

from __future__ import annotations

import os

import bench_compose  # the benchmark's words and cubes (pytest's pythonpath)
import numpy as np
import pytest

from matrol import resources
from matrol.language.lint import lint_source
from matrol.outcomes import word_row

PROGRAM = resources.data_dir("programs") / "compose_word.mrl"
SEEDS = range(int(os.environ.get("MATROL_SEEDS", "3")))


def _run(word: str | None, cubes: str, seed: int = 0, max_time: float = 400.0):
    from matrol.session import RunSpec, build_run

    given = {} if word is None else {"word": word}
    run = build_run(RunSpec(program=str(PROGRAM), scene="word", seed=seed, cubes=cubes,
                            max_time=max_time, set=given))  # fmt: skip
    q0 = run.backend.q.copy()
    run.execute()
    return run, q0


def test_the_program_and_its_library_lint_clean():
    for path in (PROGRAM, resources.data_dir("stdlib") / "cubes.mrl"):
        assert lint_source(path.read_text(), str(path)) == []


def test_a_missing_letter_is_named_before_anything_moves():
    run, q0 = _run("ROBOT", "RBOTXY")  # one O short
    assert run.status == "error"
    assert "not on the table: O (the word ROBOT)" in run.error.message
    assert run.error.span.path.endswith("compose_word.mrl")
    assert np.max(np.abs(run.backend.q - q0)) < 1e-3  # looked from where it started
    assert run.backend.time < 1.0


def test_without_a_word_it_composes_matrol():
    run, _ = _run(None, "ABC")
    assert run.status == "error"
    assert "not on the table: LMORT (the word MATROL)" in run.error.message


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_the_word_is_composed(seed):
    word = bench_compose.WORDS[seed % len(bench_compose.WORDS)]
    cubes = bench_compose.scene_letters(word, seed)
    run, _ = _run(word, cubes, seed)
    assert run.status == "ok", run.error
    row = word_row(word, run.report.objects)
    assert row.ok, row.why
