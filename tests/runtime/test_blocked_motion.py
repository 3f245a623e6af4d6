"""A motion the arm cannot finish (blocked: it stops far short of its goal) ends the
program with a runtime error at the statement, unless force control lets it yield."""

from __future__ import annotations

from matrol.language.parser import parse
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.runtime.runner import Run


class _WallAt(KinematicBackend):
    """A kinematic arm whose TCP cannot move out past x = 0.5 (a wall no sensor feels)."""

    def step(self, qd_cmd) -> None:
        before = self.q.copy()
        x0 = self.model.tcp_pose(before)[0]
        super().step(qd_cmd)
        x1 = self.model.tcp_pose(self.q)[0]
        if x1 > 0.5 and x1 > x0:
            self.q[:] = before


PROGRAM = """FRAME 1 = [0.45 0 0.8 0.707 0 -0.707 0]
MOVE 1
{force}
MOVE 1 + [0.1 0 0]
x = 1
"""


def test_a_blocked_move_is_a_runtime_error_at_its_line() -> None:
    run = Run(parse(PROGRAM.format(force=""), "b.mrl"), _WallAt(RobotModel.load()))
    assert run.execute() == "error"
    assert (run.error.span.line, run.error.code) == (4, "R001")
    assert "short of its target" in run.error.message and "blocked" in run.error.message
    assert "x" not in run.namespace


def test_under_force_control_yielding_is_not_an_error() -> None:
    run = Run(parse(PROGRAM.format(force="FORCE 1, [0 0 0]"), "f.mrl"), _WallAt(RobotModel.load()))
    assert run.execute() == "ok", run.error
    assert run.namespace["x"] == 1
