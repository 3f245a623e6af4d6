"""Diagnostics for people (rustc-style text with a caret) and for machines (JSON)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from matrol.language import lint as lint_module
from matrol.language import parser as parser_module
from matrol.language.ast import Span
from matrol.language.diagnostics import (
    CODES,
    Diagnostic,
    MatrolError,
    Severity,
    error,
    to_json,
    warning,
)
from matrol.language.lint import lint_source

SOURCE = "GLOBAL a\nMOVE )\n"


def test_error_with_label_and_hint():
    d = error("E001", "unexpected ')'", Span("p.mrl", 2, 6, 2, 7), "expected a pose", "fix it")
    assert d.render(SOURCE) == (
        "p.mrl:2:6: error[E001]: unexpected ')'\n"
        "  |\n"
        "2 | MOVE )\n"
        "  |      ^ expected a pose\n"
        "  = hint: fix it"
    )


def test_caret_spans_the_range_and_gutter_fits_the_line_number():
    source = "\n" * 11 + "SPEED 1.5\n"
    d = warning("W999", "a warning", Span("p.mrl", 12, 7, 12, 10))
    assert d.render(source).splitlines() == [
        "p.mrl:12:7: warning[W999]: a warning",
        "   |",
        "12 | SPEED 1.5",
        "   |       ^^^",
    ]


def test_caret_is_clipped_to_the_line_and_one_wide_for_multiline_spans():
    clipped = error("E001", "m", Span("p", 1, 7, 1, 40)).render("MOVE 1\n")
    assert clipped.splitlines()[-1] == "  |       ^"  # just past the end: one caret
    multi = error("E001", "m", Span("p", 1, 1, 3, 4)).render("REPEAT\nx=1\nUNTIL 1\n")
    assert multi.splitlines()[-1] == "  | ^"


def test_tabs_keep_the_caret_under_its_column():
    d = error("E001", "m", Span("p", 1, 3, 1, 4))
    assert d.render("\t\tx").splitlines()[2:] == ["1 |   x", "  |   ^"]


def test_without_source_only_the_header_and_hint():
    d = error("E004", "cannot read x.mrl", Span("x.mrl", 0, 0, 0, 0), hint="check the path")
    assert d.render(None) == "x.mrl:0:0: error[E004]: cannot read x.mrl\n  = hint: check the path"
    assert d.render("") == "x.mrl:0:0: error[E004]: cannot read x.mrl\n  = hint: check the path"


def test_real_lint_diagnostic_renders_with_its_caret():
    source = "SPEED 0.5\nTRAJECTORY joint, quintc\n"
    (d,) = lint_source(source, "p.mrl")
    assert d.render(source).splitlines()[2:4] == [
        "2 | TRAJECTORY joint, quintc",
        "  |                   ^^^^^^ did you mean 'quintic'?",
    ]


def test_json_fields():
    d = warning("W204", "GLOBAL a is never used", Span("p.mrl", 1, 8, 1, 9), "x", "y")
    assert d.as_json() == {
        "path": "p.mrl",
        "line": 1,
        "col": 8,
        "end_line": 1,
        "end_col": 9,
        "severity": "warning",
        "code": "W204",
        "message": "GLOBAL a is never used",
    }
    assert not d.is_error and error("E001", "m", d.span).is_error
    assert d.severity is Severity.WARNING


def test_to_json_is_a_list_in_order():
    diags = lint_source("GLOBAL a\nSPEED 2\n", "p.mrl")
    data = json.loads(to_json(diags))
    assert [(x["code"], x["line"], x["col"], x["severity"]) for x in data] == [
        ("W204", 1, 8, "warning"),
        ("E106", 2, 7, "error"),
    ]
    assert to_json([]) == "[]"


def test_matrol_error_renders_all_its_diagnostics():
    exc = MatrolError(
        [
            error("E001", "first", Span("p", 1, 1, 1, 2)),
            error("E001", "second", Span("p", 2, 1, 2, 2)),
        ],
        SOURCE,
    )
    assert str(exc) == "first"
    text = exc.render()
    assert text.count("error[E001]") == 2 and "1 | GLOBAL a" in text and "2 | MOVE )" in text


def test_diagnostics_are_values():
    a = error("E001", "m", Span("p", 1, 1, 1, 2))
    assert a == Diagnostic(Severity.ERROR, "E001", "m", Span("p", 1, 1, 1, 2))
    assert {a: 1}[a] == 1


def test_every_code_the_language_emits_is_documented():
    used = set()
    for module in (lint_module, parser_module):
        used |= set(re.findall(r'"([EWR]\d{3})"', Path(module.__file__).read_text()))
    assert used and used <= set(CODES)
