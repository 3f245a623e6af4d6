"""`--log FILE.csv`: one row per tick (or every N ticks), written by a tick hook.

The first line names what the numbers belong to, as a comment that CSV readers can skip
(`pandas.read_csv(..., comment="#")`): `# matrol log: robot=pa10 backend=mujoco
rate_hz=1000 program=...`; `matrol plot` reads the robot model from it. Then the header
and the rows: t (the start of the tick), file and line of the statement running, q, qd,
the TCP and the desired TCP as MatRoL frames, the wrench, the gripper, and the servo's
last errors (empty while nothing is servoed).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TextIO

import numpy as np

from matrol.geometry.pose import pose_to_frame
from matrol.runtime.scheduler import TickState

HEADER_PREFIX = "# matrol log:"
POSE_COLUMNS = ("x", "y", "z", "qw", "qx", "qy", "qz")


def header_fields(line: str) -> dict[str, str]:
    """The `key=value` pairs of a log's first line ({} if it is not a matrol log's)."""
    if not line.startswith(HEADER_PREFIX):
        return {}
    pairs = (item.partition("=") for item in line[len(HEADER_PREFIX) :].split())
    return {k: v for k, sep, v in pairs if sep}


class CsvLog:
    """A tick hook writing the CSV log; `close()` when the run is over."""

    def __init__(
        self, path: Path, robot: str, nq: int, every: int = 1, about: dict | None = None
    ) -> None:
        self._every = max(1, int(every))
        self._file: TextIO = open(path, "w", newline="")  # noqa: SIM115 - closed by close()
        fields = {"robot": robot, **(about or {})}
        self._file.write(
            HEADER_PREFIX + " " + " ".join(f"{k}={v}" for k, v in fields.items()) + "\n"
        )
        self._writer = csv.writer(self._file)
        self._writer.writerow(
            ["t", "file", "line"]
            + [f"q{i + 1}" for i in range(nq)]
            + [f"qd{i + 1}" for i in range(nq)]
            + [f"tcp_{c}" for c in POSE_COLUMNS]
            + [f"des_{c}" for c in POSE_COLUMNS]
            + ["fx", "fy", "fz", "tx", "ty", "tz", "gripper", "servo_pos_err", "servo_ori_err"]
        )

    def __call__(self, state: TickState) -> None:
        if state.tick % self._every:
            return
        values = np.concatenate(
            (state.q, state.qd, pose_to_frame(state.tcp), pose_to_frame(state.target),
             state.wrench)
        )  # fmt: skip
        servo = ["", ""]
        if not math.isnan(state.servo_pos_err):
            servo = [f"{state.servo_pos_err:.6g}", f"{state.servo_ori_err:.6g}"]
        self._writer.writerow(
            [f"{state.t:.6f}", state.span.path, state.span.line]
            + [f"{v:.9g}" for v in values.tolist()]
            + [f"{state.gripper:.3g}", *servo]
        )

    def close(self) -> None:
        self._file.close()
