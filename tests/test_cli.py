"""The `matrol` command line as a user meets it: run, lint, --version, exit codes.

Exit codes: 0 ok, 1 a program error (syntax, lint, runtime; the diagnostic on stderr as
`path:line:col: error[CODE]: message` with the source line and a caret, never a
Python traceback), 2 bad usage (unknown option, missing file, --rate 0). A few cases
run `python -m matrol` in a subprocess, end to end; the rest call matrol.cli.main.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from matrol import __version__
from matrol.cli import main

REPO = Path(__file__).resolve().parents[1]
F1 = "[0.5 0 0.8 0.7071 0 -0.7071 0]"
DIAGNOSTIC_FIELDS = {"path", "line", "col", "end_line", "end_col", "severity", "code", "message"}


def matrol(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """`python -m matrol ARGS` with this checkout importable, as a user would run it."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(REPO), env.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, "-m", "matrol", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ---- matrol run, end to end ------------------------------------------------------------------


def test_run_end_to_end_with_report_log_set_rate_and_max_time(tmp_path):
    """`matrol run FILE --backend kinematic --report r.json --log l.csv --set a=3
    --rate 500 --max-time 5` exits 0; the report has the run's rate, the --set GLOBAL
    and what the program computed from it; the log has one row a tick at 2 ms."""
    write(tmp_path, "prog.mrl", f"GLOBAL a, b\nFRAME 1 = {F1}\nMOVE 1\nb = a * 2\nGRIP 0\n")
    proc = matrol(
        "run", "prog.mrl", "--backend", "kinematic", "--report", "r.json", "--log", "l.csv",
        "--set", "a=3", "--rate", "500", "--max-time", "5", cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "prog.mrl: ok after" in proc.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "ok" and report["error"] is None
    assert report["control_rate_hz"] == pytest.approx(500)
    assert report["backend"] == "kinematic"
    assert report["globals"] == {"a": 3, "b": 6}
    assert report["final"]["gripper"] == 0
    assert report["final"]["tcp"][:3] == pytest.approx([0.5, 0.0, 0.8], abs=5e-4)
    assert report["frames"]["1"] == pytest.approx([0.5, 0, 0.8, 0.70710678, 0, -0.70710678, 0])
    assert report["sim_time_s"] < 5
    with (tmp_path / "l.csv").open(newline="") as f:
        about = f.readline()
        rows = list(csv.reader(f))
    assert about.split() == ["#", "matrol", "log:", "robot=pa10", "backend=kinematic",
                             "rate_hz=500", "program=prog.mrl"]  # fmt: skip
    assert rows[0][:4] == ["t", "file", "line", "q1"] and rows[0][-1] == "servo_ori_err"
    assert {r[1] for r in rows[1:]} == {"prog.mrl"}
    assert len(rows) - 1 == report["ticks"]
    assert float(rows[2][0]) - float(rows[1][0]) == pytest.approx(0.002)


def test_run_syntax_error_exits_1_with_caret_and_no_traceback(tmp_path):
    """A syntax error: exit 1, `path:2:6: error[E001]` with the line and a caret."""
    write(tmp_path, "bad.mrl", "a = 1\nMOVE )\n")
    proc = matrol("run", "bad.mrl", "--backend", "kinematic", cwd=tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.splitlines()
    assert lines[0] == "bad.mrl:2:6: error[E001]: unexpected ')'"
    assert "2 | MOVE )" in lines
    caret = next(line for line in lines if line.strip().startswith("|") and "^" in line)
    assert caret.index("^") == lines[lines.index("2 | MOVE )")].index(")")
    assert "Traceback" not in proc.stderr


def test_run_runtime_error_exits_1_with_caret_no_traceback_and_a_report(tmp_path):
    """A runtime error: exit 1, the diagnostic with the source line and a caret on
    stderr, no traceback; the report (written anyway) says status "error"."""
    write(tmp_path, "oops.mrl", "a = 1\n  b = x + 1\n")
    proc = matrol("run", "oops.mrl", "--backend", "kinematic", "--report", "r.json", cwd=tmp_path)
    assert proc.returncode == 1
    assert "oops.mrl:2:3: error[R001]: undefined variable 'x'" in proc.stderr
    assert "2 |   b = x + 1" in proc.stderr
    assert "  |   ^^^^^^^^^" in proc.stderr
    assert "Traceback" not in proc.stderr
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["status"] == "error"
    assert report["error"]["line"] == 2 and report["error"]["col"] == 3


def test_run_exit_in_an_escape_exits_1_with_a_report(tmp_path):
    """`! exit()` in a program is a runtime error of the program, not matrol's exit."""
    write(tmp_path, "bye.mrl", "a = 1\n! exit()\n")
    proc = matrol("run", "bye.mrl", "--backend", "kinematic", "--report", "r.json", cwd=tmp_path)
    assert proc.returncode == 1
    assert "bye.mrl:2:3: error[R001]: in `!` escape: exit() would end matrol" in proc.stderr
    assert json.loads((tmp_path / "r.json").read_text())["status"] == "error"


def test_version(tmp_path):
    """`matrol --version` prints the package version and exits 0."""
    proc = matrol("--version", cwd=tmp_path)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"matrol {__version__}"


def test_bad_usage_exits_2_in_a_subprocess(tmp_path):
    """An unknown option is a usage error: exit 2, argparse's message, no traceback."""
    write(tmp_path, "p.mrl", "a = 1\n")
    proc = matrol("run", "p.mrl", "--no-such-option", cwd=tmp_path)
    assert proc.returncode == 2
    assert "unrecognized arguments: --no-such-option" in proc.stderr
    assert "Traceback" not in proc.stderr


# ---- matrol run, in process -------------------------------------------------------------------


def test_run_ok_exits_0(tmp_path, capsys):
    """A program that ends normally: exit 0, and --quiet prints nothing."""
    path = write(tmp_path, "p.mrl", "a = 1\nDELAY 0.01\n")
    assert main(["run", str(path), "--backend", "kinematic", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""


def test_run_diagnostics_go_to_the_current_stderr(tmp_path, capsys):
    """Diagnostics are written to sys.stderr as it is when they are printed (a default
    argument used to bind the stderr of import time, so a redirected stderr, here
    pytest's capture, never saw them)."""
    path = write(tmp_path, "bad.mrl", "a = 1\nMOVE )\n")
    assert main(["run", str(path), "--backend", "kinematic"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:2:6: error[E001]: unexpected ')'" in err
    assert "2 | MOVE )" in err


def test_run_time_limit_exits_1_with_r003(tmp_path, capsys):
    """--max-time: a program that never ends stops with R003 at its line, exit 1."""
    path = write(tmp_path, "loop.mrl", "LABEL x\nGOTO x\n")
    assert main(["run", str(path), "--backend", "kinematic", "--max-time", "0.05"]) == 1
    err = capsys.readouterr().err
    assert f"{path}:2:1: error[R003]: time limit of 0.05 s (simulated) reached" in err


def test_run_refuses_a_program_with_lint_errors(tmp_path, capsys):
    """Lint runs first: an error it finds (E104, a frame never defined) stops the run
    before the robot moves, exit 1."""
    path = write(tmp_path, "frame.mrl", "MOVE 3\n")
    report = tmp_path / "r.json"
    assert main(["run", str(path), "--backend", "kinematic", "--report", str(report)]) == 1
    assert "error[E104]" in capsys.readouterr().err
    data = json.loads(report.read_text())  # the report of a refusal: nothing ran
    assert data["status"] == "error" and data["error"]["kind"] == "lint"
    assert data["error"]["code"] == "E104" and data["error"]["line"] == 1
    assert [d["code"] for d in data["diagnostics"]] == ["E104"]
    assert data["ticks"] == 0 and data["final"] is None


def test_set_reads_matrol_constants_and_text(tmp_path):
    """--set NAME=VALUE: VALUE as a MatRoL constant ([1 2 3], 0.5) or else as text."""
    path = write(tmp_path, "p.mrl", "GLOBAL v, w, s\nn = numel(v)\n")
    report = tmp_path / "r.json"
    args = ["run", str(path), "--backend", "kinematic", "--quiet", "--report", str(report)]
    args += ["--set", "v=[1 2 3]", "--set", "w=0.5", "--set", "s=MATROL"]
    assert main(args) == 0
    assert json.loads(report.read_text())["globals"] == {"v": [1, 2, 3], "w": 0.5, "s": "MATROL"}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "missing.mrl", "--backend", "kinematic"], "cannot read"),
        (["run", "{p}", "--backend", "kinematic", "--rate", "0"], "--rate must be a control rate"),
        (["run", "{p}", "--backend", "kinematic", "--log-every", "0"], "--log-every"),
        (["run", "{p}", "--set", "novalue"], "--set needs NAME=VALUE"),
        (["lint", "missing.mrl"], "cannot read"),
    ],
    ids=["missing-file", "rate-0", "log-every-0", "set-without-value", "lint-missing-file"],
)
def test_usage_errors_exit_2_with_one_line(tmp_path, capsys, monkeypatch, args, message):
    """Bad usage exits 2 with a one-line `matrol COMMAND: error: ...` on stderr."""
    monkeypatch.chdir(tmp_path)
    write(tmp_path, "p.mrl", "a = 1\n")
    assert main([a.format(p="p.mrl") for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"matrol {args[0]}: error:") and message in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "args",
    [["run", "p.mrl", "--bogus"], ["run"], ["frobnicate"], ["run", "p.mrl", "--rate", "fast"]],
)
def test_argparse_usage_errors_exit_2(tmp_path, capsys, monkeypatch, args):
    """Unknown options, a missing FILE, an unknown command, a malformed number: 2."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    assert "usage:" in capsys.readouterr().err


def test_no_command_prints_help_and_exits_2(capsys):
    """Bare `matrol` shows the help (its subcommands) and exits 2."""
    assert main([]) == 2
    out = capsys.readouterr().out
    assert "run" in out and "lint" in out


# ---- matrol lint -------------------------------------------------------------------------------


def test_lint_clean_file_exits_0(tmp_path, capsys):
    path = write(tmp_path, "ok.mrl", f"FRAME 1 = {F1}\nMOVE 1\n")
    assert main(["lint", str(path)]) == 0
    assert "error[" not in capsys.readouterr().out


def test_lint_errors_exit_1_and_warnings_alone_exit_0(tmp_path, capsys):
    """An error (E104) makes lint exit 1; a file with only a warning (W204) exits 0;
    text diagnostics go to stdout as path:line:col: severity[CODE]."""
    bad = write(tmp_path, "bad.mrl", "MOVE 3\n")
    warn = write(tmp_path, "warn.mrl", "GLOBAL unused\na = 1\n")
    assert main(["lint", str(bad)]) == 1
    assert f"{bad}:1:6: error[E104]" in capsys.readouterr().out
    assert main(["lint", str(warn)]) == 0
    assert f"{warn}:1:8: warning[W204]" in capsys.readouterr().out
    assert main(["lint", str(warn), str(bad)]) == 1  # any error among the files


def test_lint_shows_an_included_files_error_on_its_own_line_once(tmp_path, capsys):
    """A library's error is shown with the library's source line under the caret (not
    the includer's line of the same number), and once when two files include it."""
    lib = write(tmp_path, "lib.mrl", "LABEL up\nDEPART [0 0 0.05]\nx = (\nRETURN\n")
    a = write(tmp_path, "a.mrl", 'INCLUDE "lib.mrl"\nGOSUB up\nMOVE 3\n')
    b = write(tmp_path, "b.mrl", 'INCLUDE "lib.mrl"\nGOSUB up\n')
    assert main(["lint", str(a), str(b)]) == 1
    out = capsys.readouterr().out
    assert out.count(f"{lib}:3:6: error[E001]") == 1
    assert "3 | x = (" in out and "MOVE 3" not in out  # lib's line 3, not a.mrl's


def test_lint_json_format_fields(tmp_path):
    """`matrol lint --format json`: a JSON list of diagnostics with exactly the fields
    path, line, col, end_line, end_col, severity, code, message, for all the files."""
    write(tmp_path, "a.mrl", "GLOBAL unused\nMOVE 3\n")
    write(tmp_path, "b.mrl", "a = 1\nMOVE )\n")
    proc = matrol("lint", "--format", "json", "a.mrl", "b.mrl", cwd=tmp_path)
    assert proc.returncode == 1
    diagnostics = json.loads(proc.stdout)
    assert diagnostics and all(set(d) == DIAGNOSTIC_FIELDS for d in diagnostics)
    by_code = {d["code"]: d for d in diagnostics}
    assert by_code["W204"]["severity"] == "warning" and by_code["W204"]["path"] == "a.mrl"
    e104 = by_code["E104"]
    assert (e104["severity"], e104["line"], e104["col"]) == ("error", 2, 6)
    assert e104["end_line"] == 2 and e104["end_col"] > e104["col"]
    e001 = by_code["E001"]
    assert (e001["path"], e001["line"], e001["col"]) == ("b.mrl", 2, 6)
    assert e001["message"] == "unexpected ')'"


# ---- the scene a program states for itself ---------------------------------------------------


def test_a_program_states_its_scene_and_the_command_line_wins():
    from matrol.language.parser import parse
    from matrol.session import RunSpec
    from matrol.session.build import backend_options

    def options(backend="mujoco", **given):
        return backend_options(RunSpec(program="p.mrl", backend=backend, **given), program)

    program = parse("% the word game\n% matrol run: --scene word --cubes ROBOTX\nx = 1\n", "p.mrl")
    assert options()["scene"] == "word"
    assert options()["cubes"] == "ROBOTX"
    assert options(cubes="AB")["cubes"] == "AB"
    given = options(scene="default")
    assert given["scene"] == "default" and "cubes" not in given  # the stated cubes were for word
    assert options("kinematic") == {}  # a default for the simulator
    program = parse("x = 1\n% matrol run: --scene word\n", "p.mrl")  # not a leading comment
    assert "scene" not in options()


def test_a_stated_start_holds_on_both_backends_unless_another_scene_is_asked_for():
    from matrol.language.parser import parse
    from matrol.session import RunSpec
    from matrol.session.build import backend_options

    def options(backend="mujoco", **given):
        return backend_options(RunSpec(program="p.mrl", backend=backend, **given), program)

    program = parse("% matrol run: --start bench\nFRAME cube_A = [0.5 0 0.325 1 0 0 0]\n", "p.mrl")
    assert options()["start"] == "bench" and options("kinematic") == {"start": "bench"}
    assert options(scene="placed")["start"] == "bench"  # no scene stated: any cell
    assert options(start="home")["start"] == "home"  # the command line wins
    program = parse("% matrol run: --scene word --start observation\nx = 1\n", "p.mrl")
    assert options()["start"] == "observation" and options(scene="word")["start"] == "observation"
    assert "start" not in options(scene="default")  # it went with scene word
    assert options("kinematic") == {"start": "observation"}


def test_a_stated_option_that_is_not_a_scene_option_is_a_usage_error(tmp_path, capsys):
    path = write(tmp_path, "p.mrl", "% matrol run: --scene word --max-force 5\nx = 1\n")
    assert main(["run", str(path), "--sim"]) == 2
    err = capsys.readouterr().err
    assert (
        f"{path}:1: a program may state --scene, --cubes and --start only, not '--max-force'" in err
    )


@pytest.mark.parametrize(
    ("args", "usage"),
    [(["run", "p.mrl", "--bogus"], "usage: matrol run"), (["lint", "--bogus", "p.mrl"],
      "usage: matrol lint"), (["--bogus"], "usage: matrol [-h]")],
)  # fmt: skip
def test_an_unknown_option_prints_its_subcommands_usage(capsys, args, usage):
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(usage) and "error: unrecognized arguments: --bogus" in err


def test_output_cut_short_by_the_reader_ends_quietly_with_141(tmp_path):
    """`matrol lint ... | head -1`: the pipe closes under lint's output; no internal error.
    The output (a diagnostic a line, 2000 lines) is far beyond what a pipe buffers."""
    program = write(tmp_path, "many.mrl", "SPEED 2\n" * 2000)
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    lint = subprocess.Popen([sys.executable, "-m", "matrol", "lint", str(program)], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    first = lint.stdout.readline()
    lint.stdout.close()  # what head does after its line
    err = lint.stderr.read().decode()
    assert lint.wait(60) == 141, err
    assert b"E106" in first and err == ""
