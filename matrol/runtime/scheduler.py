"""The clock: N programs (one per robot) stepped on one control tick, sharing GLOBALs.

Each tick, in order: every unfinished program runs its slice (Interpreter.run is a
coroutine), then every arm ticks (trajectory -> controller -> backend). Programs
exchange data only through GLOBAL variables: after a program's slice the values of
the names it declared GLOBAL are published to the shared store, and before its next
slice the store's values are copied into its namespace. With one program there is
nothing to exchange and the copy is skipped.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass, field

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


class Scheduler:
    def __init__(self, tasks: list[Task]) -> None:
        if not tasks:
            raise ValueError("a scheduler needs at least one program")
        self.tasks = tasks
        self.shared: dict[str, object] = {}
        for task in tasks:  # a GLOBAL statement binds to the shared value
            task.interpreter.shared = self.shared
        self.ticks = 0
        self.after_tick: Callable[[], None] | None = None
        """Called after every tick (the CSV log, the live view); None costs nothing."""

    @property
    def time(self) -> float:
        return self.tasks[0].arm.time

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
        for task in self.tasks:
            task.arm.tick()
        self.ticks += 1
        if self.after_tick is not None:
            self.after_tick()
