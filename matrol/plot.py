"""`matrol plot RUN.csv` and `matrol run --plot`: a run's log as figures (matplotlib).

One figure, five panels: joint positions against their limits, joint speeds against
theirs (as fractions, so the seven joints share one axis), the TCP path seen from
above (x, y) and, in a panel of its own, from the side (x, z), actual and desired, and
the TCP tracking error against time; `run --plot` adds the servo errors (the paper's
Fig. 7) when the run servoed.
The log is the CSV `matrol run --log` writes (matrol.runtime.runner._CsvLog).
PNG or SVG, from the output file's suffix. matplotlib is imported only here.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

FORMATS = (".png", ".svg")


class PlotError(ValueError):
    """A log that cannot be plotted (missing columns, no rows, wrong format)."""


def read_log(path: Path) -> dict[str, np.ndarray]:
    """The numeric columns of a run log as float arrays keyed by header name (an empty
    cell, a servo error while nothing was servoed, is NaN), and under "robot" the robot
    model its first line names (matrol.session.log; "pa10" for a log without it)."""
    from matrol.session.log import header_fields

    try:
        with open(path, newline="") as f:
            first = f.readline()
            about = header_fields(first)
            if not about:
                f.seek(0)
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as exc:
        raise PlotError(f"cannot read {path}: {getattr(exc, 'strerror', None) or exc}") from None
    if len(rows) < 2:
        raise PlotError(f"{path} has no logged ticks")
    header, body = rows[0], rows[1:]
    needed = {"t", "q1", "qd1", "tcp_x", "des_x"}
    if not needed <= set(header):
        raise PlotError(f"{path} is not a matrol run log (columns {sorted(needed)} missing)")
    numeric = [i for i, name in enumerate(header) if name != "file"]
    try:
        data = np.array([[float(row[i]) if row[i] else np.nan for i in numeric] for row in body])
    except (ValueError, IndexError):
        raise PlotError(f"{path} has non-numeric values or short rows") from None
    log = {header[i]: data[:, k] for k, i in enumerate(numeric)}
    log["robot"] = about.get("robot", "pa10")
    return log


def plot_log(log: dict, out: Path, servo_episodes=None) -> Path:
    """Draw the four panels of a run log (read_log) into `out` (.png or .svg), for the
    robot the log names; with servo episodes (matrol.vision.session.Episode) a third row
    holds the paper's Fig. 7."""
    if out.suffix.lower() not in FORMATS:
        raise PlotError(f"plot format {out.suffix or '(none)'} not supported; use .png or .svg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from matrol.resources import model_path
    from matrol.robots.model import RobotModel

    robot = log["robot"]
    if not (robot.isidentifier() and model_path(robot).is_file()):
        raise PlotError(f"the log names robot {robot!r}, and matrol has no model of that name")
    model = RobotModel.load(robot)
    t = log["t"]
    n = model.nq
    rows = 4 if servo_episodes else 3
    fig, axes = plt.subplots(rows, 2, figsize=(12, 4 * rows), constrained_layout=True)
    ax_q, ax_qd, ax_top, ax_side, ax_err, ax_free = axes.ravel()[:6]
    ax_free.set_axis_off()
    if servo_episodes:
        from matrol.vision.plot import draw_episodes

        draw_episodes(axes[3, 0], axes[3, 1], servo_episodes)
        axes[3, 0].set_title(
            "visual servoing: TCP position error to the grasp pose on the cube\n"
            "lines: true (simulator), dots: as the camera saw it (cf. Nemec 2010, Fig. 7)",
            fontsize=9,
        )
        axes[3, 1].set_title("visual servoing: TCP orientation error, true and seen", fontsize=9)

    for i in range(n):
        span = model.q_max[i] - model.q_min[i]
        ax_q.plot(t, (log[f"q{i + 1}"] - model.q_min[i]) / span, label=model.joint_names[i])
        ax_qd.plot(t, np.abs(log[f"qd{i + 1}"]) / model.qd_max[i], label=model.joint_names[i])
    for ax, title in ((ax_q, "joint position within its range"), (ax_qd, "|joint speed| / limit")):
        ax.axhline(0.0, color="k", lw=0.8)
        ax.axhline(1.0, color="r", lw=1.0, ls="--", label="limit")
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.set_ylim(-0.05, 1.1)
        ax.legend(fontsize=7, ncol=4, loc="upper right")

    for ax, (a, b), title in (
        (ax_top, ("x", "y"), "TCP path from above"),
        (ax_side, ("x", "z"), "TCP path from the side"),
    ):
        ax.plot(log[f"tcp_{a}"], log[f"tcp_{b}"], label="TCP")
        ax.plot(log[f"des_{a}"], log[f"des_{b}"], ls="--", label="desired")
        ax.set_title(title)
        ax.set_xlabel(f"{a} [m]")
        ax.set_ylabel(f"{b} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8)

    err = np.sqrt(sum((log[f"tcp_{c}"] - log[f"des_{c}"]) ** 2 for c in "xyz"))
    ax_err.plot(t, err * 1000.0)
    ax_err.set_title("TCP tracking error |p - p_d|")
    ax_err.set_xlabel("t [s]")
    ax_err.set_ylabel("mm")

    fig.savefig(out)
    plt.close(fig)
    return out
