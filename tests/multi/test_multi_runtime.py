"""Several programs on one clock and one world (issue 16): the GLOBAL exchange and its
ordering, the world stepped once per tick, errors per program, stalls and arm contact.
All on kinematic arms: fast, and exact."""

from __future__ import annotations

import numpy as np
import pytest

from matrol.geometry.pose import frame_to_pose, pose_to_matrix
from matrol.language.parser import parse
from matrol.robots import create_world
from matrol.robots import scene as sc
from matrol.robots.backend import ArmContact, SafetyStop
from matrol.robots.kinematic import KinematicBackend
from matrol.robots.model import RobotModel
from matrol.robots.world import IndependentArms, KinematicWorld, layout_bases
from matrol.runtime.runner import Run, RunOptions


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.load()


def _run(sources: list[str], model, **options) -> Run:
    programs = [parse(src, f"p{i + 1}.mrl") for i, src in enumerate(sources)]
    world = KinematicWorld(model, len(programs))
    return Run(programs, world, RunOptions(max_time=options.pop("max_time", 20.0), **options))


SENDER = """GLOBAL ball, sent
ball = 0
sent = 0
FOR k = 1:100
  REPEAT
  UNTIL ball == 0
  sent = k
  ball = 1
NEXT k
"""
RECEIVER = """GLOBAL ball, sent
got = zeros(100)
n = 0
REPEAT
  REPEAT
  UNTIL ball == 1
  n = n + 1
  got(n) = sent
  ball = 0
UNTIL n == 100
"""


@pytest.mark.parametrize("order", ["sender first", "receiver first"])
def test_a_counter_through_globals_for_100_rounds_loses_and_doubles_nothing(model, order):
    """The sender hands over 1..100 one at a time and waits for the receiver to take each:
    the receiver sees every value exactly once, in order, whichever program runs first
    in the tick."""
    sources = [SENDER, RECEIVER] if order == "sender first" else [RECEIVER, SENDER]
    run = _run(sources, model)
    assert run.execute() == "ok", run.error
    receiver = run.robots[sources.index(RECEIVER)]
    np.testing.assert_array_equal(receiver.namespace["got"], np.arange(1, 101))
    assert [r.status for r in run.robots] == ["ok", "ok"]
    # One round per tick at most (the loops yield at each jump back): it took >= 100 ticks.
    assert run.ticks >= 100


def test_a_write_is_seen_by_later_programs_in_the_tick_and_by_earlier_ones_at_the_next(model):
    """docs/multi.md's ordering: program 2 reads program 1's write in the same tick;
    program 1 reads program 2's write one tick later."""
    first = (
        "GLOBAL a, b\na = 0\nDELAY 0.01\na = 1\nt_a = robot.time\n"
        "REPEAT\nUNTIL b == 1\nseen_b = robot.time\n"
    )
    second = (
        "GLOBAL a, b\nb = 0\nREPEAT\nUNTIL a == 1\nseen_a = robot.time\nb = 1\nt_b = robot.time\n"
    )
    run = _run([first, second], model)
    assert run.execute() == "ok", run.error
    ns1, ns2 = run.robots[0].namespace, run.robots[1].namespace
    assert ns2["seen_a"] == pytest.approx(ns1["t_a"])
    assert ns1["seen_b"] == pytest.approx(ns2["t_b"] + run.backend.dt)


class CountingWorld(IndependentArms):
    """Kinematic arms whose world counts its steps and the commands each step got."""

    def __init__(self, model, n):
        super().__init__([KinematicBackend(RobotModel.load()) for _ in range(n)])
        self.steps = 0
        self.sizes = set()

    def step(self, qd_cmds):
        self.steps += 1
        self.sizes.add(len(qd_cmds))
        super().step(qd_cmds)


def test_the_world_advances_once_per_tick_with_every_arms_command(model):
    """Item 7: every arm's command first, then one world step (not one per arm)."""
    world = CountingWorld(model, 3)
    programs = [parse("MOVE HERE + [0 0 0.02]\n", f"m{i}.mrl") for i in range(3)]
    run = Run(programs, world, RunOptions(max_time=5))
    assert run.execute() == "ok", run.error
    assert world.steps == run.ticks and world.sizes == {3}
    for robot in run.robots:  # each arm moved by its own command
        assert robot.arm.here()[2] == pytest.approx(
            robot.arm.model.tcp_pose(robot.arm.model.q_home)[2] + 0.02, abs=2e-4
        )


def test_one_program_failing_stops_every_arm(model):
    """Program 2's runtime error ends the run at its line; program 1, mid-motion, brakes
    and is "stopped"; the run's status is "error"."""
    mover = "SPEED 0.1\nMOVE HERE + [0 0 0.2]\n"
    failing = "DELAY 0.3\nx = [1 2] * [3 4 5]\n"
    run = _run([mover, failing], model)
    assert run.execute() == "error"
    assert (run.error.code, run.error.span.path, run.error.span.line) == ("R001", "p2.mrl", 2)
    assert [r.status for r in run.robots] == ["stopped", "error"]
    assert run.robots[1].error is run.error and run.robots[0].error is None
    arm = run.robots[0].arm
    assert not arm.busy and np.abs(run.robots[0].backend.qd).max() < 1e-2
    start_z = arm.model.tcp_pose(arm.model.q_home)[2]
    assert 0.01 < arm.here()[2] - start_z < 0.1  # braked on its way, far short of 0.2 m
    assert run.world.time < 2.0


def test_a_stall_names_every_program_and_the_line_it_waits_at(model):
    """Both wait for a signal the other never gives: R007 after --stall-timeout simulated
    seconds of nothing moving, each robot's error at its own line, both in the message."""
    a = "GLOBAL go_a, go_b\nMOVE HERE + [0 0 0.01]\nREPEAT\nUNTIL go_a == 1\n"
    b = "GLOBAL go_a, go_b\nx = 1\nREPEAT\n  y = x\nUNTIL go_b == 1\n"
    run = _run([a, b], model, stall_timeout=0.5)
    assert run.execute() == "error"
    assert run.error.code == "R007" and run.error_kind == "stall"
    lines = [(r.error.span.path, r.error.span.line) for r in run.robots]
    assert lines == [("p1.mrl", 4), ("p2.mrl", 5)]
    assert "robot 1 p1.mrl:4" in run.error.message and "robot 2 p2.mrl:5" in run.error.message
    # The first arm moved for about 0.2 s; the stall was called 0.5 s after it stopped.
    assert 0.5 < run.world.time < 1.2


def test_a_program_waiting_while_the_other_moves_does_not_stall(model):
    """A long motion of one arm is progress: the waiting program is not stalled."""
    a = "GLOBAL done\nSPEED 0.05\nMOVE HERE + [0 0 0.1]\ndone = 1\n"
    b = "GLOBAL done\nREPEAT\nUNTIL done == 1\n"
    run = _run([a, b], model, stall_timeout=0.3)
    assert run.execute() == "ok", run.error
    assert run.world.time > 1.0


class ContactWorld(KinematicWorld):
    """Kinematic arms that 'touch' at t = 0.2 s (the contact MujocoWorld reports)."""

    def step(self, qd_cmds):
        super().step(qd_cmds)
        if self.time >= 0.2:
            raise ArmContact("arm 1's link6 touched arm 2's finger_left", (0, 1))


def test_arm_contact_stops_both_arms_with_both_programs_lines(model):
    programs = [parse("SPEED 0.2\nMOVE HERE + [0 0 0.2]\n", "left.mrl"),
                parse("x = 1\nSPEED 0.2\nMOVE HERE + [0 0.2 0]\n", "right.mrl")]  # fmt: skip
    run = Run(programs, ContactWorld(model, 2), RunOptions(max_time=5))
    assert run.execute() == "error"
    assert (run.error.code, run.error_kind) == ("R002", "safety")
    assert "left.mrl:2" in run.error.message and "right.mrl:3" in run.error.message
    assert [(r.status, r.error.span.line) for r in run.robots] == [("error", 2), ("error", 3)]
    for robot in run.robots:  # both held where they were: no braking motion after it
        assert not robot.arm.busy
    assert run.world.time == pytest.approx(0.2, abs=2e-3)


class OneArmStops(KinematicWorld):
    def step(self, qd_cmds):
        super().step(qd_cmds)
        if self.time >= 0.1:
            exc = SafetyStop("wrist force 80 N above the 60 N limit")
            exc.arm = 1
            raise exc


def test_a_protective_stop_of_one_arm_is_that_programs_error(model):
    programs = [parse("DELAY 1\n", "a.mrl"), parse("DELAY 0.05\nDELAY 1\n", "b.mrl")]
    run = Run(programs, OneArmStops(model, 2), RunOptions(max_time=5))
    assert run.execute() == "error"
    assert run.error.code == "R002" and run.error.span.path == "b.mrl"
    assert [r.status for r in run.robots] == ["stopped", "error"]


def test_robot_index_base_and_the_frame_conversions(model):
    """robot.index is 1-based; robot.base is scene pair's base as a frame; a frame sent
    from one robot to the other and back is the same frame, and names the same place in
    the world."""
    src = (
        "i = robot.index\nb = robot.base\nF = [0.4 0.1 0.9 0.707 0 0.707 0]\n"
        "W = to_robot(F, 0)\nG = to_robot(F, 3 - i)\nback = from_robot(G, 3 - i)\n"
    )
    run = _run([src, src], model)
    assert run.execute() == "ok", run.error
    for robot, base in zip(run.robots, sc.PAIR_BASES, strict=True):
        ns = robot.namespace
        assert ns["i"] == robot.index
        np.testing.assert_allclose(frame_to_pose(ns["b"]), base, atol=1e-12)
        np.testing.assert_allclose(pose_to_matrix(frame_to_pose(ns["back"])),
                                   pose_to_matrix(frame_to_pose(ns["F"])), atol=1e-9)  # fmt: skip
        # The world frame: the base's transform applied to F.
        expected = pose_to_matrix(np.asarray(base)) @ pose_to_matrix(frame_to_pose(ns["F"]))
        np.testing.assert_allclose(pose_to_matrix(frame_to_pose(ns["W"])), expected, atol=1e-9)
    # Robot 1's F, in robot 2's base, is where robot 2 must go to be at the same place.
    g = run.robots[0].namespace["G"]
    in_world = pose_to_matrix(np.asarray(sc.PAIR_BASES[1])) @ pose_to_matrix(frame_to_pose(g))
    np.testing.assert_allclose(
        in_world, pose_to_matrix(frame_to_pose(run.robots[0].namespace["W"])), atol=1e-9
    )


def test_a_conversion_to_a_robot_not_in_the_cell_is_a_runtime_error(model):
    run = _run(["F = to_robot(HERE, 3)\n", "x = 1\n"], model)
    assert run.execute() == "error"
    assert "robot 3 is not in the cell: its robots are 1 to 2" in run.error.message
    assert run.error.span.line == 1


def test_a_robot_alone_stands_at_the_world_origin(model):
    run = Run(parse("b = robot.base\nW = to_robot(HERE, 0)\n", "one.mrl"), KinematicBackend(model))
    assert run.execute() == "ok"
    np.testing.assert_allclose(run.namespace["b"], [0, 0, 0, 1, 0, 0, 0])
    assert [r.index for r in run.robots] == [1] and run.robots[0].status == "ok"


def test_kinematic_worlds_and_their_bad_input(model):
    bases = layout_bases(4)
    np.testing.assert_allclose(bases[:2], sc.PAIR_BASES)
    assert bases[2][1] == bases[3][1] > 1.0  # the second pair beside the first
    world = create_world("kinematic", 3, start="home")
    assert len(world.arms) == 3 and world.time == 0.0
    assert len({id(a.model) for a in world.arms}) == 3  # one model (and its cache) per arm
    with pytest.raises(ValueError, match="takes no options"):
        create_world("kinematic", 2, seed=1)
    with pytest.raises(
        ValueError, match="3 programs need 3 arms; the MuJoCo scene 'pair' holds two"
    ):
        create_world("mujoco", 3)
    with pytest.raises(ValueError, match="scene 'word' holds one: use --scene pair"):
        create_world("mujoco", 2, scene="word")
    with pytest.raises(ValueError, match="2 programs need as many arms, got 3"):
        Run([parse("x=1\n"), parse("x=1\n")], world)
