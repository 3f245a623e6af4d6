"""`matrol run A.mrl B.mrl`, `--robots N`, the report's robots, the logs per robot, W209 and
the REPL's :robot, through the composition root and the command line (kinematic arms)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from matrol.cli import main
from matrol.language.multi import lint_sources, lint_together
from matrol.language.parser import parse
from matrol.session import ProgramRefused, RunSpec, UsageError, build_run

LEFT = """GLOBAL ready, result
ready = 0
MOVE HERE + [0 0 0.02]
ready = 1
REPEAT
UNTIL numel(result) > 0
FRAME 1 = HERE
"""
RIGHT = """GLOBAL ready, result
REPEAT
UNTIL ready == 1
MOVE HERE + [0 0.02 0]
result = robot.index * 10
GRIP 0
"""


def write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_two_programs_report_one_entry_each_and_log_one_file_each(tmp_path):
    left, right = write(tmp_path, "left.mrl", LEFT), write(tmp_path, "right.mrl", RIGHT)
    log = tmp_path / "run.csv"
    spec = RunSpec(programs=[left, right], backend="kinematic", log=str(log), log_every=50,
                   report=str(tmp_path / "r.json"), max_time=10)  # fmt: skip
    assert spec.program == left and spec.program_paths() == [left, right]
    session = build_run(spec)
    assert session.execute() == "ok"
    report = json.loads((tmp_path / "r.json").read_text())
    robots = report["robots"]
    assert [(r["index"], Path(r["program"]).name, r["status"]) for r in robots] == [
        (1, "left.mrl", "ok"), (2, "right.mrl", "ok")]  # fmt: skip
    assert robots[0]["globals"]["result"] == robots[1]["globals"]["result"] == 20
    assert "1" in robots[0]["frames"] and robots[1]["final"]["gripper"] == 0.0
    assert report["final"] == robots[0]["final"] and report["frames"] == robots[0]["frames"]
    assert robots[1]["base"] == [0.75, 0, 0, 1, 0, 0, 0]
    assert not log.exists()
    for i, name in ((1, "left.mrl"), (2, "right.mrl")):
        lines = (tmp_path / f"run.{i}.csv").read_text().splitlines()
        assert f"program={name}" in lines[0] and f"robot_index={i}" in lines[0]
        assert len(lines) > 5
    # Robot 2 waited for robot 1's signal: its TCP y moved only after robot 1's z did.
    rows2 = (tmp_path / "run.2.csv").read_text().splitlines()[2:]
    first_line3 = next(r for r in rows2 if r.split(",")[2] == "4")
    assert float(first_line3.split(",")[0]) > 0.2


def test_plot_draws_a_figure_per_robot_and_leaves_no_temporary_log(tmp_path, capsys, monkeypatch):
    import tempfile

    temp = tmp_path / "tmp"
    temp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(temp))  # where the plot's own logs go
    left = write(tmp_path, "left.mrl", "MOVE HERE + [0 0 0.05]\n")
    right = write(tmp_path, "right.mrl", "MOVE HERE + [0 0.05 0]\n")
    fig = tmp_path / "fig.png"
    assert main(["run", left, right, "--backend", "kinematic", "--plot", str(fig)]) == 0
    err = capsys.readouterr().err
    for i in (1, 2):
        out = tmp_path / f"fig.{i}.png"
        assert out.read_bytes().startswith(b"\x89PNG") and f"wrote {out}" in err
    assert not fig.exists() and list(temp.iterdir()) == []


def test_one_failed_program_makes_the_run_an_error_and_the_others_stopped(tmp_path, capsys):
    left = write(tmp_path, "left.mrl", "SPEED 0.05\nMOVE HERE + [0 0 0.2]\n")
    bad = write(tmp_path, "bad.mrl", "DELAY 0.2\nerror('gave up')\n")
    report = tmp_path / "r.json"
    code = main(["run", left, bad, "--backend", "kinematic", "--report", str(report)])
    assert code == 1
    err = capsys.readouterr().err
    assert "bad.mrl:2:1: error[R001]: gave up" in err
    assert "robot 1 " in err and ": stopped" in err and "robot 2 " in err
    data = json.loads(report.read_text())
    assert data["status"] == "error" and data["error"]["path"] == bad
    assert [r["status"] for r in data["robots"]] == ["stopped", "error"]
    assert data["robots"][0]["error"] is None and data["robots"][1]["error"]["code"] == "R001"


def test_robots_n_runs_copies_that_tell_themselves_apart(tmp_path, capsys):
    prog = write(tmp_path, "copy.mrl", "GLOBAL count\nMOVE HERE + [0 0 0.01 * robot.index]\n")
    report = tmp_path / "r.json"
    args = ["run", prog, "--robots", "3", "--backend", "kinematic", "--report", str(report),
            "--set", "count=7", "--trace"]  # fmt: skip
    assert main(args) == 0
    err = capsys.readouterr().err
    assert all(f"[{i}] " in err for i in (1, 2, 3))
    robots = json.loads(report.read_text())["robots"]
    assert [r["index"] for r in robots] == [1, 2, 3]
    assert [r["globals"]["count"] for r in robots] == [7, 7, 7]
    z = [r["final"]["tcp"][2] for r in robots]
    np.testing.assert_allclose(np.diff(z), [0.01, 0.01], atol=5e-4)


def test_a_stall_from_the_command_line_names_both_lines(tmp_path, capsys):
    a = write(tmp_path, "a.mrl", "GLOBAL x, y\nREPEAT\nUNTIL x == 1\n")
    b = write(tmp_path, "b.mrl", "GLOBAL x, y\nz = 0\nREPEAT\nUNTIL y == 1\n")
    assert main(["run", a, b, "--backend", "kinematic", "--stall-timeout", "0.2"]) == 1
    err = capsys.readouterr().err
    assert "a.mrl:3:7: error[R007]" in err and "b.mrl:4:7: error[R007]" in err
    assert f"robot 1 {a}:3" in err and f"robot 2 {b}:4" in err


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (dict(programs=["a.mrl", "b.mrl"], robots=3), "--robots 3 with 2 programs"),
        (dict(program="a.mrl", robots=0), "--robots must be a whole number of robots from 1"),
        (dict(program="a.mrl", robots=2, stall_timeout=0), "--stall-timeout must be a time"),
        (dict(program="c.mrl", programs=["a.mrl", "b.mrl"]), "is not the first of programs"),
        (dict(programs=["a.mrl", "b.mrl"], backend="udp://127.0.0.1:9"), "drives one robot"),
        (
            dict(programs=["a.mrl", "b.mrl"], scene="word"),
            "scene 'word' holds one: use --scene pair",
        ),
    ],
)
def test_bad_cells_are_usage_errors(tmp_path, monkeypatch, spec, message):
    monkeypatch.chdir(tmp_path)
    for name in ("a.mrl", "b.mrl", "c.mrl"):
        write(tmp_path, name, "x = 1\n")
    with pytest.raises(UsageError, match=message):
        build_run(RunSpec(**spec)).close()


def test_a_set_name_needs_a_global_of_some_program(tmp_path):
    a, b = write(tmp_path, "a.mrl", "x = 1\n"), write(tmp_path, "b.mrl", "GLOBAL k\n")
    build_run(RunSpec(programs=[a, b], backend="kinematic", set={"k": "2"})).close()
    with pytest.raises(UsageError, match="declares no GLOBAL q .their GLOBALs: k"):
        build_run(RunSpec(programs=[a, b], backend="kinematic", set={"q": "2"}))


def test_a_lint_error_in_any_program_refuses_the_run(tmp_path):
    a, b = write(tmp_path, "a.mrl", "x = 1\n"), write(tmp_path, "b.mrl", "GOSUB nowhere\n")
    with pytest.raises(ProgramRefused) as refused:
        build_run(RunSpec(programs=[a, b], backend="kinematic"))
    assert refused.value.diagnostics[0].span.path == b


def test_an_embedded_spec_carries_every_program(tmp_path, monkeypatch):
    left, right = write(tmp_path, "left.mrl", LEFT), write(tmp_path, "right.mrl", RIGHT)
    spec = RunSpec(programs=[left, right], backend="kinematic").embedded()
    assert spec.includes[right] == RIGHT
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "left.mrl").unlink()
    (tmp_path / "right.mrl").unlink()
    monkeypatch.chdir(elsewhere)
    session = build_run(RunSpec.from_json(json.loads(json.dumps(spec.to_json()))))
    assert session.execute() == "ok"


def test_a_single_program_report_has_one_robot_entry(tmp_path):
    prog = write(tmp_path, "one.mrl", "GLOBAL g\ng = 3\nFRAME 1 = HERE\n")
    session = build_run(RunSpec(program=prog, backend="kinematic"))
    session.execute()
    data = session.report.to_json()
    (robot,) = data["robots"]
    assert robot["status"] == data["status"] == "ok" and robot["index"] == 1
    assert robot["final"] == data["final"] and robot["globals"] == data["globals"] == {"g": 3}


def test_w209_a_wait_on_a_global_no_program_writes():
    waiter = parse("GLOBAL go, n\nREPEAT\nUNTIL go == 1\nIF n > 2 THEN\n  x = 1\nENDIF\n", "w.mrl")
    setter = parse("GLOBAL n\nn = 3\n! other = 1\n", "s.mrl")
    found = lint_together([waiter, setter])
    assert [(d.code, d.span.line, d.span.col) for d in found] == [("W209", 3, 7)]
    assert "GLOBAL go, which none of the 2 programs writes" in found[0].message
    # Written in an escape, or by a FOR, counts; a local of the same name does not wait.
    escape = parse("GLOBAL go\n! [go, y] = (1, 2)\n", "e.mrl")
    assert [d.span.line for d in lint_together([waiter, escape])] == [4]  # n: nobody
    local = parse("REPEAT\nUNTIL go == 1\n", "l.mrl")
    assert lint_together([local, setter]) == []
    assert lint_sources({"w.mrl": "GLOBAL go\nREPEAT\nUNTIL go\n", "bad.mrl": "REPEAT\n"}) == []


def test_lint_of_several_files_warns_w209(tmp_path, capsys):
    a = write(tmp_path, "a.mrl", "GLOBAL ready\nREPEAT\nUNTIL ready == 1\n")
    b = write(tmp_path, "b.mrl", "GLOBAL ready\nx = 1\n")
    assert main(["lint", a, b, "--no-reach", "--format", "json"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert [(d["code"], d["path"], d["line"]) for d in found if d["code"] == "W209"] == [
        ("W209", a, 3)]  # fmt: skip
    assert main(["lint", a, "--no-reach", "--format", "json"]) == 0
    assert not any(d["code"] == "W209" for d in json.loads(capsys.readouterr().out))


def test_the_repl_drives_the_robot_it_is_told_to():
    from matrol.repl import ReplSession

    out: list[str] = []
    repl = ReplSession(RunSpec(backend="kinematic", robots=2), realtime=False, out=out.append)
    try:
        z0 = [r.arm.here()[2] for r in repl.run.robots]
        repl.handle("GLOBAL g\ng = 5\nMOVE HERE + [0 0 0.03]")
        assert repl.handle(":robot 2")
        repl.handle("GLOBAL g\nk = g + robot.index")
        repl.handle(":robot 9")
        z = [r.arm.here()[2] for r in repl.run.robots]
        assert z[0] - z0[0] == pytest.approx(0.03, abs=3e-4) and z[1] == pytest.approx(z0[1])
        assert repl.namespace["k"] == 7 and "k" not in repl.run.robots[0].namespace
        assert out[-2:] == ["statements drive robot 2 of 2",
                            ":robot takes a robot number from 1 to 2, got '9'"]  # fmt: skip
        assert "robot 2 of 2" in repl.state()
    finally:
        repl.close()


def test_progress_lines_and_the_live_panel_show_every_robots_line(tmp_path, capsys):
    slow = write(tmp_path, "slow.mrl", "SPEED 0.05\nMOVE HERE + [0 0 0.1]\n")
    wait = write(tmp_path, "wait.mrl", "DELAY 1.2\n")
    assert main(["run", slow, wait, "--backend", "kinematic", "--max-time", "1.5"]) == 1
    err = capsys.readouterr().err  # not a terminal: one line per robot each second
    assert f"t=  1.000s [1] {slow}:2  MOVE HERE + [0 0 0.1]" in err
    assert f"t=  1.000s [2] {wait}  (ended)" in err or f"[2] {wait}:1  DELAY 1.2" in err

    import io

    from rich.console import Console

    from matrol.live import LiveView

    session = build_run(RunSpec(programs=[slow, wait], backend="kinematic", max_time=0.3))
    view = LiveView(session.run, io.StringIO())
    session.execute()
    console = Console(file=io.StringIO(), width=120)
    console.print(view._render(session.run.scheduler.states[0]))
    text = console.file.getvalue()
    assert f"robot 1  {slow}:2  MOVE HERE + [0 0 0.1]" in text
    assert f"robot 2  {wait}:1  DELAY 1.2" in text


@pytest.mark.parametrize(
    ("argv", "robots"),
    [(["repl"], 1), (["repl", "--scene", "pair"], 2), (["repl", "--robots", "3"], 3)],
)
def test_the_repl_cell_has_two_robots_in_scene_pair(argv, robots):
    from matrol.cli import build_parser
    from matrol.cli.repl import repl_spec

    assert repl_spec(build_parser().parse_args(argv)).robots == robots
