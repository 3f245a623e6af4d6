"""The MatRoL grammar, statement by statement and operator by operator, with spans.

Spans are checked by slicing the source (`text_of`) and, where a column matters to a
diagnostic, by exact line and column.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from matrol import resources
from matrol.language import ast
from matrol.language.diagnostics import MatrolError
from matrol.language.parser import MAX_NESTING, parse


def body(source: str) -> list[ast.Stmt]:
    return parse(source, "t.mrl").body


def stmt(source: str) -> ast.Stmt:
    (only,) = body(source)
    return only


def expr(source: str) -> ast.Expr:
    """The expression `source`, parsed as the right-hand side of an assignment."""
    s = stmt(f"x = {source}\n")
    assert isinstance(s, ast.Assign)
    return s.value


def text_of(source: str, span: ast.Span) -> str:
    lines = source.split("\n")
    if span.line == span.end_line:
        return lines[span.line - 1][span.col - 1 : span.end_col - 1]
    head = lines[span.line - 1][span.col - 1 :]
    middle = lines[span.line : span.end_line - 1]
    tail = lines[span.end_line - 1][: span.end_col - 1]
    return "\n".join([head, *middle, tail])


def errors(source: str) -> list:
    with pytest.raises(MatrolError) as info:
        parse(source, "t.mrl")
    return info.value.diagnostics


def first_error(source: str):
    return errors(source)[0]


def numbers(e: ast.Expr) -> list[float]:
    """The values of a matrix's elements, a leading minus folded in."""
    out = []
    for row in e.rows:
        for el in row:
            if isinstance(el, ast.Unary):
                out.append(-el.operand.value if el.op == "-" else el.operand.value)
            else:
                out.append(el.value)
    return out


# ---- statements -----------------------------------------------------------------------


def test_global_names_with_blanks_and_commas():
    s = stmt("GLOBAL ex ey, atk_pos\n")
    assert isinstance(s, ast.Global)
    assert s.names == ["ex", "ey", "atk_pos"]
    assert (s.span.line, s.span.col, s.span.end_col) == (1, 1, 22)


def test_frame_by_number_and_by_name():
    src = "FRAME 1 = [0 0 1.1 0.707 0 0.707 0]'\nFRAME home = 1 + [0 0 0.1]\n"
    f1, f2 = body(src)
    assert isinstance(f1, ast.FrameDef) and f1.key == 1
    assert isinstance(f1.value, ast.Transpose) and isinstance(f1.value.operand, ast.Matrix)
    assert text_of(src, f1.span) == "FRAME 1 = [0 0 1.1 0.707 0 0.707 0]'"
    assert f2.key == "home"
    assert isinstance(f2.value, ast.Binary) and f2.value.op == "+"
    assert f2.value.left == ast.FrameRef(ast.Span("t.mrl", 2, 14, 2, 15), 1)


def test_frame_right_hand_side_integer_is_a_frame_reference():
    s = stmt("FRAME 4 = 3\n")
    assert s.value == ast.FrameRef(ast.Span("t.mrl", 1, 11, 1, 12), 3)


def test_assignment_and_indexed_assignment():
    a, b = body("x = 1\nv(2, k) = 5\n")
    assert isinstance(a, ast.Assign) and a.target == "x" and a.value.value == 1.0
    assert isinstance(b, ast.IndexAssign) and b.target == "v"
    assert [type(i) for i in b.indices] == [ast.Number, ast.Name]
    assert (b.span.col, b.span.end_col) == (1, 12)


def test_call_statement_with_and_without_arguments():
    src = "atks('A')\nreset()\n"
    a, b = body(src)
    assert isinstance(a, ast.CallStmt)
    assert a.call.func == ast.Name(ast.Span("t.mrl", 1, 1, 1, 5), "atks")
    assert a.call.args == [ast.String(ast.Span("t.mrl", 1, 6, 1, 9), "A")]
    assert text_of(src, a.span) == "atks('A')"  # the closing parenthesis is in the span
    assert b.call.args == [] and text_of(src, b.span) == "reset()"


def test_move_targets():
    m1, m2, m3 = body("MOVE 1\nMOVE F\nMOVE 2 + [0 0 0.1]\n")
    assert isinstance(m1.target, ast.FrameRef) and m1.target.number == 1
    assert m2.target == ast.Name(ast.Span("t.mrl", 2, 6, 2, 7), "F")
    assert isinstance(m3.target.left, ast.FrameRef) and m3.target.left.number == 2
    assert isinstance(m3.target.right, ast.Matrix)


def test_frame_reference_only_left_of_a_top_level_sum():
    m = stmt("MOVE 1 + 2 - [0 0 1]\n")
    assert isinstance(m.target.left.left, ast.FrameRef)  # (1 + 2) - [...]
    assert isinstance(m.target.left.right, ast.Number)  # 2 stays a number
    assert isinstance(stmt("MOVE 1.0\n").target, ast.Number)  # not a bare integer


@pytest.mark.parametrize("keyword", ["APPRO", "APPROACH", "appro"])
def test_appro_with_and_without_distance(keyword):
    a, b = body(f"{keyword} 2 + [0.05 0 0 0 0 0]\n{keyword} 2, 0.1\n")
    assert isinstance(a, ast.Appro) and a.distance is None
    assert isinstance(a.target.left, ast.FrameRef)
    assert isinstance(b.target, ast.FrameRef) and b.distance.value == 0.1


def test_depart_and_tdepart():
    src = "DEPART 0.1\nTDEPART [0 0 -0.1]\n"
    d, t = body(src)
    assert isinstance(d, ast.Depart) and d.offset.value == 0.1
    assert isinstance(t, ast.TDepart) and numbers(t.offset) == [0, 0, -0.1]
    assert text_of(src, t.span) == "TDEPART [0 0 -0.1]"


@pytest.mark.parametrize("word", ["ACC", "ACCELERATION", "Acceleration"])
def test_speed_and_acc(word):
    s, a = body(f"SPEED 0.5\n{word} 0.25\n")
    assert isinstance(s, ast.Speed) and s.value.value == 0.5
    assert isinstance(a, ast.Acc) and a.value.value == 0.25
    assert (a.value.span.col, a.value.span.end_col) == (len(word) + 2, len(word) + 6)


def test_force_on_off_with_wrench():
    f1, f0 = body("FORCE 1, [0 0 0 0 0]\nFORCE 0\n")
    assert isinstance(f1, ast.Force) and f1.on.value == 1 and len(f1.wrench.rows[0]) == 5
    assert f0.wrench is None


def test_nullmove_variants():
    bare, pair, vector = body("NULLMOVE\nNULLMOVE 1, 0.5\nNULLMOVE [0 0.1 0 0 0 0 0]\n")
    assert (bare.first, bare.second) == (None, None)
    assert pair.first.value == 1 and pair.second.value == 0.5
    assert isinstance(vector.first, ast.Matrix) and vector.second is None


def test_trajectory_modes_lowercased_with_their_spans():
    s = stmt("TRAJECTORY Joint, QUINTIC minjerk\n")
    assert s.modes == ["joint", "quintic", "minjerk"]
    assert [(sp.col, sp.end_col) for sp in s.mode_spans] == [(12, 17), (19, 26), (27, 34)]


def test_grip_delay_stop_end():
    g, d, s, e = body("GRIP 1\nDELAY 0.5\nSTOP\nEND\n")
    assert isinstance(g, ast.Grip) and g.value.value == 1
    assert isinstance(d, ast.Delay) and d.seconds.value == 0.5
    assert isinstance(s, ast.StopStmt) and isinstance(e, ast.EndStmt)
    assert (e.span.line, e.span.col, e.span.end_col) == (4, 1, 4)


def test_label_gosub_return_goto_include():
    src = 'LABEL vservo\nGOSUB vservo\nRETURN\nGOTO vservo\nINCLUDE "lib.mrl"\n'
    lab, gos, ret, got, inc = body(src)
    assert lab.name == gos.label == got.label == "vservo"
    assert isinstance(ret, ast.Return)
    assert inc.path == "lib.mrl"
    assert text_of(src, gos.span) == "GOSUB vservo"


# ---- blocks ---------------------------------------------------------------------------


def test_if_elseif_else_endif():
    src = "IF a THEN\n  b = 1\nELSEIF c THEN\n  d = 2\nELSE\n  e = 3\nENDIF\n"
    s = stmt(src)
    assert isinstance(s, ast.If) and not s.one_line
    assert [cond.id for cond, _ in s.branches] == ["a", "c"]
    assert [b[0].target for _, b in s.branches] == ["b", "d"]
    assert s.orelse[0].target == "e"
    assert (s.span.line, s.span.col, s.span.end_line, s.span.end_col) == (1, 1, 7, 6)


def test_end_if_in_two_words_and_no_else():
    s = stmt("IF a THEN\n  b = 1\nEND IF\n")
    assert len(s.branches) == 1 and s.orelse == []
    assert (s.span.end_line, s.span.end_col) == (3, 7)


def test_one_line_if_with_and_without_else():
    a, b = body("IF x == 1 THEN GOTO done ELSE GOSUB retry\nIF x THEN MOVE 1\n")
    assert a.one_line and isinstance(a.branches[0][1][0], ast.Goto)
    assert isinstance(a.orelse[0], ast.Gosub)
    assert b.one_line and isinstance(b.branches[0][1][0].target, ast.FrameRef)
    assert b.orelse == []


def test_for_to_step_next():
    src = "FOR i = 1 TO 10 STEP 2\n  MOVE i\nNEXT i\n"
    s = stmt(src)
    assert isinstance(s, ast.For) and s.var == "i"
    assert (s.start.value, s.stop.value, s.step.value) == (1, 10, 2)
    assert s.next_var == "i" and (s.next_span.line, s.next_span.col) == (3, 6)
    assert (s.span.end_line, s.span.end_col) == (3, 7)


def test_for_without_step_and_bare_next():
    s = stmt("FOR i = 1 TO 3\nNEXT\n")
    assert (s.stop.value, s.step, s.next_var, s.next_span) == (3, None, None, None)


def test_for_over_a_range_or_vector():
    r, v = body("FOR i = 1:3\nNEXT\nFOR k = [5 7 9]\nNEXT k\n")
    assert isinstance(r.start, ast.Range) and r.stop is None and r.step is None
    assert isinstance(v.start, ast.Matrix) and numbers(v.start) == [5, 7, 9]


def test_repeat_until():
    src = "REPEAT\n  ! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot);\nUNTIL (ex < 0.005) && (ey < 0.06);\n"
    s = stmt(src)
    assert isinstance(s, ast.Repeat) and isinstance(s.body[0], ast.Escape)
    assert isinstance(s.until, ast.Logical) and s.until.op == "and"
    # The condition's own span stops at its operands' parentheses; the statement's
    # span reaches the closing one.
    assert text_of(src, s.until.span) == "(ex < 0.005) && (ey < 0.06)"
    assert text_of(src, s.until.left.span) == "ex < 0.005"
    assert (s.span.end_line, s.span.end_col) == (3, 34)


def test_nested_blocks():
    s = stmt("FOR i = 1:2\n  REPEAT\n    IF i THEN\n      x = i\n    ENDIF\n  UNTIL 1\nNEXT\n")
    (rep,) = s.body
    (iff,) = rep.body
    assert iff.branches[0][1][0].target == "x"
    assert [type(n).__name__ for n in ast.walk_statements([s])] == [
        "For",
        "Repeat",
        "If",
        "Assign",
    ]


# ---- escapes ------------------------------------------------------------------------------


def test_escape_line_strips_the_comment_and_records_the_code_column():
    src = "! atks('A'); %track pattern with letter A\n"
    s = stmt(src)
    assert isinstance(s, ast.Escape)
    assert s.lines == [ast.EscapeLine("atks('A');", 1, 3)]
    assert s.code == "atks('A');"


def test_percent_inside_a_python_string_is_not_a_comment():
    s = stmt("! print('50%', \"a%b\")  % comment\n")
    assert s.code == "print('50%', \"a%b\")"


def test_consecutive_escape_lines_form_one_block_with_relative_indentation():
    src = "! a = 1\n! if a:\n!     b = 2 % two\nx = 1\n! c = 3\n"
    block, assign, other = body(src)
    assert block.code == "a = 1\nif a:\n    b = 2"
    assert [(line.line, line.col) for line in block.lines] == [(1, 3), (2, 3), (3, 3)]
    assert (block.span.line, block.span.end_line) == (1, 3)
    assert isinstance(assign, ast.Assign)
    assert other.code == "c = 3"


def test_a_block_of_empty_escape_lines():
    # Used to crash: min() of no indentation in _dedent_escape.
    s = stmt("!\n!   % only a comment\n")
    assert s.code == "\n" and [line.line for line in s.lines] == [1, 2]


def test_indented_escape_inside_a_block():
    s = stmt("REPEAT\n     ! x = 1\nUNTIL x\n")
    assert s.body[0].lines == [ast.EscapeLine("x = 1", 2, 8)]


# ---- lexical rules ------------------------------------------------------------------------


def test_continuation_joins_lines_and_its_tail_is_a_comment():
    src = "x = [1, 2, ... the rest is a comment\n     3]\n"
    s = stmt(src)
    assert numbers(s.value) == [1, 2, 3]
    assert (s.span.line, s.span.end_line, s.span.end_col) == (1, 2, 8)


def test_semicolons_separate_and_end_statements():
    a, b, c = body("x = 1; y = 2;\n;;z = 3\n")
    assert [s.target for s in (a, b, c)] == ["x", "y", "z"]
    assert (b.span.line, b.span.col) == (1, 8)


@pytest.mark.parametrize("word", ["MOVE", "move", "Move", "mOvE"])
def test_keywords_are_case_insensitive(word):
    assert isinstance(stmt(f"{word} 1\n"), ast.Move)


def test_identifiers_keep_case_and_keyword_prefixes_are_names():
    assert expr("Moves").id == "Moves"
    assert expr("stopped").id == "stopped"


def test_a_keyword_reads_as_a_name_where_no_keyword_can_stand():
    # The contextual lexer: in an expression `move` cannot be the MOVE statement.
    assert expr("move").id == "move"


def test_comments_and_blank_lines():
    a, b = body("% a comment\n\n   \nx = 1 % trailing\n  % indented\ny = 2")
    assert (a.target, b.target) == ("x", "y")
    assert (b.span.line, b.span.col) == (6, 1)  # a last line without newline parses


# ---- matrices, strings, transpose ---------------------------------------------------------


def test_blank_separates_matrix_elements_matlab_style():
    assert numbers(expr("[1 -2]")) == [1, -2]
    one = expr("[1 - 2]")
    assert len(one.rows[0]) == 1 and one.rows[0][0].op == "-"
    assert len(expr("[a -b]").rows[0]) == 2
    assert len(expr("[a - b]").rows[0]) == 1


def test_word_operators_inside_brackets_are_operators_not_elements():
    # `[a and b]` used to be three elements, the middle one a variable named `and`.
    (e,) = expr("[a and b]").rows[0]
    assert isinstance(e, ast.Logical) and e.op == "and"
    (e, one) = expr("[a OR b, 1]").rows[0]
    assert e.op == "or" and one.value == 1
    a, e = expr("[a not b]").rows[0]
    assert a.id == "a" and e.op == "not"
    assert [el.id for el in expr("[band or_x]").rows[0]] == ["band", "or_x"]


def test_continuation_inside_brackets_separates_like_a_blank():
    src = "FRAME 1 = [0 0 1.1 ...  position\n     0.707 0 0.707 0]\n"
    assert numbers(stmt(src).value) == [0, 0, 1.1, 0.707, 0, 0.707, 0]
    assert numbers(expr("[1 ...\n-2]")) == [1, -2]
    assert len(expr("[1 + ...\n 2]").rows[0]) == 1  # an operator before it continues
    assert len(expr("[1 ...\n - 2]").rows[0]) == 1  # `- 2`: binary, as in Matlab


def test_a_number_before_a_continuation():
    e = expr("1...\n+ 2")  # the dot after 1 starts `...`, not a decimal point
    assert e.op == "+" and e.left.value == 1 and (e.span.end_line, e.span.end_col) == (2, 4)
    assert expr("1.").value == 1.0 and expr("1.e3").value == 1000.0


def test_matrix_rows_and_separators():
    m = expr("[1, 2; 3 4]")
    assert [[el.value for el in row] for row in m.rows] == [[1, 2], [3, 4]]
    assert expr("[]").rows == [] and expr("[ ]").rows == []
    nested = expr("[[1 2]; [3 4]]")
    assert all(isinstance(row[0], ast.Matrix) for row in nested.rows)


def test_number_matrix_elements_have_exact_spans():
    src = "x = [0.0, -0.393 ,1e-3; +2 .5]"
    m = stmt(src + "\n").value
    flat = [el for row in m.rows for el in row]
    assert [text_of(src, el.span) for el in flat] == ["0.0", "-0.393", "1e-3", "+2", ".5"]
    assert [el.op for el in flat if isinstance(el, ast.Unary)] == ["-", "+"]
    assert text_of(src, flat[1].operand.span) == "0.393"
    assert [len(row) for row in m.rows] == [3, 2]
    assert text_of(src, m.span) == "[0.0, -0.393 ,1e-3; +2 .5]"
    assert flat[3].operand.is_int and not flat[0].is_int


def test_general_matrix_spans_include_the_brackets():
    src = "x = [a, f(1); -b 2]"
    m = stmt(src + "\n").value
    assert text_of(src, m.span) == "[a, f(1); -b 2]"
    assert text_of(src, m.rows[0][1].span) == "f(1)"


def test_transpose_versus_strings():
    t = expr("[a' b']'")
    assert isinstance(t, ast.Transpose)
    assert all(isinstance(el, ast.Transpose) for el in t.operand.rows[0])
    assert expr("'it''s'") == ast.String(ast.Span("t.mrl", 1, 5, 1, 12), "it's")
    assert expr('"a\\tb"').value == "a\tb"
    assert isinstance(expr("x''"), ast.Transpose)  # transpose twice
    assert isinstance(expr("f(1)'"), ast.Transpose)
    assert expr("['ab' 'cd']").rows[0][1].value == "cd"


# ---- operators ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "op", ["+", "-", "*", "/", "^", ".*", "./", ".^", "==", "~=", "<", "<=", ">", ">="]
)
def test_binary_operators(op):
    e = expr(f"a {op} b")
    assert isinstance(e, ast.Binary) and e.op == op
    assert (e.span.col, e.span.end_col) == (5, 9 + len(op))


def test_not_equal_spellings_and_logical_operators():
    assert expr("a != b").op == "~="
    for text, op in [("a && b", "and"), ("a and b", "and"), ("a || b", "or"), ("a OR b", "or")]:
        e = expr(text)
        assert isinstance(e, ast.Logical) and e.op == op
    for text in ["~a", "not a", "NOT a"]:
        e = expr(text)
        assert isinstance(e, ast.Unary) and e.op == "not"


def test_precedence_and_associativity():
    e = expr("1 + 2 * 3")
    assert e.op == "+" and e.right.op == "*"
    e = expr("1 - 2 - 3")
    assert e.op == "-" and e.left.op == "-"  # left associative
    e = expr("-2^2")
    assert isinstance(e, ast.Unary) and e.operand.op == "^"  # -(2^2), as Matlab
    e = expr("2^-1")
    assert e.op == "^" and isinstance(e.right, ast.Unary)
    e = expr("a && b || c")
    assert e.op == "or" and e.left.op == "and"
    e = expr("a || b && c")
    assert e.op == "or" and e.right.op == "and"
    e = expr("~a == b")  # as Matlab: unary ~ binds tighter than comparison
    assert e.op == "==" and e.left.op == "not"
    e = expr("2^3^2")  # as Matlab: ^ is left associative
    assert e.op == "^" and e.left.op == "^"
    e = expr("a < b + 1")
    assert e.op == "<" and e.right.op == "+"
    e = expr("(1 + 2) * 3")
    assert e.op == "*" and e.left.op == "+"


def test_parenthesised_operands_are_inside_the_enclosing_span():
    src = "x = (a) + (b)"
    e = stmt(src + "\n").value
    assert text_of(src, e.span) == "(a) + (b)"
    assert text_of(src, e.left.span) == "a"


def test_ranges():
    r2, r3 = expr("1:n"), expr("0:0.5:2")
    assert isinstance(r2, ast.Range) and r2.step is None and r2.stop.id == "n"
    assert (r3.start.value, r3.step.value, r3.stop.value) == (0, 0.5, 2)
    assert isinstance(expr("1:2 + 3").stop, ast.Binary)  # range binds looser than +


def test_calls_indexing_attributes_and_here():
    src = "x = f(1, 2)(3).b'"
    e = stmt(src + "\n").value
    assert isinstance(e, ast.Transpose)
    attr = e.operand
    assert isinstance(attr, ast.Attribute) and attr.name == "b"
    call2 = attr.obj
    assert isinstance(call2, ast.Call) and isinstance(call2.func, ast.Call)
    assert [a.value for a in call2.func.args] == [1, 2]
    assert text_of(src, call2.span) == "f(1, 2)(3)"
    assert text_of(src, e.span) == "f(1, 2)(3).b'"
    assert isinstance(expr("HERE"), ast.Here) and isinstance(expr("here + [0 0 1]").left, ast.Here)
    assert expr("robot.time").name == "time"


def test_numbers_remember_integer_spelling():
    assert expr("2").is_int and not expr("2.0").is_int and not expr("1e3").is_int
    assert expr(".5").value == 0.5


def test_walk_expressions_reaches_every_leaf():
    e = stmt("MOVE 1 + [a b*c]\n")
    names = [n.id for n in ast.walk_expressions(e) if isinstance(n, ast.Name)]
    assert names == ["a", "b", "c"]


def test_the_paper_listing_parses():
    source = (resources.data_dir("programs") / "visual_servo.mrl").read_text()
    program = parse(source, "programs/visual_servo.mrl")
    kinds = [type(s).__name__ for s in program.body]
    assert kinds[:4] == ["Global", "FrameDef", "FrameDef", "Escape"]
    assert kinds.count("Label") == 3 and kinds.count("Return") == 3
    assert kinds[-1] == "EndStmt"


# ---- syntax errors ------------------------------------------------------------------------


def test_for_without_next_names_the_open_block():
    d = first_error("FOR i = 1 TO 3\n  MOVE 1\n")
    assert (d.code, d.message) == ("E001", "FOR is never closed by NEXT")
    assert (d.span.line, d.span.col) == (1, 1)
    assert d.hint == "end the block with NEXT"


def test_next_without_for():
    d = first_error("x = 1\nNEXT i\n")
    assert d.message == "NEXT without a matching FOR"
    assert (d.span.line, d.span.col, d.span.end_col) == (2, 1, 5)


@pytest.mark.parametrize(
    ("source", "message", "line"),
    [
        ("REPEAT\n  x = 1\n", "REPEAT is never closed by UNTIL", 1),
        ("UNTIL x\n", "UNTIL without a matching REPEAT", 1),
        ("x = 1\nIF x THEN\n  y = 1\n", "IF is never closed by ENDIF", 2),
        ("ENDIF\n", "ENDIF without a matching IF", 1),
        ("x = 1\nEND IF\n", "END IF without a matching IF", 2),
        ("IF x THEN\n  y = 1\nELSE\nELSE\nENDIF\n", "ELSE without a matching IF", 4),
    ],
)
def test_unbalanced_blocks(source, message, line):
    d = first_error(source)
    assert (d.code, d.message, d.span.line) == ("E001", message, line)


def test_a_missing_closer_is_named_in_words():
    diags = errors("IF x THEN\n  y = 1\nELSE\n  y = 2\nELSE\n")
    assert [(d.span.line, d.label) for d in diags if d.span.line == 5] == [
        (5, "expected ENDIF or END IF")
    ]


def test_if_without_then_hints_at_then():
    d = first_error("IF x\n  y = 2\nENDIF\n")
    assert d.message == "unexpected end of line" and d.hint == "IF needs THEN after its condition"
    assert (d.span.line, d.span.col) == (1, 5)


def test_unclosed_bracket_and_parenthesis_hints():
    d = first_error("x = [1 2\n")
    assert d.hint == "close the bracket, or continue the line with `...`"
    d = first_error("x = (1 + 2\n")
    assert d.hint == "close the parenthesis, or continue the line with `...`"
    assert (d.span.line, d.span.col) == (1, 11)


def test_unterminated_string():
    d = first_error("x = 'abc\n")
    assert (d.code, d.message, d.span.col) == ("E002", "unterminated string", 5)


def test_keyword_used_as_a_name():
    d = first_error("move = 3\n")
    assert d.code == "E003" and d.message == "'move' is a keyword and cannot be used as a name"
    assert (d.span.col, d.span.end_col) == (1, 5)


def test_unexpected_character_and_token_in_words():
    d = first_error("x = @\n")
    assert (d.code, d.message, d.span.col) == ("E001", "unexpected character '@'", 5)
    d = first_error("MOVE )\n")
    assert d.message == "unexpected ')'" and d.label == "expected an expression"
    d = first_error("GOTO [1 2]\n")  # a number matrix reads as its bracket
    assert (d.message, d.span.col, d.span.end_col) == ("unexpected '['", 6, 7)


def test_every_bad_line_is_reported():
    diags = errors("MOVE )\nx = 1\nGOTO\ny = (\n")
    assert [d.span.line for d in diags] == [1, 3, 4]


def test_syntax_errors_come_in_source_order():
    # The bad line is found first, the REPEAT left open only after it is blanked.
    diags = errors("x = 1\nREPEAT\n  y = 2\n  (a) b\n")
    assert [(d.span.line, d.message) for d in diags] == [
        (2, "REPEAT is never closed by UNTIL"),
        (4, "unexpected '('"),
    ]


def test_deep_nesting_is_a_syntax_error_not_a_crash():
    for source in ["x = " + "-" * 3000 + "1\n", "x = " + "[" * 500 + "]" * 500 + "\n"]:
        d = first_error(source)
        assert (d.code, d.span.line, d.span.col) == ("E001", 1, 1)
        assert d.message == f"an expression nested more than {MAX_NESTING} levels deep"
    blocks = "REPEAT\n" * (MAX_NESTING + 1) + "UNTIL 1\n" * (MAX_NESTING + 1)
    d = first_error(blocks)
    assert d.message == f"blocks nested more than {MAX_NESTING} levels deep"
    assert d.span.line == MAX_NESTING + 1


def test_nesting_up_to_the_limit_and_long_flat_sums_are_fine():
    assert isinstance(expr("-" * (MAX_NESTING - 1) + "1"), ast.Unary)
    assert expr("+".join(["1"] * MAX_NESTING)).op == "+"
    assert expr("(" * 500 + "1" + ")" * 500).value == 1  # parentheses add no depth


def test_package_reexports_load_lazily():
    import matrol.language as language
    from matrol.language import lint, parser

    assert language.parse is parser.parse and language.lint_source is lint.lint_source
    code = "import sys, matrol.language.ast; print('lark' in sys.modules, 'numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_escape_block_indentation_counts_from_each_bang():
    """`!` lines at different columns form one block indented after their `!`."""
    (esc,) = parse("    ! for i in range(2):\n!     y = i\n", "a.mrl").body
    assert esc.code == "for i in range(2):\n    y = i"
    assert [ln.col for ln in esc.lines] == [7, 3]
