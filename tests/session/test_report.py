"""The report is written in every outcome, and INCLUDEd files are named at run time.

Outcomes: ok, runtime error, time limit, interrupt, internal error (a bug of ours, here a
hook that raises), lint refusal. Each through `matrol run --report`, so that what a user
gets is what is tested, and none prints a Python traceback.
"""

from __future__ import annotations

import json

import pytest

from matrol.cli import main
from matrol.session import RunSpec, build_run
from tests.runs import session

FRAME = "FRAME 1 = [0.5 0 0.8 0.7071 0 -0.7071 0]\n"


def _run(tmp_path, capsys, source: str, *args: str) -> tuple[int, dict, str]:
    path = tmp_path / "p.mrl"
    path.write_text(source)
    report = tmp_path / "r.json"
    code = main(["run", str(path), "--backend", "kinematic", "--report", str(report), *args])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, json.loads(report.read_text()), err


def test_ok(tmp_path, capsys):
    code, report, _ = _run(tmp_path, capsys, FRAME + "MOVE 1\n")
    assert code == 0 and report["schema"] == 1
    assert report["status"] == "ok" and report["error"] is None
    assert report["spec"]["backend"] == "kinematic" and report["spec"]["program"].endswith("p.mrl")


def test_runtime_error(tmp_path, capsys):
    code, report, err = _run(tmp_path, capsys, "a = 1\nb = nothing\n")
    assert code == 1 and report["status"] == "error"
    assert report["error"]["kind"] == "runtime" and report["error"]["line"] == 2
    assert "p.mrl:2:1: error[R001]: undefined variable 'nothing'" in err


def test_time_limit(tmp_path, capsys):
    code, report, _ = _run(tmp_path, capsys, "LABEL x\nGOTO x\n", "--max-time", "0.1")
    assert code == 1 and report["error"]["kind"] == "limit" and report["error"]["code"] == "R003"


def test_lint_refusal_carries_every_diagnostic_as_lint_json_does(tmp_path, capsys):
    source = "GLOBAL unused\nMOVE 3\nGOSUB nowhere\n"
    code, report, err = _run(tmp_path, capsys, source)
    assert code == 1
    assert report["status"] == "error" and report["ticks"] == 0 and report["final"] is None
    assert report["error"]["kind"] == "lint" and report["error"]["code"] == "E104"
    assert main(["lint", str(tmp_path / "p.mrl"), "--format", "json"]) == 1
    linted = json.loads(capsys.readouterr().out)
    assert report["diagnostics"] == linted
    assert {d["code"] for d in linted} >= {"W204", "E104", "E101"}


def test_a_syntax_error_is_a_lint_refusal_with_its_report(tmp_path, capsys):
    code, report, err = _run(tmp_path, capsys, "MOVE )\n")
    assert code == 1 and report["error"]["kind"] == "lint" and report["error"]["code"] == "E001"
    assert "p.mrl:1:6: error[E001]" in err


def test_interrupt(tmp_path):
    """Ctrl-C (a KeyboardInterrupt in the loop): braked, reported, status interrupted."""
    run = session(FRAME + "SPEED 0.05\nMOVE 1\n", report=str(tmp_path / "r.json"))

    pressed = []

    def interrupt(state):  # Ctrl-C, pressed once
        if state.t > 0.5 and not pressed:
            pressed.append(state.t)
            raise KeyboardInterrupt

    run.scheduler.add_hook(interrupt)
    assert run.execute() == "interrupted"
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["status"] == "interrupted" and data["sim_time_s"] > 0.5


def test_internal_error_brakes_and_reports_kind_internal(tmp_path):
    """A bug of ours (here a hook that raises) is no traceback: the arm brakes, the
    report says "internal" at the statement running, and the run's error keeps it."""
    run = session(FRAME + "SPEED 0.5\nMOVE 1\n", report=str(tmp_path / "r.json"))

    def broken(state):
        if state.t > 0.3:
            raise RuntimeError("a bug")

    run.scheduler.add_hook(broken)
    assert run.execute() == "error"
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["error"]["kind"] == "internal" and data["error"]["code"] == "R004"
    assert data["error"]["line"] == 3 and "RuntimeError: a bug" in data["error"]["message"]
    assert isinstance(run.run.internal_error, RuntimeError)
    assert max(abs(v) for v in run.backend.qd) < 1e-2  # braked to rest


def test_internal_error_through_the_cli_is_one_message_and_exit_1(tmp_path, capsys, monkeypatch):
    import matrol.session.log as log

    def broken(self, state):
        raise ZeroDivisionError("oops")

    monkeypatch.setattr(log.CsvLog, "__call__", broken)
    code, report, err = _run(tmp_path, capsys, "DELAY 0.1\n", "--log", str(tmp_path / "l.csv"))
    assert code == 1 and report["error"]["kind"] == "internal"
    assert "error[R004]: internal error: ZeroDivisionError: oops" in err
    assert "a bug in matrol" in err


# ---- INCLUDEd files at run time -------------------------------------------------------------

LIBRARY_USER = 'INCLUDE "cubes.mrl"\nFRAME look = HERE\nDELAY 0.05\nGOSUB look\n'
LOOK_LINE = 28  # stdlib/cubes.mrl: `! seen = atk_scan()` in LABEL look


def test_a_library_error_names_its_own_file_line_and_text(tmp_path, capsys):
    """Seen as a user would: the runtime error, the report and --trace name
    stdlib/cubes.mrl at the line inside the library, with the library's own text, never
    the main file's name or an absolute path into an installation."""
    code, report, err = _run(tmp_path, capsys, LIBRARY_USER, "--trace")
    assert code == 1
    assert report["error"]["path"] == "stdlib/cubes.mrl"
    assert report["error"]["line"] == LOOK_LINE
    assert f"stdlib/cubes.mrl:{LOOK_LINE}:3: error[R001]: in `!` escape: VisionError" in err
    assert f"{LOOK_LINE} | ! seen = atk_scan()" in err
    assert "stdlib/cubes.mrl:27  DELAY 0.2" in err  # the trace line
    assert "site-packages" not in err and str(tmp_path) + "/stdlib" not in err


def test_a_library_line_is_in_the_log_under_its_file(tmp_path, capsys):
    log = tmp_path / "l.csv"
    _run(tmp_path, capsys, LIBRARY_USER, "--log", str(log))
    rows = [r.split(",")[:3] for r in log.read_text().splitlines()[2:]]
    assert ["stdlib/cubes.mrl", "27"] in [r[1:] for r in rows]
    assert {r[1] for r in rows} == {str(tmp_path / "p.mrl"), "stdlib/cubes.mrl"}


@pytest.mark.slow
def test_the_record_caption_names_the_library_line(tmp_path):
    """--record's caption: `stdlib/cubes.mrl:27: DELAY 0.2` while the library runs."""
    spec = RunSpec(program=str(tmp_path / "p.mrl"), source=LIBRARY_USER, scene="empty",
                   record=str(tmp_path / "v.mp4"), record_size="160x120")  # fmt: skip
    run = build_run(spec, lint=False)
    captions = set()
    run.scheduler.add_hook(lambda state: captions.update(run.recorder.captions()))
    run.execute()  # atk_scan sees nothing on the empty cell: ok or not, the caption counts
    assert "stdlib/cubes.mrl:27: DELAY 0.2" in captions
    assert f"{tmp_path / 'p.mrl'}:4: GOSUB look" in captions


def _comparable(report: dict) -> dict:
    """A report less what measures the machine rather than the run (wall times), and the
    output paths (each run writes its own files)."""
    report = dict(report)
    report.pop("wall_time_s")
    report["spec"] = {k: v for k, v in report["spec"].items() if k not in ("report", "log")}
    camera = dict(report.get("camera") or {})
    for key in [k for k in camera if k.startswith("detect_ms")]:
        camera.pop(key)
    report["camera"] = camera
    return report


@pytest.mark.slow
def test_the_same_command_gives_the_same_run(tmp_path):
    """Two runs of the listing with the same command (no --seed: the default seed) give
    the same report, wall times aside, and byte for byte the same log."""
    from matrol.resources import data_dir

    listing = str(data_dir("programs") / "visual_servo.mrl")
    reports, logs = [], []
    for i in range(2):
        spec = RunSpec(program=listing, report=str(tmp_path / f"r{i}.json"),
                       log=str(tmp_path / f"l{i}.csv"), log_every=10)  # fmt: skip
        build_run(spec).execute()
        reports.append(_comparable(json.loads((tmp_path / f"r{i}.json").read_text())))
        logs.append((tmp_path / f"l{i}.csv").read_bytes())
    assert reports[0]["status"] == "ok"
    assert reports[0] == reports[1]
    assert logs[0] == logs[1]
