"""Hypothesis strategies for MatRoL source text: valid programs and mutated ones.

Importable from any test (`from tests.language.strategies import any_programs`), so
that the same programs can be fed to the parser, lint and the interpreter.

- `matrol_programs()`: syntactically valid programs built along the grammar: every
  statement, blocks nested a few deep, expressions over every operator and literal,
  `;` separators, comments, `...` continuations, keywords in any case. They parse
  (tests/language/test_fuzz.py checks it); they need not make sense or run.
- `mutated_programs()`: a CORPUS program or a generated one after a few edits: lines
  deleted, duplicated, swapped; tokens deleted, duplicated, swapped; characters,
  keywords, brackets and quotes inserted. Mostly invalid.
- `any_programs()`: either.
"""

from __future__ import annotations

import random
import re

from hypothesis import strategies as st

from matrol import resources

NAMES = ("a", "b", "x1", "ex", "ey", "atk_pos", "Count", "_t", "robot", "v")
LABELS = ("vservo", "grasp", "put", "loop", "done")
TRAJECTORY_WORDS = ("cartesian", "joint", "trapezoid", "quintic", "minjerk", "fast")
PYTHON = (
    "atks('A');",
    "[xc,ex,ey] = vsm_Rot(atk_pos,atk_rot);",
    "a = b + 1  % a comment",
    "print('50% done')",
    "x = (1,",  # not Python: still a valid `!` line
    "if a:",
    "    b = 2",
    "",
)

_LISTING = (resources.data_dir("programs") / "visual_servo.mrl").read_text()

CORPUS: tuple[str, ...] = (
    _LISTING,
    "FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]\nMOVE 1\nAPPRO 1 + [0 0 0.1], 0.05\nSTOP\n",
    "GLOBAL n\nn = 0\nLABEL loop\nn = n + 1\nIF n < 3 THEN GOTO loop\nEND\n",
    "FOR i = 1 TO 5 STEP 2\n  x(i) = i^2\nNEXT i\nfor k = [1 -2 3]'\n  y = k'\nnext\n",
    "REPEAT\n  ! err = step()\n  ! if err > 1:\n  !     err = 1\nUNTIL err < 0.01 || ~ok\n",
    "IF a == 1 THEN\n  GRIP 1\nELSEIF a ~= 2 THEN\n  GRIP 0\nELSE\n  DELAY 0.5\nEND IF\n",
    "SPEED 0.2; ACC 0.5; TRAJECTORY joint, quintic\nNULLMOVE 1, 0.3\nFORCE 1, [0 0 -5]\n",
    "x = [1 -2; 3 - 4]; s = 'it''s'; t = \"tab\\t\"\nz = f(x, 1:3)(2).b' .* 2 ./ 4 .^ 2\n",
    "GOSUB setup\nTDEPART [0 0 0.15]\nDEPART 0.1\nSTOP\nLABEL setup\nFRAME 2 = HERE\nRETURN\n",
    "v = [0 0 1.1 ...\n     0.707 0 -0.707 0]\nIF v(3) > 1 && not done THEN MOVE v ELSE STOP\n",
)

_KEYWORDS = (
    "GLOBAL FRAME MOVE APPRO APPROACH DEPART TDEPART SPEED ACC ACCELERATION FORCE NULLMOVE "
    "TRAJECTORY GRIP DELAY STOP END LABEL GOSUB RETURN GOTO INCLUDE IF THEN ELSE ELSEIF "
    "ENDIF FOR TO STEP NEXT REPEAT UNTIL HERE AND OR NOT"
).split()
_NOISE = list("[](){}'\";,%!.:=+-*/^~&|<>\\@#$?`") + ["\t", "\x00", "é", "\u2028", "\x0c", "\r"]


def _keyword(word: str) -> st.SearchStrategy[str]:
    return st.sampled_from((word, word.lower(), word.capitalize()))


# ---- generation ---------------------------------------------------------------------------
#
# A plain generator driven by one seed that Hypothesis draws: building thousands of
# programs through nested strategies took about 0.5 s each, this takes about 1 ms. A
# failing example is still reported as its full source text (shrinking is by seed).


class _Writer(random.Random):
    """Writes valid MatRoL along the grammar's levels (see grammar/matrol.lark)."""

    def kw(self, word: str) -> str:
        return self.choice((word, word, word.lower(), word.capitalize()))

    def pick(self, options):
        return self.choice(options)

    def maybe(self, p: float = 0.5) -> bool:
        return self.random() < p

    # -- expressions, from the loosest level down

    def expr(self, depth: int = 1) -> str:
        text = self.negated(depth)
        for _ in range(self.pick((0, 0, 0, 0, 0, 1, 2))):
            text += f" {self.pick(('&&', '||', 'and', 'or', 'AND'))} {self.negated(depth)}"
        return text

    def negated(self, depth: int) -> str:
        return self.pick(("", "", "", "~", "not ", "NOT ")) + self.comparison(depth)

    def comparison(self, depth: int) -> str:
        text = self.ranged(depth)
        if self.maybe(0.15):
            text += f" {self.pick(('==', '~=', '!=', '<', '<=', '>', '>='))} {self.ranged(depth)}"
        return text

    def ranged(self, depth: int) -> str:
        parts = [self.arith(depth) for _ in range(self.pick((1,) * 8 + (2, 3)))]
        return ":".join(parts)

    def arith(self, depth: int) -> str:
        text = self.unary(depth)
        for k in range(self.pick((0, 0, 0, 1, 1, 2, 3))):
            op = self.pick(("+", "-", "*", "/", ".*", "./"))
            # Now and then the line breaks after the operator: a `...` continuation.
            gap = " ...  comment\n    " if k == 1 and self.maybe(0.3) else " "
            text += f" {op}{gap}{self.unary(depth)}"
        return text

    def unary(self, depth: int) -> str:
        text = self.primary(depth)
        power = self.pick(("", "", "", " ^ ", " .^ ", "^-"))
        if power:
            text += power + self.primary(0)
        return self.pick(("", "", "", "-", "+")) + text

    def primary(self, depth: int) -> str:
        kind = self.randrange(14 if depth > 0 and self.maybe(0.5) else 7)
        if kind == 0:
            return self.number()
        if kind in (1, 2):
            return self.pick(NAMES)
        if kind == 3:
            return self.pick(("'A'", "'it''s'", '"x\\ty"', "''"))
        if kind == 4:
            return self.kw("HERE")
        if kind == 5:
            return self.number_matrix()
        if kind == 6:
            return self.pick(("[]", "robot.time", "v.b"))
        inner = depth - 1
        if kind == 7:
            text = f"({self.expr(inner)})"
        elif kind in (8, 9):
            rows = []
            for _ in range(self.pick((1, 1, 1, 2))):
                els = [self.expr(inner) for _ in range(self.pick((1, 2, 2, 3)))]
                rows.append(self.pick((" ", ", ")).join(els))
            text = "[" + "; ".join(rows) + "]"
        elif kind in (10, 11):
            args = [self.expr(inner) for _ in range(self.pick((0, 1, 1, 1, 2)))]
            text = f"{self.pick(NAMES)}({', '.join(args)})"
        else:
            text = self.pick(NAMES)
        return text + "'" if self.maybe(0.15) else text  # no transpose of a string

    def number(self) -> str:
        kind = self.randrange(4)
        if kind == 0:
            return str(self.randrange(21))
        if kind == 1:
            return f"{self.uniform(0, 10):.3g}"
        if kind == 2:
            return f"{self.uniform(-1, 1):.3f}".lstrip("-")
        return self.pick(("0.707", ".5", "1.", "1e-3", "2.5E+2"))

    def number_matrix(self) -> str:
        rows = []
        for _ in range(self.pick((1, 1, 2))):
            els = [self.pick(("", "", "-", "+")) + self.number() for _ in range(self.randint(1, 7))]
            rows.append(self.pick((" ", ", ")).join(els))
        return "[" + "; ".join(rows) + "]"

    # -- statements

    def simple(self) -> str:
        """A simple statement (no block, no `!` line)."""
        e = self.expr
        kind = self.randrange(24)
        if kind == 0:
            return self.kw("GLOBAL") + " " + " ".join(self.sample(NAMES, self.randint(1, 3)))
        if kind == 1:
            key = self.pick((str(self.randint(1, 5)), self.pick(NAMES)))
            return f"{self.kw('FRAME')} {key} = {e()}"
        if kind in (2, 3):
            return f"{self.pick(NAMES)} = {e()}"
        if kind == 4:
            return f"{self.pick(NAMES)}({e()}, {e()}) = {e()}"
        if kind == 5:
            args = ", ".join(e() for _ in range(self.randint(0, 2)))
            return f"{self.pick(NAMES)}({args})"
        if kind == 6:
            distance = f", {e()}" if self.maybe() else ""
            return f"{self.pick(('APPRO', 'APPROACH', 'appro'))} {e()}{distance}"
        if kind == 7:
            return f"{self.kw('FORCE')} {e()}" + (f", {e()}" if self.maybe() else "")
        if kind == 8:
            args = [e() for _ in range(self.pick((0, 1, 2)))]
            return self.kw("NULLMOVE") + (" " + ", ".join(args) if args else "")
        if kind == 9:
            modes = [self.pick(TRAJECTORY_WORDS) for _ in range(self.randint(1, 2))]
            return f"{self.kw('TRAJECTORY')} {', '.join(modes)}"
        if kind == 10:
            return f"{self.pick(('ACC', 'ACCELERATION'))} {e()}"
        if kind <= 16:
            word = ("MOVE", "DEPART", "TDEPART", "SPEED", "GRIP", "DELAY")[kind - 11]
            return f"{self.kw(word)} {e()}"
        if kind <= 19:
            return self.kw(("STOP", "END", "RETURN")[kind - 17])
        if kind <= 22:
            return f"{self.kw(('LABEL', 'GOSUB', 'GOTO')[kind - 20])} {self.pick(LABELS)}"
        return self.kw("INCLUDE") + ' "lib.mrl"'

    def statement(self, depth: int) -> str:
        """One statement or block (source lines without the final newline)."""
        kind = self.randrange(9 if depth > 0 else 6)  # 6, 7, 8: blocks
        if kind in (0, 1, 5):
            return self.simple()
        if kind == 2:
            return "; ".join(self.simple() for _ in range(self.randint(2, 3)))
        if kind == 3:
            return "\n".join(f"! {self.pick(PYTHON)}" for _ in range(self.randint(1, 3)))
        if kind == 4:
            orelse = f" {self.kw('ELSE')} {self.simple()}" if self.maybe() else ""
            return f"{self.kw('IF')} {self.expr()} {self.kw('THEN')} {self.simple()}{orelse}"
        body = lambda: self.lines(depth - 1, 2)  # noqa: E731
        if kind == 6:
            text = f"IF {self.expr()} THEN\n{body()}"
            for _ in range(self.pick((0, 0, 1, 2))):
                text += f"ELSEIF {self.expr()} THEN\n{body()}"
            if self.maybe():
                text += f"ELSE\n{body()}"
            return text + self.pick(("ENDIF", "END IF", "endif"))
        if kind == 7:
            var = self.pick(("i", "k"))
            if self.maybe():
                step = f" STEP {self.expr()}" if self.maybe() else ""
                header = f"{self.expr()} TO {self.expr()}{step}"
            else:
                header = self.expr()
            closing = self.pick(("", f" {var}"))
            return f"{self.kw('FOR')} {var} = {header}\n{body()}{self.kw('NEXT')}{closing}"
        return f"{self.kw('REPEAT')}\n{body()}{self.kw('UNTIL')} {self.expr()}"

    def lines(self, depth: int, most: int) -> str:
        """Up to `most` statements, one a line, some indented, `;`-ended or commented."""
        out = []
        for _ in range(self.randint(0, most)):
            indent = self.pick(("", "", "  ", "\t"))
            trailer = self.pick(("", "", ";", " % a comment", ";  % comment 'quoted'"))
            out.append(f"{indent}{self.statement(depth)}{trailer}\n")
        return "".join(out)

    def program(self, max_lines: int) -> str:
        head = self.pick(("", "% generated\n", "\n\n"))
        return head + self.lines(2, max_lines)


def write_program(seed: int, max_lines: int = 5) -> str:
    """The valid program that `seed` writes (deterministic): up to `max_lines` top-level
    statements, blocks nested two deep."""
    return _Writer(seed).program(max_lines)


def matrol_programs(max_lines: int = 5) -> st.SearchStrategy[str]:
    """A syntactically valid MatRoL program."""
    return st.integers(0, 2**32 - 1).map(lambda seed: write_program(seed, max_lines))


# ---- mutations --------------------------------------------------------------------------

_TOKEN = re.compile(r"\s+|[A-Za-z_][A-Za-z_0-9]*|[0-9.]+|.", re.DOTALL)


@st.composite
def mutated_programs(draw, base: st.SearchStrategy[str] | None = None) -> str:
    """A valid program (CORPUS or generated) after one to four random edits."""
    if base is None:
        base = st.one_of(st.sampled_from(CORPUS), matrol_programs(3))
    text = draw(base)
    for _ in range(draw(st.integers(1, 4))):
        text = _MUTATIONS[draw(st.integers(0, len(_MUTATIONS) - 1))](draw, text)
    return text


def _mutate_lines(draw, text: str) -> str:
    lines = text.split("\n")
    i = draw(st.integers(0, len(lines) - 1))
    j = draw(st.integers(0, len(lines) - 1))
    kind = draw(st.sampled_from(("delete", "duplicate", "swap", "corpus")))
    if kind == "delete" and len(lines) > 1:
        del lines[i]
    elif kind == "duplicate":
        lines.insert(j, lines[i])
    elif kind == "swap":
        lines[i], lines[j] = lines[j], lines[i]
    else:
        donor = draw(st.sampled_from(CORPUS)).split("\n")
        lines.insert(i, donor[draw(st.integers(0, len(donor) - 1))])
    return "\n".join(lines)


def _mutate_tokens(draw, text: str) -> str:
    tokens = _TOKEN.findall(text) or [""]
    i = draw(st.integers(0, len(tokens) - 1))
    kind = draw(st.sampled_from(("delete", "duplicate", "swap")))
    if kind == "delete":
        del tokens[i]
    elif kind == "duplicate":
        tokens.insert(i, tokens[i])
    elif i + 1 < len(tokens):
        tokens[i], tokens[i + 1] = tokens[i + 1], tokens[i]
    return "".join(tokens)


def _insert(draw, text: str) -> str:
    at = draw(st.integers(0, len(text)))
    what = draw(
        st.one_of(
            st.sampled_from(_NOISE),
            st.sampled_from(_KEYWORDS).map(lambda k: f" {k} "),
            st.sampled_from(("[", "]", "(", ")", "'", '"', "...", "\n", "!", "%", "; ")),
            st.sampled_from(('"\\x"', '"\\N{x}"', '"\\u00e9"', "'''", "[1 -2 ...", "\\")),
            st.text(max_size=3),
        )
    )
    return text[:at] + what + text[at:]


_MUTATIONS = (_mutate_lines, _mutate_tokens, _insert, _insert)


def any_programs() -> st.SearchStrategy[str]:
    """A generated valid program or a mutated one."""
    return st.one_of(matrol_programs(), mutated_programs())
