"""Messages that teach (issue 12, item 3): each mistake a student makes in the first hour
gets a diagnostic that names it, at the offending text, with what to write instead.

Every test asserts the code, the message, the span and the hint (or the whole rendered
block), and the negative cases: the same rule must stay silent on correct programs.
"""

from __future__ import annotations

import glob
import re
from pathlib import Path

import pytest

from matrol.language.diagnostics import Diagnostic, MatrolError
from matrol.language.lint import lint_source
from matrol.language.parser import parse
from matrol.runtime.values import MatrolTypeError, add, sub

ROOT = Path(__file__).resolve().parents[2]


def syntax(source: str) -> Diagnostic:
    with pytest.raises(MatrolError) as info:
        parse(source, "prog.mrl")
    (d,) = info.value.diagnostics
    return d


def lint(source: str, code: str | None = None, reach: bool = False) -> list[Diagnostic]:
    diags = lint_source(source, "prog.mrl", check_reach=reach)
    return [d for d in diags if code is None or d.code == code]


def span(d: Diagnostic) -> tuple[int, int, int, int]:
    s = d.span
    return (s.line, s.col, s.end_line, s.end_col)


# ---- 1. unknown statements -------------------------------------------------------------


def test_misspelt_move_names_the_statement_and_the_keyword():
    source = "MOVEE 1\n"
    d = syntax(source)
    assert d.code == "E001"
    assert d.message == "unknown statement 'MOVEE'; did you mean MOVE?"
    assert span(d) == (1, 1, 1, 6)
    assert d.render(source) == (
        "prog.mrl:1:1: error[E001]: unknown statement 'MOVEE'; did you mean MOVE?\n"
        "  |\n"
        "1 | MOVEE 1\n"
        "  | ^^^^^ not a MatRoL statement\n"
        "  = hint: MOVE is written: MOVE pose\n"
        "  = fix: write MOVE (at 1:1-1:6)"
    )


@pytest.mark.parametrize(
    ("source", "name", "keyword", "hint"),
    [
        ("APROO 1", "APROO", "APPRO", "APPRO is written: APPRO pose [, d]"),
        ("DELAYY 1", "DELAYY", "DELAY", "DELAY is written: DELAY s"),
        ("movee [0.5 0 0.6 0 0 1 0]", "movee", "MOVE", "MOVE is written: MOVE pose"),
        ("SPED 0.5", "SPED", "SPEED", "SPEED is written: SPEED f, a fraction in (0, 1]"),
        ("GRIPP 1", "GRIPP", "GRIP", "GRIP is written: GRIP x (1 opens, 0 closes)"),
        ("TDEPARTT [0 0 0.1]", "TDEPARTT", "TDEPART", "TDEPART is written: TDEPART [dx dy dz]"),
        ("ENDIFF", "ENDIFF", "ENDIF", "ENDIF is written: ENDIF, closing a block IF"),
    ],
)
def test_other_misspellings(source, name, keyword, hint):
    d = syntax(source + "\n")
    assert d.message == f"unknown statement '{name}'; did you mean {keyword}?"
    assert span(d) == (1, 1, 1, 1 + len(name)) and d.hint == hint


def test_misspelling_after_then_and_after_a_semicolon_points_at_the_name():
    d = syntax("IF a THEN MOVEE 1\n")
    assert d.message == "unknown statement 'MOVEE'; did you mean MOVE?"
    assert span(d) == (1, 11, 1, 16)
    d = syntax("x = 1; DELAYY 1\n")
    assert d.message == "unknown statement 'DELAYY'; did you mean DELAY?"
    assert span(d) == (1, 8, 1, 14)


def test_a_name_like_no_keyword_is_an_unknown_statement_without_a_guess():
    d = syntax("grab 1\n")
    assert d.code == "E001" and d.message == "unknown statement 'grab'" and span(d) == (1, 1, 1, 5)
    assert d.hint == (
        "a statement starts with a keyword (MOVE 1), or is an assignment (x = 1) or a call (f(1))"
    )


def test_a_bare_name_is_not_a_statement():
    d = syntax("x = 1\nx\n")
    assert d.message == "'x' alone is not a statement" and span(d) == (2, 1, 2, 2)
    assert d.hint == "assign it (x = ...), call it (x(...)), or print it: ! print(x)"


@pytest.mark.parametrize(
    "source",
    [
        "movee = 1",
        "MOVEE = [0.5 0 0.6 0 0 1 0]",
        "delayy(1) = 2",
        "print(1)",
        "moves = 2; moves(1) = 3",
        "DELAYY = 1; x = DELAYY",
        "IF 1 THEN movee = 1 ELSE movee = 2",
    ],
)
def test_no_false_positive_on_assignments_and_calls(source):
    parse(source + "\n", "prog.mrl")


# ---- 3. nested one-line IF, and `!` in a one-line IF ---------------------------------------


def test_if_inside_a_one_line_if():
    source = "IF a THEN IF b THEN c = 1\n"
    d = syntax(source)
    assert d.code == "E001" and span(d) == (1, 11, 1, 13)
    assert d.render(source) == (
        "prog.mrl:1:11: error[E001]: a one-line IF cannot hold another IF\n"
        "  |\n"
        "1 | IF a THEN IF b THEN c = 1\n"
        "  |           ^^ IF inside a one-line IF\n"
        "  = hint: a one-line IF holds one simple statement on each side; use the block form:\n"
        "      IF a THEN\n"
        "          IF b THEN c = 1\n"
        "      ENDIF"
    )
    parse("IF a THEN\n    IF b THEN c = 1\nENDIF\n", "prog.mrl")  # and the hint's form parses


def test_else_if_on_one_line():
    source = "IF a THEN x = 1 ELSE IF b THEN x = 2\n"
    d = syntax(source)
    assert d.code == "E001" and span(d) == (1, 22, 1, 24)
    assert d.message == "ELSE IF in a one-line IF: a one-line IF cannot hold another IF"
    assert d.label == "IF inside a one-line IF"
    block = "IF a THEN\n    x = 1\nELSEIF b THEN\n    x = 2\nENDIF"
    assert d.hint == (
        "a one-line IF holds one simple statement on each side; use the block form:\n"
        + "\n".join("      " + line for line in block.split("\n"))
    )
    parse(block + "\n", "prog.mrl")


def test_else_if_chain_with_a_final_else_and_a_comment():
    d = syntax("IF a > 1 THEN x = 1 ELSE IF b THEN x = 2 ELSE x = 3   % pick\n")
    assert d.hint.split("\n")[1:] == [
        "      IF a > 1 THEN", "          x = 1", "      ELSEIF b THEN", "          x = 2",
        "      ELSE", "          x = 3", "      ENDIF",
    ]  # fmt: skip


def test_for_and_repeat_inside_a_one_line_if():
    d = syntax("IF a THEN FOR i = 1 TO 3\n")
    assert d.message == "a one-line IF cannot hold a FOR block" and span(d) == (1, 11, 1, 14)
    assert d.hint.endswith(
        "      IF a THEN\n          FOR i = 1 TO 3\n              statements\n          NEXT\n"
        "      ENDIF"
    )
    d = syntax("IF a THEN REPEAT\n")
    assert d.message == "a one-line IF cannot hold a REPEAT block" and span(d) == (1, 11, 1, 17)


def test_escape_inside_a_one_line_if_with_else():
    source = "c = 1\nIF c THEN ! print(1) ELSE ! print(2)\n"
    diags = lint(source)
    assert [d.code for d in diags] == ["E107"]  # the plain E107 is replaced, not doubled
    (d,) = diags
    assert span(d) == (2, 22, 2, 26)
    assert d.render(source) == (
        "prog.mrl:2:22: error[E107]: a `!` escape in a one-line IF runs to the end of the "
        "line: its ELSE went to Python\n"
        "  |\n"
        "2 | IF c THEN ! print(1) ELSE ! print(2)\n"
        "  |                      ^^^^ Python got `print(1) ELSE ! print(2)`\n"
        "  = hint: in a one-line IF a `!` escape must come last; use the block form:\n"
        "      IF c THEN\n"
        "          ! print(1)\n"
        "      ELSE\n"
        "          ! print(2)\n"
        "      ENDIF"
    )


def test_escape_then_a_matrol_else():
    (d,) = lint("c = 1\nIF c > 0 THEN ! print(1) ELSE x = 2\n")
    assert d.code == "E107" and span(d) == (2, 26, 2, 30)
    assert d.hint.split("\n")[1:] == [
        "      IF c > 0 THEN", "          ! print(1)", "      ELSE", "          x = 2",
        "      ENDIF",
    ]  # fmt: skip


@pytest.mark.parametrize(
    "source",
    [
        "c = 1\nIF c THEN ! print(1)\n",  # the escape last: fine
        "c = 1\nIF c THEN x = 1 ELSE ! print(2)\n",
        "c = 1\ny = 0\nIF c THEN ! x = 1 if y else 2\n",  # Python's own else
    ],
)
def test_escapes_in_one_line_ifs_that_are_fine(source):
    assert lint(source) == []


# ---- 2. frame offsets of the wrong size ------------------------------------------------------


def test_offset_of_five_values():
    source = "FRAME 1 = [0.5 0 0.6 0 0 1 0]\nMOVE 1 + [0 0 0.1 0 0]\n"
    (d,) = lint(source)
    assert d.code == "E112" and d.is_error and span(d) == (2, 10, 2, 23)
    assert d.render(source) == (
        "prog.mrl:2:10: error[E112]: a frame offset takes 3 or 6 values, got 5\n"
        "  |\n"
        "2 | MOVE 1 + [0 0 0.1 0 0]\n"
        "  |          ^^^^^^^^^^^^^ F + [dx dy dz] or F + [dx dy dz roll pitch yaw]\n"
        "  = hint: 3 values move the frame in base coordinates (m); 6 also turn it by "
        "roll-pitch-yaw (rad) about axes parallel to the base"
    )


@pytest.mark.parametrize(
    ("source", "size", "at"),
    [
        ("MOVE HERE + [0 0 0.1 0 0]", 5, (1, 13, 1, 26)),
        ("MOVE [0.5 0 0.6 0 0 1 0] - [0.1 0]", 2, (1, 28, 1, 35)),
        ("FRAME 2 = [0.5 0 0.6 0 0 1 0] + [0 0 0.1 0]", 4, (1, 33, 1, 44)),
    ],
)
def test_offsets_of_other_sizes(source, size, at):
    (d,) = lint(source + "\n", "E112")
    assert d.message == f"a frame offset takes 3 or 6 values, got {size}" and span(d) == at


@pytest.mark.parametrize(
    "source",
    [
        "FRAME 1 = [0.5 0 0.6 0 0 1 0]\nMOVE 1 + [0 0 0.1]",
        "FRAME 1 = [0.5 0 0.6 0 0 1 0]\nMOVE 1 + [0 0 0.1 0 0 0.5]",
        "MOVE HERE - [0 0 0.1]",
        "x = [1 2 3 4 5 6 7] + [1 1 1 1 1 1 1]",  # elementwise
        "x = [1 2 3 4 5 6 7] + 1",
    ],
)
def test_offsets_of_the_right_size_are_silent(source):
    assert lint(source + "\n", "E112") == []


def test_offset_at_run_time_says_the_same():
    frame = __import__("numpy").array([0.5, 0, 0.6, 0, 0, 1, 0])
    d5 = __import__("numpy").array([0, 0, 0.1, 0, 0])
    for op in (add, sub):
        with pytest.raises(MatrolTypeError, match=r"^a frame offset takes 3 or 6 values, got 5$"):
            op(frame, d5)
    with pytest.raises(MatrolTypeError, match=r"^sizes do not match: 2 and 3$"):
        add(__import__("numpy").array([1.0, 2.0]), d5[:3])


# ---- 4. `%` that cuts Python code in an escape ---------------------------------------------


def test_percent_cuts_a_remainder():
    source = "x = 7\n! y = x % 2\n"
    (d,) = lint(source)
    assert d.code == "W206" and not d.is_error and span(d) == (2, 9, 2, 10)
    assert d.render(source) == (
        "prog.mrl:2:9: warning[W206]: `%` starts a comment here, so Python runs only `y = x`\n"
        "  |\n"
        "2 | ! y = x % 2\n"
        "  |         ^ a MatRoL comment, also on `!` lines\n"
        "  = hint: for the remainder write np.mod(x, 2) (or mod(x, 2)); a comment after code "
        "should not start like an operand"
    )


@pytest.mark.parametrize(
    ("source", "at", "hint_start"),
    [
        ("! y = n%k", (1, 8, 1, 9), "for the remainder write np.mod(n, k)"),
        ("! if i % 2 == 0:\n!     y = 1", (1, 8, 1, 9), "for the remainder write np.mod(i, 2)"),
        ("! print(x % n, y)", (1, 11, 1, 12), "for the remainder write np.mod(x, n)"),
        ("! s = '%d' % n", (1, 12, 1, 13), "for string formatting use an f-string"),
        ("! y = (a + b) % (c - 1)", (1, 15, 1, 16), "for the remainder write np.mod(a, b)"),
        ("! y = 7 % 3            % Python sees only y = 7", (1, 9, 1, 10), "for the remainder"),
    ],
)
def test_percent_cuts_other_code(source, at, hint_start):
    diags = lint(source + "\n", "W206")
    assert len(diags) == 1 and span(diags[0]) == at
    assert diags[0].hint.startswith(hint_start)


@pytest.mark.parametrize(
    "line",
    [
        "! x = 1  % the count",
        "! x = 1 % the count",
        "! y = f(1) % radians",
        "! y = f(1) % radians, not degrees",
        "! y = f(1) % left-hand frame",
        "! y = f(1) % e.g. 2",
        "! y = f(1) % 2 cubes",
        "! y = f(1) % x = 1 means on",
        "! y = f(1)   % 3",  # what the line prints, after two or more blanks
        "! atks('A'); %track pattern with letter A",  # the listing
        "! label = '50% done'   % the % inside the string stays",
        "! z = mod(7, 3)  % 1",
        "!    % only a comment",
    ],
)
def test_prose_comments_are_silent(line):
    assert lint("f = 1\n" + line + "\n", "W206") == []


def _mrl_programs() -> list[Path]:
    found = set()
    for pattern in ("programs/**/*.mrl", "stdlib/**/*.mrl", "tests/**/*.mrl"):
        found |= {Path(p) for p in glob.glob(str(ROOT / pattern), recursive=True)}
    return sorted(found)


def test_no_new_warning_on_the_shipped_and_tested_programs():
    """The false-positive measure: none of W206, W207, W208, E112, E113 on any program of
    programs/, stdlib/ or the tests, nor on the fuzz corpus (35 `!` lines with a `%`)."""
    from tests.language.strategies import CORPUS

    paths = _mrl_programs()
    assert len(paths) > 50
    new = {"W206", "W207", "W208", "E112", "E113"}
    sources = [(str(p), p.read_text()) for p in paths] + [("corpus", c) for c in CORPUS]
    hits = [
        f"{name}:{d.span.line}: {d.code} {d.message}"
        for name, text in sources
        for d in lint_source(text, name, check_reach=False)
        if d.code in new
    ]
    assert hits == []
    assert sum(len(re.findall(r"^\s*!.*%", text, re.M)) for _, text in sources) >= 7


# ---- 5. GRIP, APPRO, scalar-last quaternions -------------------------------------------------


def test_grip_outside_its_range():
    source = "GRIP 2\n"
    (d,) = lint(source)
    assert d.code == "E113" and d.is_error and span(d) == (1, 6, 1, 7)
    assert d.render(source) == (
        "prog.mrl:1:6: error[E113]: GRIP 2 is outside [0, 1]\n"
        "  |\n"
        "1 | GRIP 2\n"
        "  |      ^ the gripper's opening: 1 open, 0 closed\n"
        "  = hint: GRIP 1 opens the gripper, GRIP 0 closes it; values in between open it partly"
    )
    (d,) = lint("GRIP -0.5\n")
    assert d.message == "GRIP -0.5 is outside [0, 1]" and span(d) == (1, 6, 1, 10)


@pytest.mark.parametrize("value", ["0", "1", "0.3", "1.0", "g"])
def test_grip_values_documented_are_silent(value):
    assert lint(f"g = 2\nGRIP {value}\n", "E113") == []


def test_appro_with_a_negative_distance():
    source = "FRAME 1 = [0.5 0 0.6 0 0 1 0]\nAPPRO 1, -0.1\n"
    (d,) = lint(source)
    assert d.code == "W207" and not d.is_error and span(d) == (2, 10, 2, 14)
    assert d.render(source) == (
        "prog.mrl:2:10: warning[W207]: APPRO distance -0.1 is negative: the TCP stops 0.1 m "
        "past the frame\n"
        "  |\n"
        "2 | APPRO 1, -0.1\n"
        "  |          ^^^^ APPRO F, d stops d short of F, back along F's tool z\n"
        "  = hint: write 0.1 to stop short of the frame (above it, for a tool pointing down); "
        "to back away from where the TCP is, use DEPART 0.1\n"
        "  = fix: write 0.1 (at 2:10-2:14)"
    )
    assert lint("FRAME 1 = [0.5 0 0.6 0 0 1 0]\nAPPRO 1, 0.1\nAPPRO 1, 0\nAPPRO 1\n") == []


def test_scalar_last_identity():
    source = "MOVE [0.5 0 0.6 0 0 0 1]\n"
    (d,) = lint(source)
    assert d.code == "W208" and not d.is_error and span(d) == (1, 6, 1, 25)
    assert d.render(source) == (
        "prog.mrl:1:6: warning[W208]: quaternion looks scalar-last\n"
        "  |\n"
        "1 | MOVE [0.5 0 0.6 0 0 0 1]\n"
        "  |      ^^^^^^^^^^^^^^^^^^^ read scalar first (qw = 0), a 180 deg turn about "
        "(nearly) base z\n"
        "  = hint: if it is [x y z qx qy qz qw], write it scalar first: [0.5 0 0.6 1 0 0 0]"
    )


def test_scalar_last_rotation_shows_the_reordered_frame_and_its_conjugate():
    (d,) = lint("FRAME 1 = [0.5 0 0.6 0.05 0.1 0.2 0.97]\n", "W208")
    assert span(d) == (1, 11, 1, 40)
    assert d.hint == (
        "if it is [x y z qx qy qz qw], write it scalar first: [0.5 0 0.6 0.97 0.05 0.1 0.2]; "
        "from ROS, Eigen or scipy (Hamilton), the rotation they mean is its conjugate, "
        "[0.5 0 0.6 0.97 -0.05 -0.1 -0.2], since MatRoL reads a quaternion as quat2dcm does"
    )


@pytest.mark.parametrize(
    "frame",
    [
        "[0.5 0 0.6 0 0 1 0]",  # tool down
        "[0.5 0 0.6 1 0 0 0]",  # tool up
        "[0 0 1.1 0.707 0 0.707 0]",  # the listing
        "[0.5 0 0.6 0 0.707 0.707 0]",
        "[0.5 0 0.6 0.2 0 0 0.98]",  # qw 0.2: a 157 deg turn, not 180
        "[0.5 0 0.6 0 0 0.5 0.866]",  # qz under 0.9
        "[0.5 0 0.6 0 0 0 -1]",  # the half turn about z, written on purpose
    ],
)
def test_scalar_first_frames_are_silent(frame):
    assert lint(f"MOVE {frame}\n", "W208") == []


# ---- 6. the mirrored quaternion in the reach check --------------------------------------------


def test_unreachable_frame_whose_mirror_is_reachable():
    source = "MOVE [0.5 0 1.0 0.707 0 0.707 0]\n"
    (d,) = lint(source, reach=True)
    assert d.code == "E108" and span(d) == (1, 6, 1, 33)
    assert d.render(source) == (
        "prog.mrl:1:6: error[E108]: the PA10 cannot reach this frame\n"
        "  |\n"
        "1 | MOVE [0.5 0 1.0 0.707 0 0.707 0]\n"
        "  |      ^^^^^^^^^^^^^^^^^^^^^^^^^^^ best reach misses it by 53 mm and 0.0 deg\n"
        "  = hint: the mirrored frame [0.5 0 1 0.707 0 -0.707 0] is reachable: MatRoL reads "
        "[qw qx qy qz] as Matlab's quat2dcm does, the mirror image of ROS and Eigen; the "
        "rotation they mean is the conjugate [qw -qx -qy -qz]"
    )
    assert lint("MOVE [0.5 0 1.0 0.707 0 -0.707 0]\n", reach=True) == []  # the hint's frame


def test_mirror_of_an_appro_target_keeps_the_distance():
    frame, appro = lint("FRAME 1 = [0.8 0 0.8 0.707 0 0.707 0]\nAPPRO 1, 0.05\n", "E108", True)
    assert span(frame) == (1, 11, 1, 38) and span(appro) == (2, 7, 2, 8)
    assert "the mirrored frame [0.8 0 0.8 0.707 0 -0.707 0] is reachable" in frame.hint
    # a frame reference: the mirrored frame as matrol stores it (normalised)
    assert "the mirrored frame [0.8 0 0.8 0.7071 0 -0.7071 0] is reachable" in appro.hint


def test_no_mirror_hint_when_the_mirror_is_unreachable_too():
    (d,) = lint("MOVE [2 0 1 0.707 0 0.707 0]\n", reach=True)
    assert d.code == "E108"
    assert d.hint == "frames are in metres in the robot base frame; check the numbers"
    (d,) = lint("MOVE [2 0 1 0 0 1 0]\n", reach=True)  # a half turn is its own mirror
    assert d.hint == "frames are in metres in the robot base frame; check the numbers"
