"""programs/handover/ on scene "pair" (issue 16): left finds cube A, grasps it and offers it,
right takes it and puts it on the drop spot, through `matrol run left.mrl right.mrl --scene
pair`. The full runs are slow (16.5 s simulated, two wrist cameras): CI runs MATROL_SEEDS of
them (default 3); benchmarks/bench_multi.py runs 20 for the success rate."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

from matrol import resources
from matrol.cli import main
from matrol.language.lint import lint_source
from matrol.language.loader import load_program
from matrol.language.multi import lint_together
from matrol.robots import scene as sc

HANDOVER = resources.data_dir("programs") / "handover"
LEFT, RIGHT = str(HANDOVER / "left.mrl"), str(HANDOVER / "right.mrl")
SEEDS = range(int(os.environ.get("MATROL_SEEDS", "3")))


def test_the_programs_lint_clean_alone_and_together() -> None:
    for path in (LEFT, RIGHT):
        with open(path) as f:
            assert lint_source(f.read(), path) == []
    # Every GLOBAL one program waits on, the other writes (no W209).
    assert lint_together([load_program(LEFT), load_program(RIGHT)]) == []


def _numbers(text: str, pattern: str) -> list[float]:
    found = re.search(pattern, text)
    assert found, pattern
    return [float(v) for v in re.split(r"[,\s]+", found.group(1).strip())]


def test_the_programs_frames_are_the_scenes() -> None:
    """The handover and drop frames each program writes in its own base frame are the
    scene's zone and spot (scene.pair_parameters)."""
    params = sc.pair_parameters()
    with open(LEFT) as f:
        left = _numbers(f.read(), r"FRAME handover = frame_rpy\(([-\d., ]+?), 0, -deg2rad")
    with open(RIGHT) as f:
        right = f.read()
    assert left == params["handover_in_base"][0]
    drop = _numbers(right, r"FRAME drop = \[([-\d., ]+)\]")
    assert drop[:3] == params["drop_in_base"][1]
    waiting = _numbers(right, r"FRAME waiting = frame_rpy\(([-\d., ]+?), pi / 2")
    np.testing.assert_allclose(waiting, np.add(params["handover_in_base"][1], [0.2, 0, 0]))


def test_on_drop_spot() -> None:
    drop = np.array(sc.PAIR_DROP)
    assert sc.on_drop_spot(drop) and sc.on_drop_spot(drop + [0.015, -0.01, 0.004])
    assert not sc.on_drop_spot(drop + [0.03, 0.0, 0.0])  # beside it
    assert not sc.on_drop_spot(drop + [0.0, 0.0, 0.02])  # still held above it


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
def test_the_handover(tmp_path, seed: int) -> None:
    """Both programs end ok (an arm contact would end them in a safety error), and cube A
    rests on the drop spot."""
    report = tmp_path / "report.json"
    argv = ["run", LEFT, RIGHT, "--scene", "pair", "--seed", str(seed), "--max-time", "60",
            "--report", str(report)]  # fmt: skip
    code = main(argv)
    result = json.loads(report.read_text())
    assert code == 0 and result["status"] == "ok", result["error"]
    assert [r["status"] for r in result["robots"]] == ["ok", "ok"]
    # The report's objects are frames in robot 1's base: their positions, in the world.
    cube = np.asarray(result["objects"]["A"][:3], float)
    where = sc.to_world(sc.PAIR_BASES[0], np.concatenate((cube, [1.0, 0.0, 0.0, 0.0])))
    assert sc.on_drop_spot(where[:3]), where


def test_one_program_on_the_pair_is_a_usage_error(capsys) -> None:
    assert main(["run", LEFT, "--scene", "pair"]) == 2
    assert "scene 'pair' holds two arms: run one program for each" in capsys.readouterr().err


SCAN = """! cubes = atk_scan()
! xs = [float(c.pos[0]) for c in cubes]
! near = robot.index == 1 and all(-0.70 < x < -0.60 for x in xs)
! far = robot.index == 2 and all(-0.90 < x < -0.80 for x in xs)
! if len(cubes) != 3 or not (near or far): error('robot %d sees %s', robot.index, xs)
"""


def test_each_programs_camera_is_its_own_arms(tmp_path) -> None:
    """atk_scan in each program renders its own arm's wrist camera and reads the cubes in
    its own base frame: 0.6-0.7 m ahead of arm 1, 0.8-0.9 m ahead of arm 2."""
    path = tmp_path / "scan.mrl"
    path.write_text(SCAN)
    # Both arms at FRAME 1, from where each camera sees the table.
    assert main(["run", str(path), str(path), "--scene", "pair", "--start", "frame1",
                 "--quiet"]) == 0  # fmt: skip
