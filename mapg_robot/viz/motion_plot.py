"""One command's motion over the live map (PNG, matplotlib Agg): what `mapg demo` writes.

The occupancy grid (nav_msgs/OccupancyGrid values: -1 unknown light grey, 0 free white, 100
occupied black), the goal density (the grounding node's 0..100 grid, magma, transparent where 0),
the planned path (nav_msgs/Path), the trajectory (MultiDOFJointTrajectory samples, coloured by
speed), the robot's start pose and footprint, and the goal pose. All in the `map` frame, metres.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np


def _extent(grid: np.ndarray, resolution: float, origin_xy: tuple[float, float]) -> tuple[float, float, float, float]:
    h, w = grid.shape
    return (origin_xy[0], origin_xy[0] + w * resolution, origin_xy[1], origin_xy[1] + h * resolution)


def render_motion_png(path: str | Path, occupancy: tuple[np.ndarray, float, tuple[float, float]],
                      density: tuple[np.ndarray, float, tuple[float, float]] | None,
                      path_xyyaw: np.ndarray | None, traj_xyyaw: np.ndarray | None, traj_speed: np.ndarray | None,
                      start_xyyaw: tuple[float, float, float] | None, goal_xyyaw: tuple[float, float, float] | None,
                      footprint_radius: float, title: str) -> Path:
    """Write the figure atomically; `occupancy` / `density` = (grid (H, W) row 0 = lowest y, resolution m,
    origin (x, y) m); path / trajectory (N, 3) x, y, yaw; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    grid, res, origin = occupancy
    shade = np.where(grid < 0, 0.82, 1.0 - np.clip(grid, 0, 100) / 100.0)
    fig, ax = plt.subplots(figsize=(9, 8), dpi=110)
    ax.imshow(shade, cmap="gray", vmin=0, vmax=1, origin="lower", extent=_extent(grid, res, origin),
              interpolation="nearest")
    if density is not None:
        d, d_res, d_origin = density
        dens = np.ma.masked_less_equal(d.astype(float), 0)
        im = ax.imshow(dens, cmap="magma", alpha=0.75, origin="lower", extent=_extent(d, d_res, d_origin),
                       vmin=0, vmax=100, interpolation="nearest")
        fig.colorbar(im, ax=ax, fraction=0.035, pad=0.02, label="goal density P(x), % of the peak")
    if path_xyyaw is not None and len(path_xyyaw):
        ax.plot(path_xyyaw[:, 0], path_xyyaw[:, 1], "--", color="tab:blue", lw=1.5, label="planned path (OMPL)")
    if traj_xyyaw is not None and len(traj_xyyaw):
        sc = ax.scatter(traj_xyyaw[:, 0], traj_xyyaw[:, 1], c=traj_speed, cmap="viridis", s=6, zorder=3,
                        label="trajectory (ruckig samples)")
        fig.colorbar(sc, ax=ax, fraction=0.035, pad=0.08, orientation="horizontal", label="trajectory speed (m/s)")
    for pose, colour, name in ((start_xyyaw, "tab:green", "robot"), (goal_xyyaw, "tab:red", "goal pose")):
        if pose is None:
            continue
        x, y, yaw = pose
        ax.add_patch(Circle((x, y), footprint_radius, fill=False, color=colour, lw=1.5))
        ax.arrow(x, y, 0.6 * math.cos(yaw), 0.6 * math.sin(yaw), width=0.04, color=colour, zorder=4, label=name)
    xs = [p[0] for p in (start_xyyaw, goal_xyyaw) if p is not None]
    ys = [p[1] for p in (start_xyyaw, goal_xyyaw) if p is not None]
    if traj_xyyaw is not None and len(traj_xyyaw):
        xs += [traj_xyyaw[:, 0].min(), traj_xyyaw[:, 0].max()]
        ys += [traj_xyyaw[:, 1].min(), traj_xyyaw[:, 1].max()]
    occupied = np.argwhere(grid >= 50)
    if occupied.size:  # the mapped area, so the whole apartment shows
        xs += [origin[0] + occupied[:, 1].min() * res, origin[0] + (occupied[:, 1].max() + 1) * res]
        ys += [origin[1] + occupied[:, 0].min() * res, origin[1] + (occupied[:, 0].max() + 1) * res]
    if xs:
        ax.set_xlim(min(xs) - 0.5, max(xs) + 0.5)
        ax.set_ylim(min(ys) - 0.5, max(ys) + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, map)")
    ax.set_ylabel("y (m, map)")
    ax.set_title(title, fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    fig.savefig(tmp, format="png", bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, out)
    return out
