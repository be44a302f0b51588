"""Reachability in partly seen maps: the robot's own footprint is free, and unknown is not blocked.

- `with_robot`: the free space with the cells under and around the robot taken as free where the
  map does not know them (within the planner's required clearance + `ROBOT_FREE_MARGIN_M` of the
  robot's position): a robot that has not moved yet stands on cells its sensors never saw (a
  head camera sees the floor from ~0.5 m ahead, a lidar not under itself). Known cells keep what
  the map says (an obstacle under a mislocalised robot stays). Returns the same FreeSpace when
  nothing changes; the last robot cell is cached on the FreeSpace.
- `explain`: why no reachable pose was found, from a second, optimistic costmap in which unknown
  cells are traversable: "unknown_goal" (the spot lies in space the map has not seen),
  "unknown_path" (the spot is reachable only through unseen space), "robot_outside" (the robot
  stands outside the map) or "blocked" (known walls or furniture are in the way).
- `unseen`: a point the map has not seen and no mapped wall hides (behind a wall is "outside").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.motion.costmap import ROBOT_FREE_MARGIN_M  # the planner frees the same disc

if TYPE_CHECKING:
    from mapg_robot.config.motion import PlannerConfig
    from mapg_robot.motion.costmap import Costmap



def with_robot(fs: FreeSpace | None, pose: Sequence[float] | None, radius: float,
               planner_cfg: "PlannerConfig | None" = None, margin_m: float = ROBOT_FREE_MARGIN_M
               ) -> tuple[FreeSpace | None, int]:
    """(free space with the robot's surroundings free, number of unknown cells made free); see the module doc."""
    if fs is None or pose is None:
        return fs, 0
    r = fs.required_clearance(radius, planner_cfg) + margin_m
    row, col = fs.cell_of(float(pose[0]), float(pose[1]))
    key = (row, col, round(r, 6))
    hit = fs._cache.get("with_robot")
    if hit is not None and hit[0] == key:
        return hit[1], hit[2]
    n = int(math.ceil(r / fs.resolution)) + 1
    r0, r1 = max(row - n, 0), min(row + n + 1, fs.shape[0])
    c0, c1 = max(col - n, 0), min(col + n + 1, fs.shape[1])
    out, count = fs, 0
    if r1 > r0 and c1 > c0:
        xs = fs.origin[0] + (np.arange(c0, c1) + 0.5) * fs.resolution
        ys = fs.origin[1] + (np.arange(r0, r1) + 0.5) * fs.resolution
        disc = (xs[None, :] - pose[0]) ** 2 + (ys[:, None] - pose[1]) ** 2 <= r * r
        unknown = disc & ~fs.known[r0:r1, c0:c1]
        count = int(unknown.sum())
        if count:
            free, known = fs.free.copy(), fs.known.copy()
            free[r0:r1, c0:c1] |= unknown
            known[r0:r1, c0:c1] |= unknown
            passable = None if fs.passable is None else fs.passable.copy()
            if passable is not None:
                passable[r0:r1, c0:c1] |= unknown
            out = dataclasses.replace(fs, free=free, known=known, passable=passable, _cache={},
                                      source=f"{fs.source}; the robot's surroundings free")
    fs._cache["with_robot"] = (key, out, count)
    return out, count


@dataclass
class Reach:
    kind: str  # unknown_goal | unknown_path | robot_outside | blocked
    detail: str  # part of a sentence: "is in space the map has not seen"

    @property
    def unknown(self) -> bool:
        return self.kind in ("unknown_goal", "unknown_path", "robot_outside")


def optimistic_costmap(fs: FreeSpace) -> "Costmap":
    """The free space with every unknown cell traversable (known obstacles block), cached."""
    if "optimistic" not in fs._cache:
        from mapg_robot.motion.costmap import FREE, OCCUPIED, Costmap

        drive = fs.free if fs.passable is None else fs.passable
        cells = np.where(drive | ~fs.known, FREE, OCCUPIED).astype(np.uint8)
        fs._cache["optimistic"] = Costmap(cells, fs.resolution, fs.origin)
    return fs._cache["optimistic"]


def is_unknown(fs: FreeSpace, x: float, y: float) -> bool:
    """True when the map has not seen the point (an unknown cell, or outside the grid)."""
    r, c = fs.cell_of(x, y)
    return not fs.in_grid(r, c) or not bool(fs.known[r, c])


def unseen(fs: FreeSpace, x: float, y: float, from_xy: Sequence[float] | None = None) -> bool:
    """True when the map has not seen the point and no known wall hides it from `from_xy` (the anchor):
    a spot behind a mapped wall is beyond the map's rooms, not unseen (the nearest free spot answers it)."""
    if not is_unknown(fs, x, y):
        return False
    if from_xy is None:
        return True
    a, b = np.asarray(from_xy[:2], float), np.array([x, y], float)
    n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / (0.5 * fs.resolution))) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = a[None, :] + t * (b - a)[None, :]
    rows = np.floor((pts[:, 1] - fs.origin[1]) / fs.resolution).astype(int)
    cols = np.floor((pts[:, 0] - fs.origin[0]) / fs.resolution).astype(int)
    ok = (rows >= 0) & (rows < fs.shape[0]) & (cols >= 0) & (cols < fs.shape[1])
    return not bool(fs.structure[rows[ok], cols[ok]].any())


def explain(fs: FreeSpace, goal_xy: Sequence[float], pose: Sequence[float] | None, radius: float,
            planner_cfg: "PlannerConfig | None" = None, search_m: float = 3.0) -> Reach:
    """Why the goal has no reachable pose (see the module doc). `search_m`: how far from the goal a
    pose may stand (the Verifier's max_nav_distance_m)."""
    gx, gy = float(goal_xy[0]), float(goal_xy[1])
    if pose is not None and not fs.in_grid(*fs.cell_of(float(pose[0]), float(pose[1]))):
        return Reach("robot_outside", f"where I am ({pose[0]:.2f}, {pose[1]:.2f}) is outside the map")
    if is_unknown(fs, gx, gy):
        return Reach("unknown_goal", "is in space the map has not seen")
    need = fs.required_clearance(radius, planner_cfg)
    known = fs.passable_costmap()
    mine = known.label_of(float(pose[0]), float(pose[1]), need) if pose is not None else -1
    if mine != 0 and _near(fs, known.components(need), mine, gx, gy, search_m):
        return Reach("blocked", "cannot be reached: furniture or walls stand between it and every spot I can reach")
    opt = optimistic_costmap(fs)
    want = opt.label_of(float(pose[0]), float(pose[1]), need) if pose is not None else -1
    if want == 0:
        return Reach("blocked", "cannot be reached: where I am is blocked in the map")
    if _near(fs, opt.components(need), want, gx, gy, search_m):
        return Reach("unknown_path", "can be reached only through space the map has not seen")
    return Reach("blocked", "cannot be reached: walls or furniture are in the way")


def _near(fs: FreeSpace, labels: np.ndarray, want: int, gx: float, gy: float, search_m: float) -> bool:
    """Whether a cell of component `want` (any component when < 0) lies within search_m of (gx, gy)."""
    n = int(math.ceil(search_m / fs.resolution))
    r, c = fs.cell_of(gx, gy)
    r0, r1, c0, c1 = max(r - n, 0), min(r + n + 1, fs.shape[0]), max(c - n, 0), min(c + n + 1, fs.shape[1])
    if r1 <= r0 or c1 <= c0:
        return False
    blk = labels[r0:r1, c0:c1]
    rows, cols = np.nonzero(blk == want if want > 0 else blk > 0)
    if rows.size == 0:
        return False
    d = np.hypot(fs.origin[0] + (cols + c0 + 0.5) * fs.resolution - gx, fs.origin[1] + (rows + r0 + 0.5) * fs.resolution - gy)
    return float(d.min()) <= search_m

__all__ = ["ROBOT_FREE_MARGIN_M", "Reach", "explain", "is_unknown", "optimistic_costmap", "unseen", "with_robot"]
