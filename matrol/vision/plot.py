"""Fig. 7 of Nemec 2010: position and orientation error against time while servoing.

One figure, two panels (position error in mm, orientation error in deg), time from the
start of each servo episode. Solid: ground truth (the true TCP against the desired pose
on the true cube, every control tick); dots: what the camera said (ex, ey of each
vsm_Rot step, at the frame's capture time). Dashed: the paper's 5 mm and 6 deg. The
error axes are logarithmic, so the (1 - K_g)^k decay is a straight line. matplotlib is
imported here only (`matrol run --plot`): start-up of everything else does not pay it.
"""

from __future__ import annotations

import math
from pathlib import Path


def plot_episodes(episodes, path: str | Path, title: str | None = None) -> Path:
    """Write the Fig. 7 plot of `episodes` (matrol.vision.session.Episode) to `path`."""
    import matplotlib

    matplotlib.use("Agg")  # files only, never a window
    import matplotlib.pyplot as plt

    fig, (ax_p, ax_o) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.5))
    draw_episodes(ax_p, ax_o, episodes)
    fig.suptitle(title or "Tracking errors during visual servoing (cf. Nemec 2010, Fig. 7)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def draw_episodes(ax_p, ax_o, episodes) -> None:
    """Fig. 7's two panels on the given axes: position (mm) and orientation (deg) error."""
    floor_mm, floor_deg = 1e-2, 1e-2  # keep exact zeros visible on the log axes
    for i, ep in enumerate(episodes):
        colour = f"C{i % 10}"
        label = f"{ep.pattern} (t0 = {ep.t_start:.2f} s)"
        t = [x - ep.t_start for x in ep.t if x <= ep.t_end + 1e-9]
        n = len(t)
        ax_p.plot(t, [max(1e3 * v, floor_mm) for v in ep.pos_err[:n]], color=colour,
                  label=f"{label}, true")  # fmt: skip
        ax_o.plot(t, [max(math.degrees(v), floor_deg) for v in ep.ori_err[:n]], color=colour)
        tc = [x - ep.t_start for x in ep.cam_t]
        ax_p.plot(tc, [max(1e3 * v, floor_mm) for v in ep.cam_ex], ".", color=colour,
                  markersize=3, label=f"{label}, camera")  # fmt: skip
        ax_o.plot(tc, [max(math.degrees(v), floor_deg) for v in ep.cam_ey], ".", color=colour,
                  markersize=3)  # fmt: skip
    ax_p.axhline(5.0, color="k", linestyle="--", linewidth=0.8)
    ax_o.axhline(6.0, color="k", linestyle="--", linewidth=0.8)
    ax_p.text(0.0, 5.0, " 5 mm", va="bottom", fontsize=8)
    ax_o.text(0.0, 6.0, " 6 deg", va="bottom", fontsize=8)
    for ax, unit in ((ax_p, "position error [mm]"), (ax_o, "orientation error [deg]")):
        ax.set_yscale("log")
        ax.set_ylabel(unit)
        ax.grid(True, which="both", linewidth=0.3)
    ax_o.set_xlabel("time since the servo started [s]")
    if episodes:
        ax_p.legend(fontsize=7, loc="upper right")
    else:
        ax_p.text(0.5, 0.5, "no servo episode in this run", transform=ax_p.transAxes,
                  ha="center")  # fmt: skip
