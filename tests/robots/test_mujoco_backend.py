"""MujocoBackend: the protocol, the servo, the wrist sensor, the report, the options."""

from __future__ import annotations

import json
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from matrol import cli
from matrol.language.loader import load_program
from matrol.language.parser import parse
from matrol.robots import create_backend
from matrol.robots import scene as sc
from matrol.robots.backend import Backend
from matrol.robots.model import RobotModel
from matrol.robots.mujoco_backend import FORCE_GAIN, MujocoBackend
from matrol.runtime.runner import Run, RunOptions
from matrol.session.build import stated_scene_options
from matrol.session.report import of_run


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load("pa10")


def _backend(
    model: RobotModel, name: str = "empty", rate: float = 1000.0, start: str | None = None, **kw
) -> MujocoBackend:
    """Scene `name` with the arm at home, or at the model's posture `start` ("bench")."""
    q0 = None if start is None else model.postures[start]
    return MujocoBackend(model, sc.build_scene(name, **kw), rate, q0=q0)


def _contact_wrench(b: MujocoBackend) -> np.ndarray:
    """The environment's wrench on the tool bodies from MuJoCo's contact forces: an
    independent check of the sensor-based `wrench` (base frame, torque about the TCP)."""
    m, d = b.mj_model, b.mj_data
    tool = {m.body(sc.WRIST_BODY).id} | {m.body(f"finger_body_{s}").id for s in ("left", "right")}
    tcp = d.site_xpos[m.site("tcp").id]
    total, local = np.zeros(6), np.zeros(6)
    for i, c in enumerate(d.contact[: d.ncon]):
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if (b1 in tool) == (b2 in tool):
            continue
        mujoco.mj_contactForce(m, d, i, local)
        f = c.frame.reshape(3, 3).T @ local[:3]  # on geom2, from geom1
        if b1 in tool:
            f = -f
        total[:3] += f
        total[3:] += np.cross(c.pos - tcp, f)
    return total


def test_implements_the_backend_protocol(model: RobotModel) -> None:
    b = _backend(model)
    assert isinstance(b, Backend)
    assert b.name == "mujoco" and b.model is model and b.dt == pytest.approx(1e-3)
    np.testing.assert_array_equal(b.q, model.q_home)
    np.testing.assert_array_equal(b.qd, 0.0)
    assert b.time == 0.0 and b.gripper == 1.0
    np.testing.assert_allclose(b.wrench, 0.0, atol=1e-3)
    np.testing.assert_array_equal(b.force_gain, FORCE_GAIN)
    assert b._renderer is None  # no camera until a frame is asked for
    b.close()


@pytest.mark.parametrize(("rate", "substeps"), [(1000.0, 1), (700.0, 2), (250.0, 4)])
def test_step_tracks_a_velocity_command(model: RobotModel, rate: float, substeps: int) -> None:
    b = _backend(model, rate=rate)
    assert b.substeps == substeps
    assert b.mj_model.opt.timestep == pytest.approx(1.0 / rate / substeps)
    q, qd = b.q, b.qd
    cmd = np.array([0.2, -0.1, 0.3, 0.2, -0.5, 0.4, 0.6])
    q0 = q.copy()
    n = int(round(0.5 * rate))
    for _ in range(n):
        b.step(cmd)
    assert b.q is q and b.qd is qd  # updated in place
    assert b.time == n / rate
    # Integrating servos: the velocity is tracked exactly once the transient is over.
    np.testing.assert_allclose(qd, cmd, atol=2e-3)
    np.testing.assert_allclose(q - q0, 0.5 * cmd, atol=0.05 * np.abs(cmd).max())
    assert b.peak_tracking_error < 0.7  # the start from rest, at most the step itself


def test_reset_puts_the_arm_and_the_cubes_back(model: RobotModel) -> None:
    b = _backend(model, "placed", poses={"A": [0.5, 0.0, 0.325]})
    for _ in range(100):
        b.step(np.full(7, 0.3))
    b.set_gripper(0.0)
    b.reset(model.q_home)
    np.testing.assert_array_equal(b.q, model.q_home)
    np.testing.assert_array_equal(b.mj_data.act[:7], model.q_home)
    assert b.time == 0.0 and b.gripper == 1.0
    np.testing.assert_allclose(b.object_poses()["A"], [0.5, 0, 0.325, 1, 0, 0, 0], atol=1e-12)
    with pytest.raises(ValueError):
        b.reset(np.zeros(3))


def test_a_free_tool_reads_no_wrench_while_it_moves(model: RobotModel) -> None:
    """Gravity and the tool's own inertia are compensated: accelerating every joint at
    once, far harder than any program can (W2 at 40 rad/s^2), leaves mN and mNm."""
    b = _backend(model)
    peak_f = peak_t = 0.0
    for k in range(600):
        b.step(np.array([0.8, 0.6, -1.5, 1.5, 3.0, -3.0, 4.0]) * np.sin(k * 0.01))
        peak_f = max(peak_f, float(np.linalg.norm(b.wrench[:3])))
        peak_t = max(peak_t, float(np.linalg.norm(b.wrench[3:])))
    assert peak_f < 0.02 and peak_t < 0.005


def test_the_wrench_is_the_contact_force_on_the_tool(model: RobotModel) -> None:
    """Pressing a fingertip on the bench: the sensor-based wrench equals the contact
    forces summed on the tool, torque about the TCP included (off-centre contact)."""
    b = _backend(model, "placed", start="bench", poses={"A": [0.8, 0.3, 0.325]})
    # Tool down, tilted 20 deg about x so that one finger touches first; a held 15 N push.
    program = """SPEED 0.3
MOVE [0.5 0 0.36 0 0 0.985 0.174]
FORCE 1, [0 0 -15]
MOVE [0.5 0 0.30 0 0 0.985 0.174]
DELAY 0.5
"""
    run = Run(parse(program), b, RunOptions(max_time=8))
    checked = 0
    step = b.step

    def checking_step(qd):
        nonlocal checked
        step(qd)
        # After mj_step, the contacts, their forces and the sensors all belong to the
        # state the step started from.
        if np.linalg.norm(b.wrench[:3]) > 2.0:
            np.testing.assert_allclose(b.wrench, _contact_wrench(b), atol=0.05)
            checked += 1

    b.step = checking_step
    assert run.execute() == "ok"
    assert checked > 300
    assert b.wrench[2] == pytest.approx(15.0, abs=0.5)
    assert np.linalg.norm(b.wrench[3:]) > 0.2  # the off-centre contact makes a torque


def test_report_fields(model: RobotModel) -> None:
    b = create_backend("mujoco", seed=4, cubes="ABA")
    run = Run(parse("MOVE HERE + [0 0 -0.02]\n"), b, RunOptions(max_time=5))
    assert run.execute() == "ok"
    report = of_run(run).to_json()
    json.dumps(report)
    assert report["backend"] == "mujoco"
    assert report["scene"] == {
        "name": "default",
        "seed": 4,
        "cubes": "ABA",
        "table_height": sc.CUBE_TABLE_TOP,
        "drop_height": sc.DROP_TOP,
        "cube_size": sc.CUBE_SIZE,
    }
    assert set(report["objects"]) == {"A", "B", "A_2"}
    for cube in b.scene.cubes:  # untouched: still where the scene put them
        np.testing.assert_allclose(report["objects"][cube.key][:3], cube.pose[:3], atol=1e-3)
    limits = report["limits"]
    assert limits["wrist_force_limit_n"] == 60.0
    assert 0.0 <= limits["max_wrist_force_n"] < 1.0
    assert 0.0 < limits["max_velocity_tracking_error_rad_s"] < 0.1
    assert limits["max_velocity_tracking_error_joint"] in model.joint_names
    assert limits["joint_limit_violations"] == 0  # the Arm's entries are kept
    assert report["physics"] == {"timestep_s": 0.001, "substeps": 1}


def test_camera_frames_and_intrinsics(model: RobotModel) -> None:
    b = create_backend("mujoco", cubes="")
    image = b.render_wrist_camera()
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    buffer = np.empty_like(image)
    assert b.render_wrist_camera(out=buffer) is buffer
    K = b.camera_matrix()
    assert K[0, 0] == K[1, 1] == pytest.approx(240 / np.tan(np.radians(25)))
    assert (K[0, 2], K[1, 2]) == (319.5, 239.5)
    T_tcp = np.eye(4)
    T_tcp[:3, 3], T_tcp[:3, :3] = model.fk(b.q)
    np.testing.assert_allclose(b.camera_pose(), T_tcp @ b.camera_in_tool(), atol=1e-9)
    b.close()
    assert b._renderer is None


def test_create_backend_rejects_bad_options(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="no option colour"):
        create_backend("mujoco", colour="red")
    with pytest.raises(ValueError, match="must be positive"):
        create_backend("mujoco", max_force=0.0)
    with pytest.raises(ValueError, match="takes no options"):
        create_backend("kinematic", seed=1)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.raises(ValueError, match="--view needs a display, and there is none"):
        create_backend("mujoco", view=True)


PICK = """% matrol run: --start bench
FRAME cube_A = [0.5 -0.1 0.325 1 0 0 0]
FRAME 5 = [0.5 -0.1 0.325 0 0 1 0]
APPRO 5, 0.05
"""


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scene", "moon"], "unknown scene 'moon'"),
        (["--cubes", "AB?"], "--cubes takes letters A to Z, got 'AB?'"),
        (["--cubes", "ABCDEFGHIJKLMNOPQRST"], "no room for 20 cubes"),
        (["--seed", "3", "--cubes", "ABCDEFGHIJKLMNOPQRST"], "with seed 3"),
        (["--max-force", "-1"], "--max-force must be a force above 0 N, got -1"),
        (["--backend", "kinematic", "--scene", "placed"], "only the mujoco backend"),
        (["--scene", "empty", "--cubes", "A"], "scene 'empty' has no cubes"),
    ],
)
def test_cli_bad_input_is_a_usage_error(tmp_path, capsys, args: list[str], message: str) -> None:
    prog = tmp_path / "p.mrl"
    prog.write_text(PICK)
    report = tmp_path / "r.json"
    code = cli.main(["run", str(prog), "--quiet", "--report", str(report), *args])
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE and message in err
    assert len(err.strip().splitlines()) == 1
    assert not report.exists()  # nothing ran


def test_cli_view_without_display(tmp_path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    prog = tmp_path / "p.mrl"
    prog.write_text(PICK)
    assert cli.main(["run", str(prog), "--quiet", "--view"]) == cli.EXIT_USAGE
    assert "--view needs a display" in capsys.readouterr().err


def test_cli_placed_scene_takes_the_programs_cube_frames(tmp_path, capsys) -> None:
    prog = tmp_path / "p.mrl"
    prog.write_text(PICK)
    report = tmp_path / "r.json"
    code = cli.main(["run", str(prog), "--quiet", "--scene", "placed", "--report", str(report)])
    assert code == cli.EXIT_OK, capsys.readouterr().err
    data = json.loads(report.read_text())
    assert data["backend"] == "mujoco" and data["scene"]["name"] == "placed"
    np.testing.assert_allclose(data["objects"]["A"][:3], [0.5, -0.1, 0.325], atol=1e-3)
    prog.write_text("MOVE HERE\n")
    assert cli.main(["run", str(prog), "--quiet", "--scene", "placed"]) == cli.EXIT_USAGE
    assert "FRAME cube_<LETTER>" in capsys.readouterr().err
    prog.write_text("FRAME cube_A = HERE\n")
    assert cli.main(["run", str(prog), "--quiet", "--scene", "placed"]) == cli.EXIT_USAGE
    assert "must be a constant pose" in capsys.readouterr().err


# --- the kinematic conformance programs under physics -------------------------------------

CONFORMANCE = Path(__file__).parents[1] / "conformance" / "programs"
_POSE = re.compile(r"^\s*%\s*expect:\s*pose\s+(.*?)(?:\s+tol\s+\S+)?\s*$", re.I | re.M)
_MAX_TIME = re.compile(r"^\s*%\s*max-time:\s*(\S+)\s*$", re.I | re.M)
MOVING = sorted(
    p
    for p in CONFORMANCE.glob("*.mrl")
    if _POSE.search(p.read_text()) and "expect: error" not in p.read_text()
)


def test_there_are_moving_conformance_programs() -> None:
    assert len(MOVING) >= 10


@pytest.mark.parametrize("path", MOVING, ids=[p.stem for p in MOVING])
def test_conformance_programs_reach_their_frames_under_physics(model, path: Path) -> None:
    """Each conformance program whose header states a final TCP pose reaches it on the
    MuJoCo arm within 2 mm and 0.5 deg, with no joint position or speed limit passed."""
    text = path.read_text()
    expected = np.array([float(v) for v in _POSE.findall(text)[-1].split()])
    limit = _MAX_TIME.search(text)
    max_time = (float(limit.group(1)) if limit else 10.0) + 2.0  # physics settles later
    program = load_program(path)
    backend = _backend(model, start=stated_scene_options(program).get("start"))
    run = Run(program, backend, RunOptions(max_time=max_time))
    assert run.execute() == "ok", run.error
    pose = np.array(of_run(run).to_json()["final"]["tcp"])  # a frame, as the header states it
    assert np.linalg.norm(pose[:3] - expected[:3]) < 2e-3
    q = expected[3:] / np.linalg.norm(expected[3:])
    angle = 2.0 * np.degrees(np.arccos(min(1.0, abs(float(pose[3:] @ q)))))
    assert angle < 0.5
    limits = of_run(run).to_json()["limits"]
    assert limits["joint_limit_violations"] == 0
    assert limits["max_joint_speed_ratio"] <= 1.0 + 1e-9
    assert limits["max_measured_joint_speed_ratio"] <= 1.0 + 1e-3


def test_arm_link_contacts_are_reported(model: RobotModel) -> None:
    """A link touching the world is invisible to the wrist sensor: the report counts it."""
    b = _backend(model, "placed", poses={"A": [0.8, 0.3, 0.325]})
    for _ in range(50):
        b.step(np.zeros(7))
    assert b.report_fields()["limits"]["arm_contact_ticks"] == 0
    # A cube dropped onto the forearm at home.
    b = _backend(model, "placed", poses={"A": [0.2, 0.0, 0.9]})
    for _ in range(200):
        b.step(np.zeros(7))
    limits = b.report_fields()["limits"]
    assert limits["arm_contact_ticks"] > 0
    first = limits["first_arm_contact"]
    assert "cube_A" in first["geoms"] and first["time_s"] > 0.0
