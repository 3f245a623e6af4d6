"""Property tests: generated and mutated programs through parse and lint_source.

Every input ends in a Program or in diagnostics, never in an uncaught exception or a
hang. Reproducible (derandomized, no example database); 5,200 examples in all. The
strategies live in tests/language/strategies.py for other fuzz tests to reuse.
"""

from __future__ import annotations

import json

from hypothesis import given

from matrol.language.diagnostics import CODES, Diagnostic, MatrolError
from matrol.language.lint import lint, lint_source
from matrol.language.parser import parse
from tests.fuzz_support import fuzz_settings, time_limit
from tests.language.strategies import CORPUS, any_programs, matrol_programs, mutated_programs

HANG_S = 20
"""Wall-clock limit per example: a hang fails the test instead of stalling CI."""


def check_diagnostics(diags: list[Diagnostic], source: str) -> None:
    """Well-formed: known codes, spans inside the source, sorted, printable."""
    n_lines = len(source.split("\n")) + 1
    for d in diags:
        assert d.code in CODES, d
        assert 1 <= d.span.line <= n_lines and d.span.col >= 1, d
        assert d.render(source).startswith(f"{d.span}: {d.severity.value}[{d.code}]")
    keys = [(d.span.line, d.span.col) for d in diags]
    assert keys == sorted(keys)
    json.dumps([d.as_json() for d in diags])


def test_the_corpus_is_valid_matrol():
    for source in CORPUS:
        parse(source, "corpus.mrl")


@fuzz_settings(1500)
@given(matrol_programs())
def test_generated_programs_parse_and_lint(source):
    with time_limit(HANG_S):
        program = parse(source, "gen.mrl")  # valid by construction
        diags = lint(program, check_reach=False)
    check_diagnostics(diags, source)
    assert not [d for d in diags if d.code in ("E001", "E002")]


@fuzz_settings(3300)
@given(mutated_programs())
def test_mutated_programs_end_in_a_program_or_diagnostics(source):
    with time_limit(HANG_S):
        try:
            program = parse(source, "mut.mrl")
        except MatrolError as exc:
            assert exc.diagnostics and exc.render()
            diags = exc.diagnostics
        else:
            diags = lint(program, check_reach=False)
    check_diagnostics(diags, source)


@fuzz_settings(300)
@given(any_programs())
def test_lint_source_never_raises(source):
    with time_limit(HANG_S):
        diags = lint_source(source, "any.mrl", check_reach=False)
    check_diagnostics(diags, source)


@fuzz_settings(100)
@given(any_programs())
def test_reach_checks_on_fuzzed_programs(source):
    with time_limit(HANG_S):
        diags = lint_source(source, "reach.mrl", check_reach=True)
    check_diagnostics(diags, source)
