"""Every program and command shown in docs/tutorial.md, docs/language.md and docs/cli.md
is run, and what the page shows it printing is what it prints.

How a page is read (the conventions, in full, are in tests/docs/docblocks.py):

- ```matrol blocks are programs, named by a first line `% NAME.mrl` (or by "save this
  as `NAME.mrl`" / "with this `NAME.mrl`" just before them); a page's named programs
  are written into a temporary directory, beside a link to the repository's
  `programs/`, and its commands run there.
- blocks starting with `$ ` are commands, each followed by what it prints (stdout and
  stderr in one stream); ```sh blocks are commands shown without output, which must
  exit 0; `a && b` runs b after a succeeded.
- a program that no command on its page runs (a snippet) is linted and run as the page
  says it was (language.md: `matrol lint FILE`, then `matrol run FILE --backend
  kinematic --start bench --report r.json`): it must run clean unless its comments name the
  diagnostic it raises at that line (`% R001: ...`); what its print lines' comments
  show, and a plain block right after it, is what it prints.
- an excerpt (a program with a `...` line) must appear, line by line, in the file the
  paragraph before it names.
- the Diagnostics gallery of language.md (and cli.md's sample message): each message is
  reproduced from its program (the one-line program its source line shows, or the
  program the page's prose gives, PROGRAMS below) and must appear in what matrol prints.

Commands run in-process through `matrol.cli.main` (`matrol`, `python -m matrol` and
`.venv/bin/matrol` alike). `matrol repl` needs a terminal: a REPL transcript is played
through `matrol.repl.ReplSession`, the engine the prompt drives, with the options the
command gives (the prompt_toolkit loop itself is not run; the banner it prints is).

Compared at the precision shown: a number shown with k decimals matches to k decimals,
`...` on a line of its own stands for any lines. Ignored as machine-dependent: the wall
time (`0.08 s wall`). Everything that runs MuJoCo is marked slow.

Blocks that are not run are listed in NOT_RUN with the reason; any other block that is
neither a program, a command nor an output fails test_every_block_is_accounted_for.
"""

from __future__ import annotations

import contextlib
import glob
import io
import json
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from matrol.cli import build_parser, main, world_spec
from tests.docs import docblocks as db

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs"
PAGES = ("tutorial.md", "language.md", "cli.md")
BLOCKS = {page: db.read_blocks(DOCS / page) for page in PAGES}
ALL = [b for page in PAGES for b in BLOCKS[page]]

NOT_RUN = {  # (page, how the block's first line starts): why it is not run
    ("cli.md", "matrol run FILE [options]     run a program on the simulator (MuJoCo by default)"):
        "the synopsis of the subcommands (FILE, RUN.csv are placeholders)",
    ("language.md", "python -m matrol lint FILE"):
        "the two commands every snippet of the page is run with; test_snippet runs them",
    ("language.md", "IF condition THEN"):
        "the syntax of a block IF, with placeholders",
    ("cli.md", '{"schema": 1, "program": "prog.mrl", "status": "ok", "error": null,'):
        "a sketch of a report with elisions; test_report_sketch checks its fields on a real one",
}  # fmt: skip

# The programs of the Diagnostics gallery whose message does not show them whole (the
# page's prose gives them), by code; the others are the one line their message shows.
PROGRAMS = {
    "E101": "GOSUB grab\nSTOP\nLABEL grasp\nRETURN\n",
    "E102": "GOSUB a\nSTOP\nLABEL a\nRETURN\nLABEL a\nRETURN\n",
    "E103": "x = 1\nLABEL sub\nx = 2\nRETURN\n",
    "E105": "FOR i = 1 TO 3\nNEXT j\n",
    "W201": "GOSUB a\nSTOP\nLABEL a\nx = 1\nLABEL b\nRETURN\n",
    "W202": "x = 1\nSTOP\nx = 2\n",
    "R001": "v = [1 2 3]\nx = v(4)\n",
    "R001 esc.mrl": "x = 1\n! y = x / 0\n",
}
GALLERY_NOT_RUN = {  # (page, how the block's first line starts): why it is not run
    "R002": "made by a test backend that raises SafetyStop at t = 0.2 s (the page says so); "
            "tests/robots covers the real protective stop",
}  # fmt: skip


# --- running ----------------------------------------------------------------------------


@dataclass
class Ran:
    rc: int
    out: str  # stdout and stderr, in the order written
    stdout: str

    @property
    def lines(self) -> list[str]:
        return self.out.split("\n")


class _Tee(io.StringIO):
    def __init__(self, both: io.StringIO) -> None:
        super().__init__()
        self.both = both

    def write(self, s: str) -> int:
        self.both.write(s)
        return super().write(s)


def matrol_argv(command: str) -> list[str]:
    """The arguments after `matrol` of a shown command (globs expanded as a shell would)."""
    words = shlex.split(command)
    for prefix in (["python", "-m", "matrol"], [".venv/bin/matrol"], ["matrol"]):
        if words[: len(prefix)] == prefix:
            words = words[len(prefix) :]
            break
    else:
        raise AssertionError(f"not a matrol command: {command}")
    out = []
    for w in words:
        out.extend(sorted(glob.glob(w)) if "*" in w else [w])
    return out


def run_matrol(argv: list[str], stdin_lines: list[str] | None = None) -> Ran:
    both = io.StringIO()
    stdout, stderr = _Tee(both), _Tee(both)
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        if argv and argv[0] == "repl":
            rc = play_repl(argv, stdin_lines or [])
        else:
            try:
                rc = main(argv)
            except SystemExit as exc:  # argparse's usage errors
                rc = exc.code if isinstance(exc.code, int) else 2
    return Ran(rc, both.getvalue(), stdout.getvalue())


def play_repl(argv: list[str], inputs: list[str]) -> int:
    """`matrol repl ARGS` fed `inputs` (each a whole input, continuation lines joined
    with newlines): the prompt and each input echoed as a terminal shows them."""
    from matrol.repl import ReplSession

    args = build_parser().parse_args(argv)
    session = ReplSession(world_spec(args), realtime=False)
    try:
        print(f"matrol repl on the {session.backend.name} backend; :help for help")
        for text in inputs:
            first, *more = text.split("\n")
            print(f"matrol> {first}")
            for line in more:
                print(f"... {line}")
            if not session.handle(text):
                break
    finally:
        session.close()
    return 0


def is_slow(argv: list[str]) -> bool:
    """MuJoCo runs (run, repl or a plot of one without --backend kinematic)."""
    return argv[:1] in (["run"], ["repl"]) and "kinematic" not in argv


@pytest.fixture
def page_dir(tmp_path, monkeypatch):
    """A directory holding a page's named programs and a link to programs/."""

    def make(page: str) -> Path:
        for block in BLOCKS[page]:
            if block.kind == "program" and block.name:
                (tmp_path / block.name).write_text(block.text + "\n")
        (tmp_path / "programs").symlink_to(REPO / "programs")
        monkeypatch.chdir(tmp_path)
        return tmp_path

    return make


def explain(shown: list[str], actual: list[str]) -> str:
    return "shown:\n" + "\n".join(db.trim(shown)) + "\n\nprinted:\n" + "\n".join(db.trim(actual))


# --- which blocks -----------------------------------------------------------------------


def commanded(page: str) -> set[str]:
    """The programs a page's commands name."""
    names = set()
    for block in BLOCKS[page]:
        text = block.text if block.kind in ("transcript", "commands") else ""
        names.update(re.findall(r"[\w./-]+\.mrl", text))
    return names


def included(page: str) -> set[str]:
    names = set()
    for block in BLOCKS[page]:
        if block.kind == "program":
            names.update(re.findall(r'INCLUDE\s+["\']([\w.-]+)["\']', block.text))
    return names


def snippets() -> list[db.Block]:
    out = []
    for page in PAGES:
        skip = commanded(page) | included(page)
        out.extend(b for b in BLOCKS[page] if b.kind == "program" and b.name not in skip)
    return out


def marks(argvs: list[list[str]]) -> list:
    return [pytest.mark.slow] if any(is_slow(a) for a in argvs) else []


def transcript_params():
    for b in ALL:
        if b.kind == "transcript":
            argvs = [matrol_argv(part) for cmd, _ in db.transcript(b) for part in cmd.split("&&")]
            yield pytest.param(b, id=b.id, marks=marks(argvs))


def command_params():
    for b in ALL:
        if b.kind == "commands":
            for cmd in db.commands(b):
                argvs = [matrol_argv(part) for part in cmd.split("&&")]
                yield pytest.param(b, cmd, id=f"{b.id}:{cmd}", marks=marks(argvs))


# --- the tests --------------------------------------------------------------------------


def test_every_block_is_accounted_for():
    """Each block is run by a test below, or listed in NOT_RUN with its reason."""
    stray = []
    for b in ALL:
        if b.kind == "other" and not not_run(b) and not gallery(b):
            stray.append(f"{b.id}: {b.lines[0]}")
    assert not stray, "blocks neither run nor listed in NOT_RUN:\n" + "\n".join(stray)
    gone = [key for key in NOT_RUN if not any(not_run(b) == key for b in ALL)]
    assert not gone, f"NOT_RUN lists blocks the pages no longer have: {gone}"


def not_run(block: db.Block) -> tuple[str, str] | None:
    """The NOT_RUN entry of a block, if any."""
    for page, start in NOT_RUN:
        if block.page == page and block.lines[0].startswith(start):
            return page, start
    return None


def test_a_program_a_page_runs_is_shown_on_it():
    for page in PAGES:
        shown = {b.name for b in BLOCKS[page] if b.name}
        missing = (
            {n for n in commanded(page) if not n.startswith(("programs/", "stdlib/"))}
            - shown
            - {"missing.mrl"}
        )
        assert not missing, f"{page} runs {sorted(missing)} without showing them"


@pytest.mark.parametrize("block", list(transcript_params()))
def test_transcript(block, page_dir):
    """Each `$ ` command prints what the page shows under it."""
    page_dir(block.page)
    for command, shown in db.transcript(block):
        argvs = [matrol_argv(part) for part in command.split("&&")]
        inputs, shown_out = repl_inputs(shown) if argvs[0][:1] == ["repl"] else (None, shown)
        actual: list[str] = []
        for argv in argvs:
            ran = run_matrol(argv, inputs)
            actual += ran.lines
            if ran.rc:
                break
        assert db.output_matches(shown_out, actual), f"$ {command}\n" + explain(shown_out, actual)


def repl_inputs(shown: list[str]) -> tuple[list[str], list[str]]:
    """The inputs typed at a REPL transcript's prompts, and the transcript itself."""
    inputs: list[str] = []
    for line in shown:
        if line.startswith("matrol> "):
            inputs.append(line[len("matrol> ") :])
        elif line.startswith("... ") and inputs:
            inputs[-1] += "\n" + line[4:]
    return inputs, shown


@pytest.mark.parametrize(("block", "command"), list(command_params()))
def test_command(block, command, page_dir):
    """A command shown without output runs and exits 0."""
    page_dir(block.page)
    for part in command.split("&&"):
        argv = matrol_argv(part)
        ran = run_matrol(argv)
        assert ran.rc == 0, f"$ {command}\n{ran.out}"


SNIPPET_START = {"language.md": ["--start", "bench"]}
"""Where a page's snippets start, as the page says they ran (language.md: its frames are
tool-down in front of the robot); elsewhere at home."""


@pytest.mark.parametrize("block", snippets(), ids=lambda b: b.id)
def test_snippet(block, tmp_path, monkeypatch):
    """A program no command runs: linted and run on the kinematic backend, clean unless
    its comments name the diagnostic it raises; it prints what its comments (and the
    output block after it) show."""
    monkeypatch.chdir(tmp_path)
    name = block.name or "snippet.mrl"
    (tmp_path / name).write_text(block.text + "\n")
    for other in BLOCKS[block.page]:  # the files it may INCLUDE
        if other.kind == "program" and other.name and other.name != name:
            (tmp_path / other.name).write_text(other.text + "\n")
    lint = run_matrol(["lint", name])
    start = SNIPPET_START.get(block.page, [])
    ran = run_matrol(["run", name, "--backend", "kinematic", *start, "--report", "r.json"])
    raised = set()
    for line in lint.lines + ran.lines:
        m = re.match(rf"{re.escape(name)}:(\d+):\d+: (?:error|warning)\[(\w+)\]", line)
        if m:
            raised.add((int(m.group(1)), m.group(2)))
    expected = set(db.shown_codes(block.text))
    assert raised == expected, (
        f"diagnostics {sorted(raised)}, the page shows {sorted(expected)}\n{ran.out}"
    )
    errors = {code for _, code in expected if code[0] in "ER"}
    assert (ran.rc != 0) == bool(errors), ran.out
    printed = ran.stdout.split("\n")
    wanted = [text for _, text in db.shown_prints(block.text)]
    missing = db.contains_in_order(wanted, printed)
    assert not missing, f"not printed (in this order): {missing}\n" + explain(wanted, printed)
    if block.output is not None:
        assert db.output_matches(block.output.lines, printed), explain(block.output.lines, printed)


@pytest.mark.parametrize("block", [b for b in ALL if b.kind == "excerpt"], ids=lambda b: b.id)
def test_excerpt(block):
    """An excerpt's lines (code, comments aside) are its file's, in order."""
    source = re.search(r"`((?:programs|stdlib)/[\w./-]+\.mrl)`", block.prose)
    assert source, f"{block.id}: the paragraph before an excerpt names its file"
    file_lines = [norm_code(ln) for ln in (REPO / source.group(1)).read_text().split("\n")]
    file_lines = [ln for ln in file_lines if ln]
    j = 0
    for line in block.lines:
        code = norm_code(line)
        if not code or line.strip() == "...":
            continue
        while j < len(file_lines) and file_lines[j] != code:
            j += 1
        assert j < len(file_lines), f"{code!r} is not in {source.group(1)} (in this order)"
        j += 1


def norm_code(line: str) -> str:
    return " ".join(db.split_comment(line)[0].split())


# --- diagnostics shown as messages ------------------------------------------------------

HEADER = re.compile(r"^(\S+?\.mrl):(\d+):(\d+): (error|warning)\[(\w+)\]")


def gallery(block: db.Block) -> list[list[str]]:
    """The messages of a block of diagnostics (entries split by blank lines), or []."""
    entries, current = [], []
    for line in block.lines + [""]:
        if line.strip():
            current.append(line)
        elif current:
            entries.append(current)
            current = []
    if not entries or not all(HEADER.match(e[0]) or "(E004)" in e[0] for e in entries):
        return []
    return entries


def gallery_params():
    for b in ALL:
        if b.kind == "other":
            for entry in gallery(b):
                m = HEADER.match(entry[0])
                code = m.group(5) if m else "E004"
                yield pytest.param(b, entry, id=f"{b.id}:{code}:{entry[0][:40]}",
                                   marks=gallery_marks(code))  # fmt: skip


def gallery_marks(code: str) -> list:
    if code in GALLERY_NOT_RUN:
        return [pytest.mark.skip(reason=GALLERY_NOT_RUN[code])]
    return []


@pytest.mark.parametrize(("block", "entry"), list(gallery_params()))
def test_diagnostic_message(block, entry, tmp_path, monkeypatch):
    """Each message is what matrol prints for its program: `matrol lint` for E and W
    codes, `matrol run --backend kinematic` for R codes."""
    monkeypatch.chdir(tmp_path)
    m = HEADER.match(entry[0])
    if m is None:  # E004: a file that cannot be read, `matrol lint missing.mrl`
        name = re.search(r"cannot read (\S+):", entry[0]).group(1)
        shown = [entry[0].split("(E004)")[0].rstrip()]
        ran = run_matrol(["lint", name])
        assert ran.rc == 2 and db.contains_block(shown, ran.lines), explain(shown, ran.lines)
        return
    path, line, code = m.group(1), int(m.group(2)), m.group(5)
    program = PROGRAMS.get(f"{code} {path}") or PROGRAMS.get(code)
    if program is None:
        source = next(ln for ln in entry if re.match(rf"^\s*{line} \| ", ln))
        program = "% (a line)\n" * (line - 1) + source.split(" | ", 1)[1] + "\n"
    (tmp_path / path).write_text(program)
    argv = ["run", path, "--backend", "kinematic"] if code[0] == "R" else ["lint", path]
    ran = run_matrol(argv)
    assert db.contains_block(entry, ran.lines), explain(entry, ran.lines)


# --- cli.md's report sketch ---------------------------------------------------------------


def test_report_sketch(tmp_path, monkeypatch):
    """The report cli.md sketches has the fields a real one has (each key it shows is a
    key of a real report, its GLOBALs `a` and `b` aside), and the field table below it
    names every top-level field."""
    sketch = next(b for b in BLOCKS["cli.md"] if b.text.startswith('{"schema": 1'))
    monkeypatch.chdir(tmp_path)
    (tmp_path / "prog.mrl").write_text("FRAME 1 = [0.5 0 0.8 0.707 0 -0.707 0]\nMOVE 1\n")
    ran = run_matrol(["run", "prog.mrl", "--backend", "kinematic", "--report", "r.json"])
    assert ran.rc == 0, ran.out
    report = json.loads((tmp_path / "r.json").read_text())

    def keys(value) -> set[str]:
        if isinstance(value, dict):
            return set(value) | {k for v in value.values() for k in keys(v)}
        return set()

    shown = set(re.findall(r'"(\w+)":', sketch.text)) - {"a", "b"}
    assert shown <= keys(report), sorted(shown - keys(report))
    table = (DOCS / "cli.md").read_text()
    for key in report:
        assert f"`{key}`" in table, f"report field {key} is not in cli.md's table"
