"""Hypothesis strategies for MatRoL programs that *run*: for fuzzing the interpreter.

(The builders are cached: a strategy tree built afresh for every draw made data
generation, not the runs, take most of the fuzz's time.)

tests/language/strategies.py builds programs along the grammar; most of them stop at
their first statement at run time (an undefined name, a frame that is not a pose).
These go further: a prelude defines the names, frames and a subroutine the body uses,
the body's robot commands mostly take sensible arguments (reachable frames, small
offsets, SPEED in (0, 1]) and now and then wrong ones, loops are usually bounded, and
control flow (GOSUB, GOTO, nested blocks, `!` blocks) is mixed with motion, so that a
0.3 s run reaches the interpreter's corners instead of its first error.

- `runnable_programs()`: mostly valid programs of that kind;
- `mutated_runnable_programs()`: one of them after a few random edits (lines and
  tokens deleted, duplicated, swapped, noise inserted): mostly broken.
"""

from __future__ import annotations

import functools
import re

from hypothesis import strategies as st

PRELUDE = """\
GLOBAL g, h
g = 0
h = []
a = 1
b = 2.5
v = [1 2 3]
M = [1 2; 3 4]
s = 'abc'
n = 0
FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]
FRAME 2 = [0.45 0.1 0.7 0.7071 0 -0.7071 0]
FRAME home = [0.55 -0.1 0.75 0.7071 0 -0.7071 0]
"""
SUBROUTINES = """\
END
LABEL sub1
g = g + 1
RETURN
LABEL sub2
h = [h 1]
GOSUB sub1
RETURN
"""

SCALARS = ("a", "b", "n", "g", "v(1)", "M(2,1)", "numel(v)", "robot.time")
VECTORS = ("v", "M", "[a b]", "v'", "HERE", "s", "h")
SMALL = ("0", "0.01", "0.02", "-0.03", "0.05")


def _number() -> st.SearchStrategy[str]:
    return st.one_of(
        st.integers(-3, 5).map(str),
        st.sampled_from(("0.5", "0.25", "1e-3", "2.5", "-1.5", "0", "10", "1e6")),
    )


@functools.cache
def expressions(depth: int = 2) -> st.SearchStrategy[str]:
    """An expression over the prelude's names, every operator, builtins and literals."""
    atom = st.one_of(_number(), st.sampled_from(SCALARS + VECTORS + ("'x'", "[]", "pi")))
    if depth <= 0:
        return atom
    inner = expressions(depth - 1)
    binary = st.tuples(
        inner,
        st.sampled_from(("+", "-", "*", "/", "^", ".*", "./", ".^", "==", "~=", "!=", "<",
                         "<=", ">", ">=", "&&", "||", "and", "or", ":")),
        inner,
    ).map(" ".join)  # fmt: skip
    unary = st.tuples(st.sampled_from(("-", "~", "not ", "+")), inner).map("".join)
    call = st.tuples(
        st.sampled_from(("sin", "cos", "sqrt", "abs", "norm", "max", "min", "numel", "length",
                         "zeros", "ones", "mod", "floor", "size", "deg2rad", "frame_rpy")),
        st.lists(inner, min_size=1, max_size=2),
    ).map(lambda t: f"{t[0]}({', '.join(t[1])})")  # fmt: skip
    index = st.tuples(st.sampled_from(("v", "M", "s", "h")), st.lists(inner, max_size=2)).map(
        lambda t: f"{t[0]}({', '.join(t[1])})"
    )
    matrix = st.lists(inner, min_size=1, max_size=3).map(lambda es: "[" + " ".join(es) + "]")
    return st.one_of(atom, binary, unary, call, index, matrix, inner.map(lambda e: f"({e})'"))


@functools.cache
def _pose() -> st.SearchStrategy[str]:
    """A pose expression: mostly reachable, sometimes not (far away, malformed)."""
    offset = st.tuples(st.sampled_from(SMALL), st.sampled_from(SMALL), st.sampled_from(SMALL))
    return st.one_of(
        st.sampled_from(("1", "2", "home", "HERE")),
        st.tuples(st.sampled_from(("1", "2", "home", "HERE")), offset).map(
            lambda t: f"{t[0]} + [{' '.join(t[1])}]"
        ),
        st.sampled_from(
            ("1 + [0 0 0 0 0 0.2]", "[0.5 0 0.75 0.7071 0 -0.7071 0]", "frame2T(1)",
             "[3 0 0 1 0 0 0]", "[1 2 3]", "3", "v", "[0.5 0 0.8 0 0 0 0]")
        ),
    )  # fmt: skip


@functools.cache
def _fraction() -> st.SearchStrategy[str]:
    return st.sampled_from(("0.5", "1", "0.2", "0.8", "0", "1.5", "-1", "a / 4", "'fast'"))


@functools.cache
def simple_statements() -> st.SearchStrategy[str]:
    e = expressions(1)
    name = st.sampled_from(("a", "b", "n", "x", "y", "g", "h", "v", "s"))
    return st.one_of(
        st.tuples(name, expressions(2)).map(lambda t: f"{t[0]} = {t[1]}"),
        st.tuples(st.sampled_from(("v", "M", "x")), st.lists(e, min_size=1, max_size=2), e).map(
            lambda t: f"{t[0]}({', '.join(t[1])}) = {t[2]}"
        ),
        st.tuples(st.sampled_from(("sin", "norm", "size", "max")), e).map(
            lambda t: f"{t[0]}({t[1]})"
        ),
        st.tuples(st.sampled_from(("3", "4", "tool")), _pose()).map(
            lambda t: f"FRAME {t[0]} = {t[1]}"
        ),
        _pose().map(lambda p: f"MOVE {p}"),
        st.tuples(
            st.sampled_from(("APPRO", "APPROACH")),
            _pose(),
            st.sampled_from(("", ", 0.05", ", a / 20", ", 's'")),
        ).map(lambda t: f"{t[0]} {t[1]}{t[2]}"),
        st.sampled_from(SMALL).map(lambda d: f"DEPART {d}"),
        st.tuples(st.sampled_from(SMALL), st.sampled_from(SMALL)).map(
            lambda t: f"DEPART [{t[0]} 0 {t[1]}]"
        ),
        st.tuples(st.sampled_from(SMALL), st.sampled_from(("", " 0 0 0.1"))).map(
            lambda t: f"TDEPART [0 0 {t[0]}{t[1]}]"
        ),
        _fraction().map(lambda f: f"SPEED {f}"),
        st.tuples(st.sampled_from(("ACC", "ACCELERATION")), _fraction()).map(" ".join),
        st.sampled_from(("FORCE 0", "FORCE 1, [0 0 0 0 0]", "FORCE 1, [0 0 -5 0 0 0]",
                         "FORCE 1", "FORCE 1, [1 2 3 4 5 6 7]", "FORCE v")),
        st.sampled_from(("NULLMOVE", "NULLMOVE 3, 0.1", "NULLMOVE 1, -0.1", "NULLMOVE 9, 0",
                         "NULLMOVE [0 -0.5 0.1 1.9 0 0.2 0]", "NULLMOVE v", "NULLMOVE 2, 's'")),
        st.lists(st.sampled_from(("CARTESIAN", "JOINT", "TRAPEZOID", "QUINTIC", "MINJERK",
                                  "SPLINE")), min_size=1, max_size=2).map(
            lambda ms: "TRAJECTORY " + ", ".join(ms)
        ),
        st.sampled_from(("GRIP 0", "GRIP 1", "GRIP 0.5", "GRIP a", "GRIP 's'")),
        st.sampled_from(("DELAY 0", "DELAY 0.01", "DELAY 0.05", "DELAY -1", "DELAY a / 100")),
        st.sampled_from(("GOSUB sub1", "GOSUB sub2", "RETURN", "STOP", "END")),
    )  # fmt: skip


@functools.cache
def _escape() -> st.SearchStrategy[str]:
    line = st.sampled_from(
        (
            "! x = a + 1",
            "! g = float(np.sum(robot.q))",
            "! y = [i * 2 for i in range(3)]",
            "! s = 'py%s' % 'thon'  % a comment",
            "! h = np.array([1.0, 2.0])",
            "! import math\n! b = math.sqrt(abs(a))",
            "! if a > 0:\n!     x = 1\n! else:\n!     x = 2",
            "! def f(z):\n!     return z / (z - z)\n! w = f(1)",
            "! raise ValueError('from Python')",
            "! t = robot.tcp[2]",
            "! v = v * 2",
        )
    )
    return line


@functools.cache
def statements(depth: int = 2) -> st.SearchStrategy[str]:
    """A statement or a block (source lines, no trailing newline)."""
    leaves = st.one_of(
        simple_statements(),
        simple_statements(),
        _escape(),
        st.tuples(expressions(1), simple_statements(), st.booleans(), simple_statements()).map(
            lambda t: f"IF {t[0]} THEN {t[1]}" + (f" ELSE {t[3]}" if t[2] else "")
        ),
    )
    if depth <= 0:
        return leaves
    body = st.lists(statements(depth - 1), max_size=3).map("\n".join)
    cond = expressions(1)
    if_block = st.tuples(cond, body, st.lists(st.tuples(cond, body), max_size=1), body,
                         st.sampled_from(("ENDIF", "END IF"))).map(
        lambda t: "\n".join(
            [f"IF {t[0]} THEN", t[1]]
            + [f"ELSEIF {c} THEN\n{b}" for c, b in t[2]]
            + (["ELSE", t[3]] if t[3] else [])
            + [t[4]]
        )
    )  # fmt: skip
    for_to = st.tuples(
        st.sampled_from(("1 TO 3", "3 TO 1 STEP -1", "0 TO 1 STEP 0.5", "1 TO 0", "1 TO a",
                         "1:2", "v", "[]", "1 TO 3 STEP 0", "1 TO 1e9")),
        body,
    ).map(lambda t: f"FOR i = {t[0]}\n{t[1]}\nNEXT i")  # fmt: skip
    repeat = st.tuples(body, st.sampled_from(("n >= 3", "1", "0", "robot.time > 0.05", "v"))).map(
        lambda t: f"REPEAT\nn = n + 1\n{t[0]}\nUNTIL {t[1]}"
    )
    label = st.integers(0, 10**6)  # a repeated label is rare, and still runs (E102)
    goto_loop = st.tuples(label, body).map(
        lambda t: f"LABEL again{t[0]}\nn = n + 1\n{t[1]}\nIF n < 3 THEN GOTO again{t[0]}"
    )
    goto_skip = st.tuples(label, body).map(lambda t: f"GOTO skip{t[0]}\n{t[1]}\nLABEL skip{t[0]}")
    return st.one_of(leaves, if_block, for_to, repeat, goto_loop, goto_skip)


@functools.cache
def runnable_programs(max_statements: int = 8) -> st.SearchStrategy[str]:
    """The prelude, a body of statements and blocks, then the subroutines."""
    body = st.lists(statements(2), min_size=1, max_size=max_statements).map("\n".join)
    return body.map(lambda b: PRELUDE + b + "\n" + SUBROUTINES)


_TOKEN = re.compile(r"\s+|[A-Za-z_][A-Za-z_0-9]*|[0-9.]+|.", re.DOTALL)
_NOISE = (
    *"[]()'\"!%;,:=-^\t\n",
    *("...", " MOVE ", " END ", " IF ", " RETURN ", " NEXT ", " UNTIL ", "é", "\x00"),
)


@st.composite
def mutated_runnable_programs(draw) -> str:
    """A runnable program after one to three random edits."""
    text = draw(runnable_programs())
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(("line", "token", "insert", "number")))
        if kind == "line":
            lines = text.split("\n")
            i, j = (draw(st.integers(0, len(lines) - 1)) for _ in range(2))
            op = draw(st.sampled_from(("delete", "duplicate", "swap")))
            if op == "delete":
                del lines[i]
            elif op == "duplicate":
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
        elif kind == "token":
            tokens = _TOKEN.findall(text)
            i = draw(st.integers(0, len(tokens) - 1))
            if draw(st.booleans()):
                del tokens[i]
            else:
                tokens.insert(i, tokens[draw(st.integers(0, len(tokens) - 1))])
            text = "".join(tokens)
        elif kind == "insert":
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.sampled_from(_NOISE)) + text[at:]
        else:
            numbers = list(re.finditer(r"\d+(\.\d+)?", text))
            if numbers:
                m = numbers[draw(st.integers(0, len(numbers) - 1))]
                new = draw(st.sampled_from(("0", "-1", "1e9", "7", "0.0001", "3.5")))
                text = text[: m.start()] + new + text[m.end() :]
    return text
