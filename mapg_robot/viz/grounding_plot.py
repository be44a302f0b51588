"""The four panels of the MAPG paper's Fig. 3 for one grounding, over the occupancy map (PNG, matplotlib Agg).

(a) semantic grounding: the anchor belief B(o) as coloured object boxes; (b) the metric kernel;
(c) the spatial (directional) kernel; (d) the composed density P(x) over free space — with the
anchor, the goal, the navigation pose, the top-k waypoints and the robot marked. Kernel panels show
the clauses' components summed in log space, each mixed over its anchor belief, scaled to max 1.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from mapg_robot.grounding.freespace import FreeSpace
    from mapg_robot.grounding.result import GroundingResult
    from mapg_robot.scenegraph.model import SceneGraph

_CMAP = "magma"


def _occupancy(ax, fs: "FreeSpace | None") -> None:
    """Free white, unknown light grey, furniture footprints pale, walls dark (as map_png's shading)."""
    if fs is None:
        return
    img = np.full(fs.shape, 0.8)
    img[fs.known & ~fs.free] = 0.9
    img[fs.free] = 1.0
    img[fs.structure] = 0.3
    ox, oy = fs.origin
    h, w = fs.shape
    ax.imshow(img, cmap="gray", vmin=0, vmax=1, origin="lower", interpolation="nearest",
              extent=(ox, ox + w * fs.resolution, oy, oy + h * fs.resolution))


def _boxes(ax, graph: "SceneGraph", probs: dict[str, float] | None = None, labels: bool = False) -> None:
    import matplotlib
    from matplotlib.patches import Polygon

    cmap = matplotlib.colormaps["viridis"]
    for o in graph.objects.values():
        p = (probs or {}).get(o.id)
        if p is None or p < 0.01:
            ax.add_patch(Polygon(o.footprint_polygon(), closed=True, fill=False, ec="#777", lw=0.6))
            continue
        top = max(probs.values()) or 1.0
        ax.add_patch(Polygon(o.footprint_polygon(), closed=True, fc=cmap(p / top), ec="k", lw=1.0, alpha=0.9))
        if labels:
            ax.text(o.center[0], o.center[1], f"{o.id}\n{p:.2f}", fontsize=6, ha="center", va="center",
                    bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.75))


def _field(ax, d, grid: np.ndarray | None, title: str) -> None:
    ax.set_title(title, fontsize=10)
    if grid is None:
        ax.text(0.5, 0.5, "not used by this command", transform=ax.transAxes, ha="center", va="center",
                fontsize=9, color="#555")
        return
    g = np.asarray(grid, dtype=float)
    finite = np.isfinite(g)
    if not finite.any():
        return
    val = np.zeros_like(g)
    val[finite] = np.exp(g[finite] - g[finite].max())
    masked = np.ma.masked_where(val < 0.02, val)
    ax.imshow(masked, cmap=_CMAP, vmin=0, vmax=1, origin="lower", extent=d.extent, alpha=0.85,
              interpolation="bilinear")


def _sum_component(d, name: str, fallback: str | None = None) -> np.ndarray | None:
    parts = [c.get(name) if c.get(name) is not None else (c.get(fallback) if fallback else None)
             for c in d.components]
    parts = [np.broadcast_to(np.asarray(p, float), d.shape) for p in parts if p is not None]
    if not parts:
        return None
    total = parts[0].copy()
    for p in parts[1:]:
        total = total + p
    return total


def _marks(ax, res: "GroundingResult", graph: "SceneGraph", full: bool) -> None:
    d = res.density
    if d is not None:
        likely = {i for key, b in res.beliefs.items() if key.startswith("clauses")
                  for i, p in b.candidates if p >= 0.05}
        for aid, a in d.anchors.items():
            if aid in likely or aid == d.primary_anchor:
                ax.plot(a.center[0], a.center[1], "x", color="#00c0ff", ms=8, mew=2)
    if res.robot_pose is not None:
        x, y, yaw = res.robot_pose
        ax.annotate("", xy=(x + 0.5 * math.cos(yaw), y + 0.5 * math.sin(yaw)), xytext=(x, y),
                    arrowprops=dict(arrowstyle="-|>", color="#1f77b4", lw=1.5))
        ax.plot(x, y, "o", color="#1f77b4", ms=6, label="robot")
    if not full:
        return
    for k, w in enumerate(res.waypoints[1:], 2):
        ax.plot(w[0], w[1], "o", mfc="none", mec="#2ca02c", ms=9, mew=1.5)
        ax.text(w[0], w[1], str(k), fontsize=7, ha="center", va="center", color="#2ca02c")
    if res.goal_xyz is not None:
        ax.plot(res.goal_xyz[0], res.goal_xyz[1], "*", color="#ffd700", mec="k", ms=15, label="goal")
    if res.nav_pose is not None:
        x, y, yaw = res.nav_pose
        ax.plot(x, y, "s", color="#d62728", ms=6, label="nav pose")
        ax.annotate("", xy=(x + 0.45 * math.cos(yaw), y + 0.45 * math.sin(yaw)), xytext=(x, y),
                    arrowprops=dict(arrowstyle="-|>", color="#d62728", lw=1.5))
    for o in res.selected_objects:
        ax.plot(o.center[0], o.center[1], "D", mfc="none", mec="#ff7f0e", ms=11, mew=2)


def _view(res: "GroundingResult", graph: "SceneGraph", fs: "FreeSpace | None") -> tuple[float, float, float, float]:
    pts = []
    d = res.density
    if d is not None:
        x0, x1, y0, y1 = d.extent
        pts += [(x0, y0), (x1, y1)]
    b = res.beliefs.get("clauses[0].anchor")
    for i, _ in [c for c in (b.candidates if b is not None else []) if c[1] >= 0.05]:
        o = graph.objects.get(i)
        if o is not None:
            pts.append(tuple(o.center[:2]))
        elif i in graph.rooms:
            pts += [tuple(p) for p in graph.rooms[i].polygon]
    if res.robot_pose is not None:
        pts.append(res.robot_pose[:2])
    if not pts:
        if fs is not None:
            return fs.bounds
        c = np.array([o.center[:2] for o in graph.objects.values()] or [[0.0, 0.0]])
        return (float(c[:, 0].min()) - 1, float(c[:, 0].max()) + 1, float(c[:, 1].min()) - 1, float(c[:, 1].max()) + 1)
    p = np.array(pts, float)
    x0, y0 = p.min(axis=0) - 1.0
    x1, y1 = p.max(axis=0) + 1.0
    if fs is not None:
        fx0, fx1, fy0, fy1 = fs.bounds
        x0, x1, y0, y1 = max(x0, fx0), min(x1, fx1), max(y0, fy0), min(y1, fy1)
    return float(x0), float(x1), float(y0), float(y1)


def render_grounding_png(path: str | Path, res: "GroundingResult", graph: "SceneGraph",
                         freespace: "FreeSpace | None" = None, dpi: int = 110) -> Path:
    """Write the 2 x 2 figure atomically; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 11))
    (a, b), (c, e) = axes
    view = _view(res, graph, freespace)
    belief = res.beliefs.get("clauses[0].anchor")
    probs = dict(belief.candidates) if belief is not None else {}
    b2 = res.beliefs.get("clauses[0].anchor2")
    if b2 is not None:
        for i, p in b2.candidates:
            probs[i] = max(p, probs.get(i, 0.0))
    d = res.density
    for ax in axes.ravel():
        _occupancy(ax, freespace)
        _boxes(ax, graph, probs if ax is a else None, labels=ax is a)
    a.set_title("(a) semantic grounding: B(o)", fontsize=10)
    for i, p in probs.items():
        if i in graph.rooms:
            from matplotlib.patches import Polygon

            a.add_patch(Polygon(graph.rooms[i].polygon, closed=True, fill=False, ec="#2ca02c", lw=2.0))
            cx, cy = graph.rooms[i].centroid_xy
            a.text(cx, cy, f"{graph.rooms[i].label}\n{p:.2f}", fontsize=7, ha="center", color="#2ca02c")
    if d is None:
        for ax, t in ((b, "(b) metric kernel"), (c, "(c) spatial kernel"), (e, "(d) composed density P(x)")):
            ax.set_title(t, fontsize=10)
            ax.text(0.5, 0.5, "no density", transform=ax.transAxes, ha="center", va="center", color="#555")
    else:
        _field(b, d, _sum_component(d, "metric"), "(b) metric kernel ℓ_met")
        spatial = _sum_component(d, "spatial")
        if spatial is not None:
            _field(c, d, spatial, "(c) spatial kernel ℓ_pred (vMF)")
        else:  # near / at_distance: no direction, only the weak tie-break, shown where the metric term lives
            tie, met = _sum_component(d, "tiebreak"), _sum_component(d, "metric")
            if tie is not None and met is not None:
                tie = np.where(met - np.nanmax(met[np.isfinite(met)]) > math.log(1e-3), tie, -np.inf)
            _field(c, d, tie, "(c) spatial kernel: no direction in this command (tie-break only)")
        _field(e, d, d.log_density, "(d) composed density P(x) over free space")
    for ax in axes.ravel():
        _marks(ax, res, graph, full=ax is e)
        ax.set_xlim(view[0], view[1])
        ax.set_ylim(view[2], view[3])
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.4)
    handles, labels = e.get_legend_handles_labels()
    if handles:
        e.legend(handles, labels, loc="upper right", fontsize=7)
    head = res.query if res.status == "grounded" else f"{res.query}\n{res.clarification}"
    frame = f"   frame: {res.frame}" if res.frame else ""
    fig.suptitle(head + frame, fontsize=11)
    fig.tight_layout()
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}.png")
    try:
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, p)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return p
