"""MatRoL source -> AST: the Lark grammar (grammar/matrol.lark) and a Transformer.

`parse(source, path)` returns a Program or raises MatrolError with every syntax
error the parser can recover to: after an error the offending line is blanked and
parsing starts again, up to a limit. Syntax errors are phrased in words ("expected
an expression"), not in Lark's terminal names.
"""

from __future__ import annotations

import re
from functools import cache

from lark import Lark, Token, Transformer, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from matrol import resources
from matrol.language import ast
from matrol.language.diagnostics import Diagnostic, MatrolError, error
from matrol.language.source import separate_matrix_elements

MAX_SYNTAX_ERRORS = 20

KEYWORDS = frozenset(
    """GLOBAL FRAME MOVE APPRO APPROACH DEPART TDEPART SPEED ACC ACCELERATION FORCE NULLMOVE
    TRAJECTORY GRIP DELAY STOP END LABEL GOSUB RETURN GOTO INCLUDE IF THEN ELSE ELSEIF ENDIF
    FOR TO STEP NEXT REPEAT UNTIL HERE AND OR NOT""".split()
)


@cache
def _lark() -> Lark:
    return Lark(
        resources.grammar_path().read_text(),
        parser="lalr",
        lexer="contextual",
        propagate_positions=True,
        maybe_placeholders=True,
    )


def parse(source: str, path: str = "<input>") -> ast.Program:
    """Parse MatRoL `source`; raise MatrolError listing the syntax errors."""
    diagnostics: list[Diagnostic] = []
    text = separate_matrix_elements(source)
    if text and not text.endswith("\n"):
        text += "\n"
    while True:
        try:
            body = _parse_text(text, path)
        except UnexpectedInput as exc:
            diag = _syntax_diagnostic(exc, text, path)
            diagnostics.append(diag)
            at_eof = isinstance(exc, UnexpectedEOF) or (
                isinstance(exc, UnexpectedToken) and exc.token.type == "$END"
            )
            blanked = _blank_line(text, diag.span.line)
            if at_eof or blanked == text or len(diagnostics) >= MAX_SYNTAX_ERRORS:
                break
            text = blanked
            continue
        if not diagnostics:
            return ast.Program(path=path, source=source, body=body)
        break
    raise MatrolError(diagnostics, source)


def _parse_text(text: str, path: str) -> list[ast.Stmt]:
    return _ToAst(path).transform(_lark().parse(text))


def _blank_line(text: str, line: int) -> str:
    lines = text.split("\n")
    if not 1 <= line <= len(lines) or not lines[line - 1].strip():
        return text
    lines[line - 1] = " " * len(lines[line - 1])
    return "\n".join(lines)


# ---- syntax errors in words ----------------------------------------------------------

_EXPRESSION_START = {"NUMBER", "NAME", "STRING", "HERE", "LPAR", "LSQB", "ADD_OP", "TILDE", "NOT"}
_OPERATOR = {"ADD_OP", "MUL_OP", "POW_OP", "CMP_OP", "ANDAND", "OROR", "AND", "OR", "TRANSPOSE"}
_STATEMENT_START = {
    "GLOBAL", "FRAME", "MOVE", "APPRO", "APPROACH", "DEPART", "TDEPART", "SPEED", "ACC",
    "ACCELERATION", "FORCE", "NULLMOVE", "TRAJECTORY", "GRIP", "DELAY", "STOP", "LABEL",
    "GOSUB", "RETURN", "GOTO", "INCLUDE", "ESCAPE", "IF", "FOR", "REPEAT",
}  # fmt: skip
_WORDS = {
    "NAME": "a name",
    "INT": "a frame number",
    "NUMBER": "a number",
    "STRING": "a string",
    "ESCAPE": "a `!` line",
    "_NL": "end of line",
    "$END": "end of file",
    "SEMICOLON": "';'",
    "EQUAL": "'='",
    "LPAR": "'('",
    "RPAR": "')'",
    "LSQB": "'['",
    "RSQB": "']'",
    "COMMA": "','",
    "COLON": "':'",
    "DOT": "'.'",
    "TRANSPOSE": "`'`",
    "TILDE": "'~'",
}


def expected_in_words(expected: set[str]) -> str:
    """Describe a set of Lark terminal names the way a person would."""
    names = set(expected)
    parts: list[str] = []
    if len(names & _STATEMENT_START) >= 5:
        parts.append("a statement")
        names -= _STATEMENT_START | {"NAME", "END"} | set(_BLOCK_CLOSERS)
    if names & _EXPRESSION_START >= {"NUMBER", "NAME"}:
        parts.append("an expression")
        names -= _EXPRESSION_START
    if len(names & _OPERATOR) >= 3:
        # After a complete value LALR's merged lookaheads list every closer of every
        # enclosing construct; "an operator or end of line" is what helps.
        parts.append("an operator")
        names &= {"_NL", "$END"}
    for name in sorted(names, key=_word_order):
        parts.append(_WORDS.get(name, name if name.isupper() else repr(name)))
    if not parts:
        return "something else"
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + " or " + parts[-1]


def _word_order(name: str) -> tuple[int, str]:
    return (0 if name in KEYWORDS else 1, name)


def _describe_token(token: Token) -> str:
    if token.type == "_NL":
        return "end of line"
    if token.type == "$END":
        return "end of file"
    if token.type == "ESCAPE":
        return "`!` line"
    if token.type in KEYWORDS:
        return f"keyword {token.value.upper()}"
    return f"'{token.value}'"


def _syntax_diagnostic(exc: UnexpectedInput, text: str, path: str) -> Diagnostic:
    line, col = exc.line, exc.column
    if isinstance(exc, UnexpectedCharacters):
        char = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        span = ast.Span(path, line, col, line, col + 1)
        if char in "'\"":
            return error(
                "E002",
                "unterminated string",
                span,
                "this quote is never closed",
                "close the string on the same line",
            )
        return error(
            "E001",
            f"unexpected character {char!r}",
            span,
            f"expected {expected_in_words(set(exc.allowed or ()))}",
        )
    if isinstance(exc, UnexpectedEOF) or (
        isinstance(exc, UnexpectedToken) and exc.token.type == "$END"
    ):
        opener = _unclosed_block(text)
        if opener is not None:
            line, col, keyword, closer = opener
            return error(
                "E001",
                f"{keyword} is never closed by {closer}",
                ast.Span(path, line, col, line, col + len(keyword)),
                "this block is still open at the end of the file",
                f"end the block with {closer}",
            )
        lines = text.rstrip().split("\n")
        span = ast.Span(path, len(lines), len(lines[-1]) + 1, len(lines), len(lines[-1]) + 1)
        expected = set(getattr(exc, "expected", ()) or ())
        return error(
            "E001", "unexpected end of file", span, f"expected {expected_in_words(expected)}"
        )
    assert isinstance(exc, UnexpectedToken)
    token = exc.token
    end_col = getattr(token, "end_column", None) or col + max(1, len(str(token.value)))
    span = ast.Span(path, line, col, getattr(token, "end_line", None) or line, end_col)
    expected = set(exc.expected or ())
    at_statement = len(expected & _STATEMENT_START) >= 5
    if token.type in _BLOCK_CLOSERS and at_statement:
        opener = _BLOCK_CLOSERS[token.type]
        return error(
            "E001",
            f"{token.value.upper()} without a matching {opener}",
            span,
            f"no open {opener} block here",
            f"remove it, or open the block with {opener}",
        )
    first_word = (text.split("\n")[line - 1].split() or [""])[0].upper()
    if first_word in _BLOCK_CLOSERS and first_word != token.value.upper():
        opener = _BLOCK_CLOSERS[first_word]
        word_col = text.split("\n")[line - 1].upper().index(first_word) + 1
        return error(
            "E001",
            f"{first_word} without a matching {opener}",
            ast.Span(path, line, word_col, line, word_col + len(first_word)),
            f"no open {opener} block here",
            f"remove it, or open the block with {opener}",
        )
    if token.type == "EQUAL" and not at_statement:
        before = text.split("\n")[line - 1][: col - 1].strip()
        if before.upper() in KEYWORDS:
            return error(
                "E003",
                f"'{before}' is a keyword and cannot be used as a name",
                ast.Span(path, line, col - 1 - len(before), line, col - 1),
                "a keyword",
                "choose another name",
            )
    if token.type in KEYWORDS and "NAME" in expected and not at_statement:
        return error(
            "E003",
            f"'{token.value}' is a keyword and cannot be used as a name",
            span,
            f"expected {expected_in_words(expected)}",
            "choose another name",
        )
    hint = ""
    if token.type == "_NL" and "RSQB" in expected:
        hint = "close the bracket, or continue the line with `...`"
    elif token.type == "_NL" and "RPAR" in expected:
        hint = "close the parenthesis, or continue the line with `...`"
    elif token.type == "_NL" and "THEN" in expected:
        hint = "IF needs THEN after its condition"
    return error(
        "E001",
        f"unexpected {_describe_token(token)}",
        span,
        f"expected {expected_in_words(expected)}",
        hint,
    )


_BLOCK_CLOSERS = {"UNTIL": "REPEAT", "NEXT": "FOR", "ENDIF": "IF", "ELSE": "IF", "ELSEIF": "IF"}
_OPENER = re.compile(r"^\s*(?:(REPEAT)\b|(FOR)\b|(IF)\b(?=.*\bTHEN\s*(?:%.*)?$))", re.IGNORECASE)
_CLOSER = re.compile(r"^\s*(?:(UNTIL)\b|(NEXT)\b|(ENDIF)\b|(END\s+IF)\b)", re.IGNORECASE)


def _unclosed_block(text: str) -> tuple[int, int, str, str] | None:
    """The innermost REPEAT, FOR or block IF left open: (line, col, keyword, closer)."""
    stack: list[tuple[int, int, str, str]] = []
    closers = {"REPEAT": "UNTIL", "FOR": "NEXT", "IF": "ENDIF"}
    for number, line in enumerate(text.split("\n"), start=1):
        if m := _OPENER.match(line):
            keyword = next(g for g in m.groups() if g).upper()
            stack.append((number, m.start(m.lastindex) + 1, keyword, closers[keyword]))
        elif (m := _CLOSER.match(line)) and stack:
            stack.pop()
    return stack[-1] if stack else None


# ---- tree -> AST -----------------------------------------------------------------


def _tok_span(path: str, tok: Token) -> ast.Span:
    return ast.Span(path, tok.line, tok.column, tok.end_line, tok.end_column)


def _is_keyword(item: object) -> bool:
    return isinstance(item, Token) and item.type in KEYWORDS


def _as_frame_target(expr: ast.Expr) -> ast.Expr:
    """Where a pose is expected a bare integer names a frame, also left of `+`/`-`."""
    if isinstance(expr, ast.Number) and expr.is_int:
        return ast.FrameRef(expr.span, int(expr.value))
    if isinstance(expr, ast.Binary) and expr.op in "+-":
        expr.left = _as_frame_target(expr.left)
    return expr


_PY_COMMENT = re.compile(r"""('''|\"\"\"|'|"|%)""")


def _strip_escape_comment(code: str) -> str:
    """Cut a `%` comment from a `!` line, ignoring `%` inside Python string literals."""
    i, n = 0, len(code)
    while i < n:
        m = _PY_COMMENT.search(code, i)
        if m is None:
            break
        if m.group() == "%":
            return code[: m.start()].rstrip()
        quote = m.group()
        j = m.end()
        while j < n:
            if code[j] == "\\":
                j += 2
                continue
            if code.startswith(quote, j):
                j += len(quote)
                break
            j += 1
        i = j
    return code.rstrip()


@v_args(meta=True)
class _ToAst(Transformer):
    def __init__(self, path: str):
        super().__init__()
        self.path = path

    def _span(self, meta) -> ast.Span:
        if getattr(meta, "empty", True):
            return ast.Span(self.path, 1, 1, 1, 1)
        return ast.Span(self.path, meta.line, meta.column, meta.end_line, meta.end_column)

    def _args(self, children):
        return [c for c in children if not _is_keyword(c)]

    # -- program structure

    def start(self, meta, children):
        return _merge_escapes(list(children))

    def body(self, meta, children):
        return _merge_escapes(list(children))

    # -- simple statements

    def global_stmt(self, meta, children):
        return ast.Global(self._span(meta), [str(t) for t in self._args(children)])

    def frame_key(self, meta, children):
        (tok,) = children
        return int(tok) if tok.type == "INT" else str(tok)

    def frame_stmt(self, meta, children):
        key, value = self._args(children)
        return ast.FrameDef(self._span(meta), key, _as_frame_target(value))

    def assign_stmt(self, meta, children):
        name, value = children
        return ast.Assign(self._span(meta), str(name), value)

    def index_assign_stmt(self, meta, children):
        name, indices, value = children
        return ast.IndexAssign(self._span(meta), str(name), indices, value)

    def call_stmt(self, meta, children):
        name, args = children
        span = self._span(meta)
        func = ast.Name(_tok_span(self.path, name), str(name))
        return ast.CallStmt(span, ast.Call(span, func, args or []))

    def move_stmt(self, meta, children):
        (target,) = self._args(children)
        return ast.Move(self._span(meta), _as_frame_target(target))

    def appro_stmt(self, meta, children):
        target, distance = self._args(children)
        return ast.Appro(self._span(meta), _as_frame_target(target), distance)

    def depart_stmt(self, meta, children):
        return ast.Depart(self._span(meta), *self._args(children))

    def tdepart_stmt(self, meta, children):
        return ast.TDepart(self._span(meta), *self._args(children))

    def speed_stmt(self, meta, children):
        return ast.Speed(self._span(meta), *self._args(children))

    def acc_stmt(self, meta, children):
        return ast.Acc(self._span(meta), *self._args(children))

    def force_stmt(self, meta, children):
        return ast.Force(self._span(meta), *self._args(children))

    def nullmove_stmt(self, meta, children):
        first, second = self._args(children)
        return ast.NullMove(self._span(meta), first, second)

    def trajectory_stmt(self, meta, children):
        toks = self._args(children)
        return ast.Trajectory(
            self._span(meta),
            [str(t).lower() for t in toks],
            [_tok_span(self.path, t) for t in toks],
        )

    def grip_stmt(self, meta, children):
        return ast.Grip(self._span(meta), *self._args(children))

    def delay_stmt(self, meta, children):
        return ast.Delay(self._span(meta), *self._args(children))

    def stop_stmt(self, meta, children):
        return ast.StopStmt(self._span(meta))

    def end_stmt(self, meta, children):
        return ast.EndStmt(self._span(meta))

    def label_stmt(self, meta, children):
        (name,) = self._args(children)
        return ast.Label(self._span(meta), str(name))

    def gosub_stmt(self, meta, children):
        (name,) = self._args(children)
        return ast.Gosub(self._span(meta), str(name))

    def return_stmt(self, meta, children):
        return ast.Return(self._span(meta))

    def goto_stmt(self, meta, children):
        (name,) = self._args(children)
        return ast.Goto(self._span(meta), str(name))

    def include_stmt(self, meta, children):
        (tok,) = self._args(children)
        return ast.Include(self._span(meta), _string_value(str(tok)))

    def escape_stmt(self, meta, children):
        (tok,) = children
        raw = str(tok)[1:]
        code = _strip_escape_comment(raw)
        lead = len(code) - len(code.lstrip())
        line = ast.EscapeLine(code.lstrip(), tok.line, tok.column + 1 + lead)
        return ast.Escape(self._span(meta), [line])

    # -- blocks

    def if_line(self, meta, children):
        cond, then, orelse = self._args(children)
        return ast.If(self._span(meta), [(cond, [then])], [orelse] if orelse else [], True)

    def if_block(self, meta, children):
        args = self._args(children)
        cond, body, *rest = args
        branches = [(cond, body)]
        orelse: list[ast.Stmt] = []
        for part in rest:
            if part is None:
                continue
            if isinstance(part, tuple) and part[0] == "elseif":
                branches.append((part[1], part[2]))
            elif isinstance(part, tuple) and part[0] == "else":
                orelse = part[1]
        return ast.If(self._span(meta), branches, orelse)

    def elseif_part(self, meta, children):
        cond, body = self._args(children)
        return ("elseif", cond, body)

    def else_part(self, meta, children):
        (body,) = self._args(children)
        return ("else", body)

    def endif(self, meta, children):
        return None

    def for_to(self, meta, children):
        # [STEP expr] leaves two placeholders when absent: the STEP token and the expr.
        start, stop, *rest = self._args(children)
        return (start, stop, rest[-1])

    def for_in(self, meta, children):
        (values,) = children
        return (values, None, None)

    def for_block(self, meta, children):
        var, (start, stop, step), body, next_var = self._args(children)
        return ast.For(
            self._span(meta),
            str(var),
            start,
            stop,
            step,
            body,
            str(next_var) if next_var is not None else None,
            _tok_span(self.path, next_var) if next_var is not None else None,
        )

    def repeat_block(self, meta, children):
        body, cond = self._args(children)
        return ast.Repeat(self._span(meta), body, cond)

    # -- expressions

    def _fold(self, meta, children, op_map=None):
        result = children[0]
        for i in range(1, len(children), 2):
            op_tok, right = children[i], children[i + 1]
            op = str(op_tok).lower()
            op = op_map.get(op, op) if op_map else op
            span = ast.Span(
                self.path,
                result.span.line,
                result.span.col,
                right.span.end_line,
                right.span.end_col,
            )
            if op in ("and", "or"):
                result = ast.Logical(span, op, result, right)
            else:
                result = ast.Binary(span, op, result, right)
        return result

    def or_expr(self, meta, children):
        return self._fold(meta, children, {"||": "or"})

    def and_expr(self, meta, children):
        return self._fold(meta, children, {"&&": "and"})

    def comparison(self, meta, children):
        return self._fold(meta, children, {"!=": "~="})

    def sum(self, meta, children):
        return self._fold(meta, children)

    def product(self, meta, children):
        return self._fold(meta, children)

    def power(self, meta, children):
        return self._fold(meta, children)

    def not_op(self, meta, children):
        _, operand = children
        return ast.Unary(self._span(meta), "not", operand)

    def sign(self, meta, children):
        op, operand = children
        return ast.Unary(self._span(meta), str(op), operand)

    def range2(self, meta, children):
        start, stop = children
        return ast.Range(self._span(meta), start, None, stop)

    def range3(self, meta, children):
        start, step, stop = children
        return ast.Range(self._span(meta), start, step, stop)

    def transpose(self, meta, children):
        return ast.Transpose(self._span(meta), children[0])

    def call(self, meta, children):
        func, args = children
        return ast.Call(self._span(meta), func, args or [])

    def attribute(self, meta, children):
        obj, name = children
        return ast.Attribute(self._span(meta), obj, str(name))

    def number(self, meta, children):
        (tok,) = children
        text = str(tok)
        return ast.Number(self._span(meta), float(text), text.isdigit())

    def string(self, meta, children):
        (tok,) = children
        return ast.String(self._span(meta), _string_value(str(tok)))

    def name(self, meta, children):
        (tok,) = children
        return ast.Name(self._span(meta), str(tok))

    def here(self, meta, children):
        return ast.Here(self._span(meta))

    def matrix(self, meta, children):
        rows = [r for r in children if r is not None]
        return ast.Matrix(self._span(meta), rows)

    def row(self, meta, children):
        return list(children)

    def args(self, meta, children):
        return list(children)


def _string_value(text: str) -> str:
    quote, inner = text[0], text[1:-1]
    if quote == "'":
        return inner.replace("''", "'")
    return bytes(inner, "utf-8").decode("unicode_escape") if "\\" in inner else inner


def _merge_escapes(stmts: list) -> list[ast.Stmt]:
    """Consecutive `!` lines form one Python block (dedented together)."""
    out: list[ast.Stmt] = []
    for stmt in stmts:
        if stmt is None:
            continue
        prev = out[-1] if out else None
        if (
            isinstance(stmt, ast.Escape)
            and isinstance(prev, ast.Escape)
            and stmt.lines[0].line == prev.lines[-1].line + 1
        ):
            prev.lines.extend(stmt.lines)
            prev.span = ast.Span(
                prev.span.path, prev.span.line, prev.span.col, stmt.span.end_line, stmt.span.end_col
            )
            continue
        out.append(stmt)
    for stmt in out:
        if isinstance(stmt, ast.Escape) and len(stmt.lines) > 1:
            _dedent_escape(stmt)
    return out


def _dedent_escape(stmt: ast.Escape) -> None:
    """Keep the block's relative indentation: strip what all its lines share."""
    lines = stmt.lines
    # Each line was lstripped on its own; recover indentation from the recorded columns.
    base = min(line.col for line in lines if line.code)
    for line in lines:
        if line.code:
            indent = line.col - base
            line.code = " " * indent + line.code
            line.col = base
