"""Render a map to PNG: occupancy, rooms, object boxes with labels and fronts, trajectory, loop closures."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

_ROOM_COLOURS = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#b07aa1", "#76b7b2", "#edc948", "#ff9da7"]


def render_map_png(
    path: str | Path,
    grid: np.ndarray | None,
    resolution: float,
    origin_xy: tuple[float, float],
    graph=None,
    trajectory_xy: np.ndarray | None = None,
    loop_pairs_xy: list[tuple[np.ndarray, np.ndarray]] | None = None,
    title: str = "",
    dpi: int = 110,
) -> Path:
    """Write a PNG atomically. `grid` is ROS OccupancyGrid semantics (row 0 = lowest y)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    span_m = max(grid.shape) * resolution if grid is not None else 10.0
    fig, ax = plt.subplots(figsize=(10, 10))
    dpi = max(dpi, min(300, int(span_m * 4)))  # keep ~5 cm walls visible on large maps
    if grid is not None:
        img = np.full(grid.shape, 0.78)
        img[grid == 0] = 1.0
        img[grid >= 50] = 0.0
        h, w = grid.shape
        extent = (origin_xy[0], origin_xy[0] + w * resolution, origin_xy[1], origin_xy[1] + h * resolution)
        ax.imshow(img, cmap="gray", vmin=0, vmax=1, origin="lower", extent=extent, interpolation="nearest")
    if graph is not None:
        for k, room in enumerate(graph.rooms.values()):
            c = _ROOM_COLOURS[k % len(_ROOM_COLOURS)]
            ax.add_patch(Polygon(room.polygon, closed=True, facecolor=c, alpha=0.10, edgecolor=c, lw=1.2))
            cx, cy = room.centroid_xy
            ax.text(cx, cy, f"{room.label}\n({room.id})", color=c, fontsize=9, ha="center", va="center", weight="bold")
        for obj in graph.objects.values():
            poly = obj.footprint_polygon()
            ax.add_patch(Polygon(poly, closed=True, facecolor="none", edgecolor="#c0392b", lw=1.2))
            if obj.has_front:
                f = obj.front_dir_map[:2] * (0.5 * float(obj.size[0]) + 0.25)
                ax.annotate("", xy=(obj.center[0] + f[0], obj.center[1] + f[1]), xytext=(obj.center[0], obj.center[1]),
                            arrowprops=dict(arrowstyle="->", color="#c0392b", lw=1.0))
            ax.text(obj.center[0], obj.center[1], obj.id, fontsize=6, ha="center", va="center", color="#111",
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.7))
    if trajectory_xy is not None and len(trajectory_xy):
        ax.plot(trajectory_xy[:, 0], trajectory_xy[:, 1], "-", color="#1f77b4", lw=1.2, label="trajectory")
        ax.plot(*trajectory_xy[0], "o", color="#1f77b4")
    for k, (a, b) in enumerate(loop_pairs_xy or []):
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="#2ca02c", lw=1.5, label="loop closure" if k == 0 else None)
    if trajectory_xy is not None or loop_pairs_xy:
        ax.legend(loc="upper right", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, map)")
    ax.set_ylabel("y (m, map)")
    if title:
        ax.set_title(title)
    ax.grid(True, lw=0.3, alpha=0.5)
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp.png")
    fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, p)
    return p
