"""The escape watchdog: a run whose tick stops coming back is ended, at its line.

While a `!` block runs, the interpreter does not return to the clock and nobody controls
the robot: a simulated arm waits, a real one keeps its last commanded velocity. The
watchdog is a thread that looks at the scheduler's tick count every few milliseconds of
wall time. When the count has not moved for `escape_timeout` seconds it interrupts the
run's thread with `EscapeTimeout`; when the whole run has taken `max_wall` seconds it
interrupts it with `WallTimeLimit`. The run (matrol.runtime.runner.Run) turns either into
a runtime error at the statement running, brakes the arm and writes its report.

The per-tick cost is nothing: the count is the one the scheduler keeps anyway.

How the interruption arrives. In the main thread (`matrol run`, the REPL) the watchdog
sends the process SIGALRM, whose handler raises the exception: that ends a Python loop at
its next bytecode and also a blocking call that returns on a signal (`time.sleep`, a
socket read). In another thread (a batch worker's), it uses CPython's
PyThreadState_SetAsyncExc, which takes effect at the thread's next bytecode. Either way
C code that never returns to Python (a long numpy call, a native library stuck in a loop)
is not interrupted until it returns; the watchdog then keeps trying at every period, and
only a process-level limit (a grader's RLIMIT_CPU, a wall timeout on the process) bounds
that case. The exceptions derive from BaseException, so that an escape's `except
Exception:` cannot swallow them; a bare `except:` can, once: the watchdog raises again
one timeout later.
"""

from __future__ import annotations

import ctypes
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

POLL_S = 0.01
"""How often the watchdog looks at the tick count, s of wall time."""

_exempt = 0
"""Depth of `exempt()` blocks now running: matrol's own slow set-up, not the program's."""


@contextmanager
def exempt() -> Iterator[None]:
    """Wall time that matrol itself spends on a one-off set-up inside a tick (importing
    OpenCV and creating the camera's renderer on the first `atks`) does not count
    against the escape timeout."""
    global _exempt
    _exempt += 1
    try:
        yield
    finally:
        _exempt -= 1


class EscapeTimeout(BaseException):
    """A tick (a `!` block, typically) ran longer than the escape timeout."""


class WallTimeLimit(BaseException):
    """The run took longer than its wall-time limit."""


class Watchdog:
    """Watches `ticks()` from a thread of its own; a context manager around a run."""

    def __init__(self, ticks, escape_timeout: float | None, max_wall: float | None) -> None:
        self._ticks = ticks
        self.escape_timeout = escape_timeout
        self.max_wall = max_wall
        self._target = threading.get_ident()
        self._main = threading.current_thread() is threading.main_thread()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._pending: type[BaseException] | None = None
        self._previous_handler = None
        self.fired: type[BaseException] | None = None
        """The exception the watchdog raised last (None: it never had to)."""

    @property
    def active(self) -> bool:
        return self.escape_timeout is not None or self.max_wall is not None

    def __enter__(self) -> Watchdog:
        if not self.active:
            return self
        if self._main:
            self._previous_handler = signal.signal(signal.SIGALRM, self._on_alarm)
        self._thread = threading.Thread(target=self._watch, name="matrol-watchdog", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._thread is None:
            return
        self._stop.set()
        with self._lock:  # no interruption is on its way once this is held
            pass
        self._thread.join()
        self._thread = None
        if self._main:
            signal.signal(signal.SIGALRM, self._previous_handler)
        else:  # an exception set but not yet raised is withdrawn
            ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self._target), None)
        self._pending = None

    def _on_alarm(self, signum, frame) -> None:
        pending, self._pending = self._pending, None
        if pending is not None:
            raise pending

    def _watch(self) -> None:
        start = last_change = time.perf_counter()
        last = self._ticks()
        while not self._stop.wait(POLL_S):
            now = time.perf_counter()
            ticks = self._ticks()
            if ticks != last or _exempt:
                last, last_change = ticks, now
            if self.max_wall is not None and now - start > self.max_wall:
                self._interrupt(WallTimeLimit)
                start = now  # once per limit period, should it be swallowed
            elif self.escape_timeout is not None and now - last_change > self.escape_timeout:
                self._interrupt(EscapeTimeout)
                last_change = now

    def _interrupt(self, exc: type[BaseException]) -> None:
        with self._lock:
            if self._stop.is_set():
                return
            self.fired = exc
            if self._main:
                self._pending = exc
                signal.pthread_kill(self._target, signal.SIGALRM)
            else:
                ctypes.pythonapi.PyThreadState_SetAsyncExc(
                    ctypes.c_ulong(self._target), ctypes.py_object(exc)
                )
