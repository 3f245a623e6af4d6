"""max, min, abs, sum and round mean Matlab's in MatRoL expressions and Python's in `!`."""

from __future__ import annotations

import numpy as np

from matrol.language.parser import parse
from matrol.robots import create_backend
from matrol.runtime.builtins import MATLAB_FUNCTIONS
from matrol.runtime.compiler import MATLAB_NAMES
from matrol.runtime.runner import Run


def test_the_compiler_and_the_table_agree() -> None:
    assert set(MATLAB_FUNCTIONS) == MATLAB_NAMES


def test_matlab_in_expressions_python_in_escapes() -> None:
    src = (
        "a = max([1 5 3])\nb = max([1 5], [4 2])\nc = round(2.5)\nc2 = round(-2.5)\n"
        "d = abs(-3)\ne = sum([1 2 3])\nf = max(4)\nm = min([3 1 2])\n"
        "! g = max(3, 7)\n! h = round(2.5)\n"
    )
    run = Run(parse(src, "m.mrl"), create_backend("kinematic"))
    assert run.execute() == "ok", run.error
    ns = run.namespace
    assert (ns["a"], ns["c"], ns["c2"], ns["d"], ns["e"], ns["f"], ns["m"]) == (
        5,
        3,
        -3,
        3,
        6,
        4,
        1,
    )
    assert isinstance(ns["a"], float) and isinstance(ns["d"], int)
    np.testing.assert_array_equal(ns["b"], [4, 5])
    assert ns["g"] == 7 and ns["h"] == 2  # Python: round half to even


def test_frame_builtins_read_a_value_as_every_pose_position_does() -> None:
    """frame2T and rpy go through matrol.geometry.pose's one conversion: a 7x1 or 1x7 array
    (from an escape) is the frame, and a value that is no frame is named in the error."""
    src = (
        "! col = np.array([[0.5], [0.0], [0.8], [0.7071], [0.0], [0.7071], [0.0]])\n"
        "T = frame2T([0.5 0 0.8 0.7071 0 0.7071 0])\nTc = frame2T(col)\nTr = frame2T(col')\n"
        "a = rpy(col)\nb = rpy([0.5 0 0.8 0.7071 0 0.7071 0])\n"
    )
    run = Run(parse(src, "m.mrl"), create_backend("kinematic"))
    assert run.execute() == "ok", run.error
    ns = run.namespace
    np.testing.assert_array_equal(ns["Tc"], ns["T"])
    np.testing.assert_array_equal(ns["Tr"], ns["T"])
    np.testing.assert_array_equal(ns["a"], ns["b"])
    run = Run(parse("T = frame2T('one')\n", "m.mrl"), create_backend("kinematic"))
    assert run.execute() == "error"
    assert run.error.message.endswith("a 4x4/3x4 matrix, got a string")
