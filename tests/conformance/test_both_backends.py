"""The same program ends at the same pose on both backends (issue 11: one start posture).

Every conformance program (test_conformance.py) that runs, with no contact and no camera,
is run on the kinematic backend and on MuJoCo's scene "empty" (the arm alone, starting
at home as the kinematic backend does): the final TCPs agree within 1 mm and 0.5 deg.
Programs that stop on an error are compared too (the brake ends where it ends on both).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from test_conformance import CASES, read_case

from matrol.geometry.pose import pose_error
from matrol.language.diagnostics import MatrolError
from matrol.language.loader import load_program
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.runner import Run, RunOptions

CAMERA_OR_CONTACT = ("atks", "atk_scan", "vsm_rot", "vsm_config")
"""Words of a program that needs the wrist camera (none of the conformance programs
touches anything: scene "empty" has nothing to touch)."""
POS_TOL_M = 1e-3
ANGLE_TOL_RAD = math.radians(0.5)


@functools.cache
def _model() -> RobotModel:
    return RobotModel.load()


def _cases() -> list[Path]:
    out = []
    for path in CASES:
        case = read_case(path)
        text = path.read_text().lower()
        if case.of("syntax") or any(word in text for word in CAMERA_OR_CONTACT):
            continue
        out.append(path)
    return out


def _final_tcp(path: Path, backend) -> np.ndarray:
    case = read_case(path)
    try:
        run = Run(load_program(path), backend, RunOptions(max_time=case.max_time))
    except MatrolError as exc:  # a program refused before it runs: nothing moved
        pytest.skip(f"refused before running: {exc}")
    run.execute()
    return backend.model.tcp_pose(backend.q)


@pytest.mark.slow
@pytest.mark.parametrize("path", _cases(), ids=lambda p: p.stem)
def test_both_backends_end_at_the_same_tcp(path: Path) -> None:
    from matrol.robots import create_backend

    kinematic = _final_tcp(path, KinematicBackend(_model()))
    backend = create_backend("mujoco", scene="empty")
    try:
        np.testing.assert_allclose(backend.q, _model().q_home)  # the same start
        mujoco = _final_tcp(path, backend)
    finally:
        backend.close()
    dp, angle = pose_error(kinematic, mujoco)
    assert dp < POS_TOL_M and angle < ANGLE_TOL_RAD, (
        f"{path.name}: kinematic ends at {np.round(kinematic, 4)}, mujoco at "
        f"{np.round(mujoco, 4)} ({dp * 1000:.2f} mm, {math.degrees(angle):.2f} deg apart)"
    )
