"""`matrol run --record`: videos of a run from the scene camera, mp4 and GIF.

Each case records a short MOVE (about 1.5 s simulated, in the empty scene) at 10 fps and
a small size, and reads the file back: OpenCV for mp4, Pillow for GIF. The frame count
follows the simulated time (floor(T fps) + 1), the frames have the asked size, are not
blank and show the arm moving; the wrist-camera inset changes its corner and nothing
else; a run that ends in an error still leaves a readable video; bad requests are usage
errors (exit 2) before anything is built.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image, ImageSequence

from matrol import record
from matrol.cli import main

PROGRAM = "FRAME 1 = [0.5 0.3 0.9 0.7071 0 -0.7071 0]\nMOVE 1\nGRIP 0\n"
FPS = 10
W, H = 160, 120


def write(tmp_path: Path, text: str = PROGRAM) -> Path:
    path = tmp_path / "prog.mrl"
    path.write_text(text)
    return path


def run_recorded(tmp_path: Path, video: str, *extra: str) -> tuple[int, dict, Path]:
    """Run PROGRAM with --record VIDEO, from the bench posture (the camera looks at the
    floor from the first frame: at home it looks up); (exit code, report, video path)."""
    out, rep = tmp_path / video, tmp_path / (video + ".json")
    code = main(["run", str(write(tmp_path)), "--scene", "empty", "--start", "bench",
                 "--record", str(out),
                 "--record-fps", str(FPS), "--record-size", f"{W}x{H}", "--report", str(rep),
                 *extra])  # fmt: skip
    return code, json.loads(rep.read_text()), out


def mp4_frames(path: Path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    return frames


def gif_frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]


def expected_frames(report: dict) -> int:
    return math.floor(report["sim_time_s"] * FPS) + 1


def middle(frame: np.ndarray) -> np.ndarray:
    """The picture without the overlay's text lines (top and bottom fifth)."""
    return frame[H // 5 : H - H // 5].astype(float)


def check_video(frames: list[np.ndarray], report: dict) -> None:
    assert abs(len(frames) - expected_frames(report)) <= 1
    assert all(f.shape == (H, W, 3) for f in frames)
    assert min(float(f.std()) for f in frames) > 15.0  # not blank: floor, arm, sky
    # The arm moves: the start and the end of the motion look different.
    assert np.abs(middle(frames[0]) - middle(frames[-1])).mean() > 3.0


def test_mp4_has_a_frame_per_tenth_of_simulated_second(tmp_path, capsys):
    code, report, out = run_recorded(tmp_path, "run.mp4")
    assert code == 0 and report["status"] == "ok"
    assert report["sim_time_s"] > 1.0
    cap = cv2.VideoCapture(str(out))
    assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (W, H)
    assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(FPS)
    assert abs(cap.get(cv2.CAP_PROP_FRAME_COUNT) - expected_frames(report)) <= 1
    cap.release()
    frames = mp4_frames(out)
    check_video(frames, report)
    assert f"wrote {out} ({len(frames)} frames)" in capsys.readouterr().err


def test_gif_loops_at_the_recording_rate(tmp_path, capsys):
    code, report, out = run_recorded(tmp_path, "run.gif")
    assert code == 0
    with Image.open(out) as im:
        assert im.size == (W, H)
        assert im.n_frames == expected_frames(report)
        assert im.info["loop"] == 0 and im.info["duration"] == 1000 / FPS
    check_video(gif_frames(out), report)
    assert f"wrote {out} ({expected_frames(report)} frames)" in capsys.readouterr().err


def test_inset_shows_the_wrist_camera_in_the_top_right_corner(tmp_path):
    _, _, plain = run_recorded(tmp_path, "plain.gif", "--quiet")
    _, _, inset = run_recorded(tmp_path, "inset.gif", "--quiet", "--record-inset")
    a, b = gif_frames(plain)[0].astype(float), gif_frames(inset)[0].astype(float)
    iw = round(W * record.INSET_FRACTION)
    ih = round(iw * 3 / 4)  # the wrist camera is 4:3
    x0, y0 = W - iw - record.MARGIN, record.MARGIN
    corner = (slice(y0, y0 + ih), slice(x0, x0 + iw))
    assert np.abs(a[corner] - b[corner]).mean() > 20.0  # sky in one, the floor in the other
    rest = a.copy(), b.copy()
    for img in rest:
        img[y0 - 1 : y0 + ih + 1, x0 - 1 : x0 + iw + 1] = 0
    assert np.abs(rest[0] - rest[1]).mean() < 1.0


def test_a_run_that_fails_leaves_a_readable_video(tmp_path):
    """The time limit ends the run mid-MOVE (exit 1); the robot brakes on camera and the
    mp4 is finished: every frame up to the end of the braking is readable."""
    code, report, out = run_recorded(tmp_path, "cut.mp4", "--quiet", "--max-time", "0.5")
    assert code == 1 and report["error"]["code"] == "R003"
    assert len(mp4_frames(out)) == expected_frames(report) >= 6


def test_gif_stops_at_its_frame_cap_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(record, "GIF_MAX_FRAMES", 5)
    code, _, out = run_recorded(tmp_path, "capped.gif")
    assert code == 0
    with Image.open(out) as im:
        assert im.n_frames == 5
    err = capsys.readouterr().err
    assert "a GIF holds at most 5 frames" in err and "record to .mp4" in err
    assert f"wrote {out} (5 frames)" in err


def test_the_existing_tick_hook_still_runs(tmp_path):
    """The Recorder joins the scheduler's hooks instead of replacing them."""
    from matrol.language.loader import load_program
    from matrol.robots import create_backend
    from matrol.runtime.runner import Run

    backend = create_backend("mujoco", scene="empty")
    run = Run(load_program(write(tmp_path), PROGRAM), backend)
    calls = []
    run.scheduler.add_hook(lambda state: calls.append(state.t))
    rec = record.Recorder(run, tmp_path / "hook.mp4", fps=FPS, size=(W, H))
    try:
        assert run.execute() == "ok"
    finally:
        rec.close()
        backend.close()
    assert len(calls) == run.ticks
    assert rec.frames == math.floor(backend.time * FPS) + 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--record", "{tmp}/v.avi"], "is neither .mp4 nor .gif"),
        (
            ["--backend", "kinematic", "--record", "{tmp}/v.mp4"],
            "only the mujoco backend has a scene to set up or film",
        ),
        (["--record", "{tmp}/v.mp4", "--record-size", "161x120"], "mp4 needs an even width"),
        (["--record", "{tmp}/v.mp4", "--record-size", "big"], "--record-size needs WxH"),
        (["--record", "{tmp}/v.gif", "--record-fps", "60"], "at most 50 for .gif"),
        (["--record", "{tmp}/v.mp4", "--record-fps", "0"], "--record-fps must be above 0"),
        (["--record", "{tmp}/no/such/dir/v.mp4"], "no directory"),
        (["--record-inset"], "--record-inset: only with --record"),
    ],
)
def test_bad_requests_are_usage_errors_before_anything_runs(tmp_path, capsys, args, message):
    prog = write(tmp_path)
    code = main(["run", str(prog), *(a.replace("{tmp}", str(tmp_path)) for a in args)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert "ok after" not in err  # the run never started
    assert sorted(p.name for p in tmp_path.iterdir()) == ["prog.mrl"]  # no video begun
