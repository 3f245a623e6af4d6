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
