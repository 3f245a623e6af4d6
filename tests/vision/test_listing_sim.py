"""The paper's listing on the MuJoCo cell: servo onto cube A, grasp, put (slow).

CI runs MATROL_SEEDS seeds (default 3); benchmarks/bench_servo.py runs 20 for the figures.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from matrol.robots import scene as sc
from tests.runs import session

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering, headless
pytestmark = pytest.mark.slow

SEEDS = range(int(os.environ.get("MATROL_SEEDS", "3")))
LISTING = Path(__file__).resolve().parents[2] / "programs" / "visual_servo.mrl"
RESTING_Z = sc.CUBE_TABLE_TOP + sc.CUBE_SIZE / 2
VSM_LINE = 25  # the `! [xc,ex,ey] = vsm_Rot(atk_pos,atk_rot);` line of the listing
_RESULTS: dict = {}


def _run(seed: int, cubes: str = "ABC", camera_error=None):
    key = (seed, cubes, camera_error)
    if key in _RESULTS:
        return _RESULTS[key]
    from matrol.robots import create_backend

    backend = create_backend("mujoco", seed=seed, cubes=cubes)
    if camera_error is not None:
        _displace_camera(backend, *camera_error)
    run = session(None, str(LISTING), "mujoco", robot=backend, seed=seed, cubes=cubes,
                  max_time=40.0)  # fmt: skip
    peak = {"z": -1.0}

    def probe(state) -> None:
        if state.tick % 50 == 0 and "A" in backend.object_poses():
            peak["z"] = max(peak["z"], float(backend.object_poses()["A"][2]))

    run.scheduler.add_hook(probe)
    status = run.execute()  # a Python exception here fails the test: none may escape
    result = (run, status, peak["z"])
    _RESULTS[key] = result
    return result


def _displace_camera(backend, shift_m: float, turn_deg: float) -> None:
    """Move the simulated camera off its nominal mount (the program is not told)."""
    import mujoco

    m = backend.mj_model
    cam = m.camera("wrist_camera").id
    m.cam_pos[cam] += np.array([shift_m, -shift_m, 0.0]) / math.sqrt(2.0)
    q = np.zeros(4)
    axis = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    mujoco.mju_axisAngle2Quat(q, axis, math.radians(turn_deg))
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, m.cam_quat[cam].copy(), q)
    m.cam_quat[cam] = out


@pytest.mark.parametrize("seed", SEEDS)
def test_listing_servos_onto_cube_a_and_grasps_it(seed):
    run, status, peak_z = _run(seed)
    [ep, *_] = run.report.to_json()["servo"]
    assert ep["pattern"] == "A"
    assert ep["t_5mm_6deg"] is not None, run.error
    assert ep["final_pos_err_m"] < 0.006 and ep["final_ori_err_rad"] < math.radians(6.0)
    assert peak_z > RESTING_Z + 0.02, "cube A was not lifted off the table"


@pytest.mark.parametrize("seed", SEEDS)
def test_listing_releases_cube_a_at_frame_2(seed):
    run, status, _ = _run(seed)
    a = run.backend.object_poses()["A"]
    assert status == "ok", run.error
    assert math.hypot(a[0] + 0.393, a[1]) < 0.015
    assert a[2] == pytest.approx(sc.DROP_TOP + sc.CUBE_SIZE / 2, abs=0.002)  # upright on it
    assert run.report.to_json()["limits"]["arm_contact_ticks"] == 0


def test_hidden_cube_ends_in_the_timeout_error():
    run, status, _ = _run(0, cubes="BC")
    assert status == "error"
    err = run.report.to_json()["error"]
    assert err["line"] == VSM_LINE and err["kind"] == "runtime"
    assert "'A'" in err["message"] and "not seen" in err["message"]
    [ep] = run.report.to_json()["servo"]
    assert ep["t_end"] - ep["t_start"] == pytest.approx(2.0, abs=0.05)
    assert run.backend.time < ep["t_end"] + 3.5  # stopped, not hung


def test_grasp_survives_a_camera_mount_error():
    """The camera 5 mm and 2 deg off its nominal mount, the program not told."""
    run, status, peak_z = _run(2, camera_error=(0.005, 2.0))
    [ep, *_] = run.report.to_json()["servo"]
    assert ep["t_end"] > ep["t_start"]
    assert peak_z > RESTING_Z + 0.02, f"cube A was not lifted ({run.error})"
