"""The clock: N programs (one per robot) stepped on one control tick, sharing GLOBALs.

Each tick, in order: every unfinished program runs its slice (Interpreter.run is a
coroutine), then every arm ticks (trajectory -> controller -> backend). Programs
exchange data only through GLOBAL variables: after a program's slice the values of
the names it declared GLOBAL are published to the shared store, and before its next
slice the store's values are copied into its namespace. With one program there is
nothing to exchange and the copy is skipped.

Tick hooks. After every tick the scheduler fills one `TickState` per program in place
(views of arrays the tick already holds, a few scalars: no allocation) and calls each
hook with the first program's state (`matrol run` drives one robot; `states` has them
all). Hooks run in the order they were added: a hook may enrich the state for the hooks
after it (the vision session writes the servo errors first). With no hook, nothing is
filled and a tick costs nothing more.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field

import numpy as np

from matrol.language.ast import Span
from matrol.motion.arm import Arm
from matrol.runtime.interpreter import Interpreter


@dataclass(slots=True)
class Task:
    """One program driving one arm."""

    interpreter: Interpreter
    arm: Arm
    coroutine: Generator[None, None, None] = field(init=False)
    done: bool = False

    def __post_init__(self) -> None:
        self.coroutine = self.interpreter.run()


class TickState:
    """What a tick knew, handed to every tick hook (updated in place, tick after tick).

    The robot's state is the one at the start of the tick, against which the desired
    pose was sampled: `t`, `q`, `qd`, `target`; `wrench` and `gripper` are the backend's
    after the step. Arrays are views: copy what you keep."""

    __slots__ = ("tick", "t", "span", "q", "qd", "target", "wrench", "gripper",
                 "servo_pos_err", "servo_ori_err", "_task")  # fmt: skip

    def __init__(self, task: Task) -> None:
        arm = task.arm
        self._task = task
        self.tick = 0
        """Ticks done so far, this one included."""
        self.t = 0.0
        """Simulated time at the start of the tick, s."""
        self.span: Span = task.interpreter.span
        """The statement running, in its own file (an INCLUDEd file's path and line)."""
        self.q: np.ndarray = arm.q_tick
        self.qd: np.ndarray = arm.qd_tick
        self.target: np.ndarray = arm.x_d
        """The desired TCP pose [x y z qw qx qy qz] (a pose, not a frame)."""
        self.wrench: np.ndarray = arm.backend.wrench
        self.gripper = 1.0
        self.servo_pos_err = math.nan
        """The servo's last position error ex, m (NaN while nothing is servoed)."""
        self.servo_ori_err = math.nan
        """The servo's last orientation error ey, rad (NaN while nothing is servoed)."""

    @property
    def tcp(self) -> np.ndarray:
        """The measured TCP pose at the start of the tick, computed when asked."""
        return self._task.arm.model.tcp_pose(self.q)

    @property
    def text(self) -> str:
        """The source text of the statement's line, in its own file."""
        return self._task.interpreter.program.line_text(self.span)

    def fill(self, ticks: int) -> None:
        task = self._task
        backend = task.arm.backend
        self.tick = ticks
        self.t = backend.time - backend.dt
        self.span = task.interpreter.span
        self.gripper = backend.gripper


TickHook = Callable[[TickState], None]


class Scheduler:
    def __init__(self, tasks: list[Task]) -> None:
        self.shared: dict[str, object] = {}
        self.set_tasks(tasks)
        self.ticks = 0
        self.hooks: list[TickHook] = []
        """Called after every tick with the first program's TickState (the vision
        session, the CSV log, the live view, the recorder); none costs nothing."""

    def set_tasks(self, tasks: list[Task]) -> None:
        """The programs to step from now on (the clock, the hooks and GLOBALs stay)."""
        if not tasks:
            raise ValueError("a scheduler needs at least one program")
        self.tasks = tasks
        for task in tasks:  # a GLOBAL statement binds to the shared value
            task.interpreter.shared = self.shared
        self.states = [TickState(task) for task in tasks]

    def add_hook(self, hook: TickHook) -> None:
        self.hooks.append(hook)

    @property
    def done(self) -> bool:
        return all(t.done for t in self.tasks)

    def tick(self) -> None:
        """One control period for every program and arm. ProgramError propagates."""
        share = len(self.tasks) > 1
        for task in self.tasks:
            if task.done:
                continue
            ns = task.interpreter.ns
            if share:
                for name in task.interpreter.global_names:
                    if name in self.shared:
                        ns[name] = self.shared[name]
            try:
                next(task.coroutine)
            except StopIteration:
                task.done = True
            if share:
                for name in task.interpreter.global_names:
                    self.shared[name] = ns[name]
        self.tick_arms()

    def tick_arms(self) -> None:
        """The arms' half of a tick (trajectory, controller, backend) and the hooks: alone,
        it brakes the arms after the programs have stopped."""
        for task in self.tasks:
            task.arm.tick()
        self.ticks += 1
        if self.hooks:
            for state in self.states:
                state.fill(self.ticks)
            state = self.states[0]
            for hook in self.hooks:
                hook(state)
