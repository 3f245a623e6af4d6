"""Reading the fenced blocks of a docs page, and comparing shown output with real output.

The conventions a page keeps (docs/tutorial.md, language.md, cli.md), which
tests/docs/test_docs.py relies on:

- A ```matrol block is a program. It is *named* by its first line, a comment
  `% NAME.mrl` (anything may follow the name: `% pick.mrl: go down ...`), or by the
  paragraph just before it saying "save this as `NAME.mrl`" or "with this `NAME.mrl`".
  Named programs are written into the temporary directory a page's commands run in.
  A program with a line that is only `...` is an *excerpt* of the file the paragraph
  before it names (`programs/X.mrl`): its lines must appear there in order.
- A fenced block whose first line starts with `$ ` is a transcript: each `$ ` line is a
  command, and the lines up to the next `$ ` line are what it prints (stdout and
  stderr together, in order).
- A ```sh block is a list of commands, one a line (`# ...` is a comment), shown
  without output: each must run and exit 0.
- A plain ``` block right after a program (nothing but blank lines between) is the
  output of running that program.
- In a program, the comment on a line that prints (an escape or call statement with
  `print(`, or a call statement such as `greet('PA10')`), or a comment-only line right
  after such a line, is what that line prints. A diagnostic code in a line's comment
  (`% R001: ...`, `(lint warns W203)`) is a diagnostic the program raises at that line.

Shown output matches printed output when, line by line (`...` stands for any number of
skipped lines), the numbers agree to the decimals shown (`0.4` matches 0.39997181,
`1851` only 1851) and the text between them agrees with whitespace ignored, except a
line's leading gutter (`  |      ^`), kept exactly so that a caret's column counts.
Machine-dependent values are not compared: the wall time (`0.08 s wall`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

FENCE = re.compile(r"^```(\w*)\s*$")
NAME_COMMENT = re.compile(r"^%\s*([\w.-]+\.mrl)\b")
NAME_PROSE = re.compile(r"(?:save this as|with this)\s+`([\w.-]+\.mrl)`", re.IGNORECASE)
CODE = re.compile(r"\b([EWR]\d{3})\b")


@dataclass
class Block:
    page: str
    line: int  # 1-based line of the opening fence
    lang: str
    text: str
    section: str  # the nearest heading above
    prose: str  # the paragraph just before the block
    after_program: bool = False  # a plain block right after a ```matrol block
    kind: str = ""
    name: str | None = None
    output: Block | None = field(default=None, repr=False)

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}"

    @property
    def lines(self) -> list[str]:
        return self.text.split("\n")


def read_blocks(path: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, classified (Block.kind):
    program, excerpt, transcript, commands, output, other."""
    text = path.read_text().split("\n")
    blocks: list[Block] = []
    section, seen, after_program = "", [], False  # seen: the lines since the last block
    i = 0
    while i < len(text):
        line = text[i]
        fence = FENCE.match(line)
        if not fence:
            if line.startswith("#"):
                section, seen = line.lstrip("#").strip(), []
            seen.append(line)
            if line.strip():
                after_program = False
            i += 1
            continue
        j = i + 1
        while j < len(text) and not text[j].startswith("```"):
            j += 1
        prose = " ".join(paragraph_before(seen))
        block = Block(path.name, i + 1, fence.group(1), "\n".join(text[i + 1 : j]), section,
                      prose, after_program=after_program)  # fmt: skip
        classify(block)
        if block.kind == "output":
            blocks[-1].output = block
        blocks.append(block)
        after_program = block.kind in ("program", "excerpt")
        seen = []
        i = j + 1
    return blocks


def paragraph_before(para: list[str]) -> list[str]:
    """The last paragraph of the lines seen since the previous block."""
    out: list[str] = []
    for line in reversed(para):
        if not line.strip():
            if out:
                break
            continue
        out.insert(0, line.strip())
    return out


def classify(block: Block) -> None:
    lines = block.lines
    if block.lang == "matrol":
        if any(ln.strip() == "..." for ln in lines):
            block.kind = "excerpt"
            return
        block.kind = "program"
        first = NAME_COMMENT.match(lines[0].strip()) if lines else None
        prose = NAME_PROSE.search(block.prose)
        block.name = first.group(1) if first else prose.group(1) if prose else None
    elif lines and lines[0].startswith("$ "):
        block.kind = "transcript"
    elif block.lang == "sh":
        block.kind = "commands"
    elif block.after_program and block.lang == "":
        block.kind = "output"
    else:
        block.kind = "other"


def transcript(block: Block) -> list[tuple[str, list[str]]]:
    """(command, shown output lines) for each `$ ` line of a transcript block."""
    out: list[tuple[str, list[str]]] = []
    for line in block.lines:
        if line.startswith("$ "):
            out.append((line[2:].strip(), []))
        elif out:
            out[-1][1].append(line)
    return out


def commands(block: Block) -> list[str]:
    """The commands of a ```sh block (comments after `#` dropped)."""
    return [ln.split("#", 1)[0].strip() for ln in block.lines if ln.split("#", 1)[0].strip()]


# --- a program's own shown output -------------------------------------------------------


def split_comment(line: str) -> tuple[str, str | None]:
    """(code, comment) of a MatRoL line: `%` outside string literals starts the comment
    (on `!` lines too, as matrol reads them)."""
    quote = None
    for k, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch == '"':
            quote = ch
        elif ch == "'":
            # a transpose directly after a value, else a string (language.md, lexical rules)
            prev = line[k - 1] if k else " "
            if not (prev.isalnum() or prev in ")]_.'"):
                quote = ch
        elif ch == "%":
            return line[:k], line[k + 1 :].strip()
    return line, None


CALL_STATEMENT = re.compile(r"^\s*[A-Za-z_]\w*\s*\(.*\)\s*;?\s*$")


def printing(code: str) -> bool:
    """Whether a line's code prints: `print(` in it, or a call statement."""
    return "print(" in code or bool(CALL_STATEMENT.match(code) and "=" not in code.split("(")[0])


def shown_prints(program: str) -> list[tuple[int, str]]:
    """(line, text) of what the program's printing lines are shown to print."""
    out: list[tuple[int, str]] = []
    lines = program.split("\n")
    last_print = None  # a printing line with no comment of its own
    for n, line in enumerate(lines, 1):
        code, comment = split_comment(line)
        if code.strip():
            if printing(code) and comment:
                out.append((n, comment))
                last_print = None
            else:
                last_print = n if printing(code) else None
        elif comment and last_print is not None:
            out.append((last_print, comment))
            last_print = None
        else:
            last_print = None
    return out


def shown_codes(program: str) -> list[tuple[int, str]]:
    """(line, code) of the diagnostics a program's comments say it raises."""
    out = []
    for n, line in enumerate(program.split("\n"), 1):
        _, comment = split_comment(line)
        if comment:
            out.extend((n, code) for code in CODE.findall(comment))
    return out


# --- comparing --------------------------------------------------------------------------

NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
GUTTER = re.compile(r"^\s*\d*\s*\|\s*(?=\^)|^\s*\d*\s*\|\s?")
WALL = re.compile(r"\d+(?:\.\d+)?( s wall)")


def normalise(line: str) -> str:
    """A line with its machine-dependent values replaced (the wall time)."""
    return WALL.sub(r"<wall>\1", line.rstrip())


def tokens(line: str) -> tuple[str, list]:
    """(gutter, tokens): numbers as (value, decimals shown), other text char by char,
    whitespace dropped."""
    line = normalise(line)
    gutter = GUTTER.match(line)
    head = gutter.group(0) if gutter else ""
    rest = line[len(head) :]
    toks: list = []
    pos = 0
    for m in NUMBER.finditer(rest):
        text = rest[pos : m.start()]
        # a sign glued to a word is text ('t=-1' keeps its number's sign; 'W1' is W, 1)
        toks.extend(ch for ch in text if not ch.isspace())
        if m.start() and (rest[m.start() - 1].isalpha() or rest[m.start() - 1] == "_"):
            toks.extend(m.group(0))  # part of a word: 'E104', 'q2', 'x3' compare as text
        else:
            s = m.group(0)
            mant = re.split(r"[eE]", s)[0]
            decimals = len(mant.split(".")[1]) if "." in mant else 0
            toks.append((float(s), decimals, "e" in s.lower()))
        pos = m.end()
    toks.extend(ch for ch in rest[pos:] if not ch.isspace())
    return head, toks


def line_matches(shown: str, actual: str) -> bool:
    shead, stoks = tokens(shown)
    ahead, atoks = tokens(actual)
    if shead.rstrip() != ahead.rstrip() or ("^" in shown and shead != ahead):
        return False
    if len(stoks) != len(atoks):
        return False
    for s, a in zip(stoks, atoks, strict=True):
        if isinstance(s, tuple) != isinstance(a, tuple):
            return False
        if isinstance(s, tuple):
            value, decimals, exp = s
            if exp:
                if abs(a[0] - value) > 1e-9 + 0.5 * 10.0**-decimals * abs(value):
                    return False
            elif abs(a[0] - value) > 0.5 * 10.0**-decimals * (1 + 1e-9) + 1e-12:
                return False
        elif s != a:
            return False
    return True


def output_matches(shown: list[str], actual: list[str]) -> bool:
    """Whether the actual lines are the shown ones, `...` standing for any lines."""
    shown = trim(shown)
    actual = trim(actual)

    def match(i: int, j: int) -> bool:
        if i == len(shown):
            return j == len(actual)
        if shown[i].strip() == "...":
            return any(match(i + 1, k) for k in range(j, len(actual) + 1))
        return j < len(actual) and line_matches(shown[i], actual[j]) and match(i + 1, j + 1)

    return match(0, 0)


def contains_in_order(wanted: list[str], actual: list[str]) -> list[str]:
    """The wanted lines not found, in order, among the actual ones (each wanted line
    matching one actual line at the precision shown)."""
    missing, j = [], 0
    for w in wanted:
        k = j
        while k < len(actual) and not line_matches(w, actual[k]):
            k += 1
        if k == len(actual):
            missing.append(w)
        else:
            j = k + 1
    return missing


def contains_block(wanted: list[str], actual: list[str]) -> bool:
    """Whether the wanted lines occur as consecutive actual lines."""
    wanted = trim(wanted)
    for start in range(len(actual) - len(wanted) + 1):
        if all(line_matches(w, actual[start + k]) for k, w in enumerate(wanted)):
            return True
    return False


def trim(lines: list[str]) -> list[str]:
    lines = [ln.rstrip() for ln in lines]
    while lines and not lines[-1]:
        lines.pop()
    while lines and not lines[0]:
        lines.pop(0)
    return lines
