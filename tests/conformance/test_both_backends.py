"""The same program ends at the same pose on both backends (issue 11: one start posture).

Every conformance program (test_conformance.py) that runs, with no contact and no camera,
is run on the kinematic backend and on MuJoCo's scene "empty" (the arm alone), both
starting at home, or where the program's `% matrol run: --start` line says: the final
TCPs agree within 1 mm and 0.5 deg.
Programs that stop on an error are compared too (the brake ends where it ends on both).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_conformance import CASES, case_backend, read_case

from matrol.geometry.pose import pose_error
from matrol.language.diagnostics import MatrolError
from matrol.language.loader import load_program
from matrol.runtime.runner import Run, RunOptions

CAMERA_OR_CONTACT = ("atks", "atk_scan", "vsm_rot", "vsm_config")
"""Words of a program that needs the wrist camera (none of the conformance programs
touches anything: scene "empty" has nothing to touch)."""
POS_TOL_M = 1e-3
ANGLE_TOL_RAD = math.radians(0.5)


def _cases() -> list[Path]:
    out = []
    for path in CASES:
        case = read_case(path)
        text = path.read_text().lower()
        if case.of("syntax") or any(word in text for word in CAMERA_OR_CONTACT):
            continue
        out.append(path)
    return out


def _final_tcp(path: Path, scene: str | None) -> tuple[np.ndarray, np.ndarray]:
    """(start joints, final TCP) of the case on the kinematic backend (scene None) or in
    MuJoCo's `scene`."""
    case = read_case(path)
    try:
        program = load_program(path)
    except MatrolError as exc:  # a program refused before it runs: nothing moved
        pytest.skip(f"refused before running: {exc}")
    backend = case_backend(program, scene)
    try:
        q0 = backend.q.copy()
        Run(program, backend, RunOptions(max_time=case.max_time)).execute()
        return q0, backend.model.tcp_pose(backend.q)
    finally:
        backend.close()


@pytest.mark.slow
@pytest.mark.parametrize("path", _cases(), ids=lambda p: p.stem)
def test_both_backends_end_at_the_same_tcp(path: Path) -> None:
    start, kinematic = _final_tcp(path, None)
    start_mujoco, mujoco = _final_tcp(path, "empty")
    np.testing.assert_allclose(start_mujoco, start)  # the same start: home, or as stated
    dp, angle = pose_error(kinematic, mujoco)
    assert dp < POS_TOL_M and angle < ANGLE_TOL_RAD, (
        f"{path.name}: kinematic ends at {np.round(kinematic, 4)}, mujoco at "
        f"{np.round(mujoco, 4)} ({dp * 1000:.2f} mm, {math.degrees(angle):.2f} deg apart)"
    )
