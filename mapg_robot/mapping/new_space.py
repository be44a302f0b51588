"""Which scans between keyframes show floor no keyframe did (and so go into the occupancy grid too).

The grid takes in keyframe scans (every `keyframes.distance_m` / `angle_deg` of travel). A robot
that stops, or turns a corner, 0.3 m after its last keyframe has its lidars on space that none
of them covered -- a bathroom's far side seen from its door -- and the planner and the grounding
would treat it as unknown until the robot moves on. `NewSpace` keeps a coarse record of the
floor the mapped rays crossed (cells of `look_cell_m` in the front end's odom frame, rays from
the base's centre through the step's downsampled points, up to `look_range_m`) and tells how much
of a step's rays falls outside it; `pipeline.Mapper` attaches such a step's scans to the newest
keyframe (a "look": its rays in the keyframe's frame through the front end's relative motion, so
they move with the keyframe when the graph is re-optimised) and marks them here.

A look is considered only once the base has moved `look_spacing_m` / `look_spacing_deg` from the
newest keyframe or look (a standing robot sees nothing new; a driving one gets at most a few looks
per keyframe) and at half that from the step last checked. Its pose is the front end's alone (the
graph never corrects it), so a step the front end marked unreliable, or whose motion since the
keyframe the wheels do not confirm (`wheels_agree`; a robot with wheels whose odometry has a gap at
either stamp neither), is no look: on a starved live node a wrong
step put a copy of a wall 0.35 m into the hall, on the cells under the robot's own path.
Nothing here touches the pose graph.

    space = NewSpace(cfg.mapping.pose_graph.keyframes)
    space.mark(T_odom_base, points_base)          # a keyframe's (or a look's) rays
    if space.due(T_odom_base) and space.new_area_m2(T_odom_base, points_base) >= cfg.look_new_area_m2: ...
"""

from __future__ import annotations

import math

import numpy as np

# Grid growth margin (cells) around what is marked, so a robot driving on grows the array rarely.
_PAD_CELLS = 64
# How far the front end's motion since the keyframe may stray from the wheels' for a look: wheel
# odometry drifts 0.5-3 % of the distance (slip on hard floors) over the <= 0.5 m between keyframes.
_WHEEL_TOL_M, _WHEEL_TOL_PER_M, _WHEEL_TOL_RAD = 0.03, 0.05, math.radians(2.0)


def _yaw(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


def wheels_agree(T_kf_base: np.ndarray, W_kf_base: np.ndarray | None, has_wheels: bool = True) -> bool:
    """Whether the front end's motion since the keyframe (T_kf_base) matches the wheels' (W_kf_base, None
    when either stamp has no wheel pose) within the wheels' own error. Without a wheel pose: True only for
    a robot without wheel odometry (nothing to check against); a gap in the wheels of one that has them
    is the riskiest step (the front end had no prior either), so False."""
    if W_kf_base is None:
        return not has_wheels
    d = np.linalg.inv(W_kf_base) @ T_kf_base
    travel = math.hypot(W_kf_base[0, 3], W_kf_base[1, 3])
    return bool(math.hypot(d[0, 3], d[1, 3]) <= _WHEEL_TOL_M + _WHEEL_TOL_PER_M * travel
                and abs(_yaw(d)) <= _WHEEL_TOL_RAD)


class NewSpace:
    """A growing boolean grid of covered floor in the odom frame (see module doc)."""

    def __init__(self, cfg) -> None:
        self.cfg = cfg  # KeyframeConfig: look_new_area_m2, look_cell_m, look_range_m, look_spacing_m/_deg
        self.res = float(cfg.look_cell_m)
        self.covered = np.zeros((0, 0), dtype=bool)
        self.origin = np.zeros(2, dtype=np.int64)  # cell index of covered[0, 0]
        self._last_mark: np.ndarray | None = None  # T_odom_base of the newest keyframe or look
        self._last_check: np.ndarray | None = None

    @property
    def enabled(self) -> bool:
        return self.cfg.look_new_area_m2 > 0

    # -- geometry ---------------------------------------------------------------------------
    def _cells(self, T_odom_base: np.ndarray, points_base: np.ndarray) -> np.ndarray:
        """(M, 2) int64 cells (ix, iy; repeats possible) the rays from the base through `points_base`
        cross, the returns' cells included, within look_range_m."""
        p = np.asarray(points_base, dtype=float)[:, :2]
        p = p[np.isfinite(p).all(axis=1)]
        r = np.hypot(p[:, 0], p[:, 1])
        keep = r > 1e-6
        p, r = p[keep], r[keep]
        if not len(p):
            return np.zeros((0, 2), dtype=np.int64)
        cap = float(self.cfg.look_range_m)
        reach = np.minimum(r, cap)
        step = 0.5 * self.res
        n = int(math.ceil(cap / step)) + 1
        t = np.arange(n, dtype=float) * step  # distances along each ray
        inside = t[None, :] <= reach[:, None]
        u = p / r[:, None]
        d = np.broadcast_to(t[None, :], inside.shape)[inside]
        which = np.nonzero(inside)[0]
        xy = u[which] * d[:, None]
        ends = p[r <= cap]  # the returns' own cells (a sample may stop half a step short)
        xy = np.vstack([xy, ends]) if len(ends) else xy
        c, s = T_odom_base[0, 0], T_odom_base[1, 0]
        wx = T_odom_base[0, 3] + c * xy[:, 0] - s * xy[:, 1]
        wy = T_odom_base[1, 3] + s * xy[:, 0] + c * xy[:, 1]
        return np.floor(np.column_stack([wx, wy]) / self.res).astype(np.int64)

    def _grow(self, cells: np.ndarray) -> None:
        lo, hi = cells.min(axis=0), cells.max(axis=0)
        H, W = self.covered.shape
        if H and W and (lo >= self.origin).all() and (hi < self.origin + (W, H)).all():
            return
        if H and W:
            lo, hi = np.minimum(lo, self.origin), np.maximum(hi, self.origin + (W - 1, H - 1))
        lo, hi = lo - _PAD_CELLS, hi + _PAD_CELLS
        grown = np.zeros((int(hi[1] - lo[1] + 1), int(hi[0] - lo[0] + 1)), dtype=bool)
        if H and W:
            ox, oy = (self.origin - lo).tolist()
            grown[oy:oy + H, ox:ox + W] = self.covered
        self.covered, self.origin = grown, lo

    # -- use --------------------------------------------------------------------------------
    def mark(self, T_odom_base: np.ndarray, points_base: np.ndarray) -> None:
        """A keyframe's (or a look's) rays are in the map now."""
        self._last_mark = self._last_check = np.asarray(T_odom_base, dtype=float).copy()
        cells = self._cells(self._last_mark, points_base)
        if not len(cells):
            return
        self._grow(cells)
        idx = cells - self.origin
        self.covered[idx[:, 1], idx[:, 0]] = True

    def due(self, T_odom_base: np.ndarray) -> bool:
        """Whether the base has moved far enough from the newest keyframe or look (and from the step
        checked last) for its scan to be worth checking. Records the check."""
        if self._last_mark is None:
            return False
        c = self.cfg
        lin, ang = c.look_spacing_m, math.radians(c.look_spacing_deg)

        def moved(T_ref: np.ndarray, f: float) -> bool:
            d = np.linalg.inv(T_ref) @ T_odom_base
            return bool(math.hypot(d[0, 3], d[1, 3]) >= f * lin or abs(_yaw(d)) >= f * ang)

        if not (moved(self._last_mark, 1.0) and moved(self._last_check, 0.5)):
            return False
        self._last_check = np.asarray(T_odom_base, dtype=float).copy()
        return True

    def new_area_m2(self, T_odom_base: np.ndarray, points_base: np.ndarray) -> float:
        """Floor (m²) the step's rays cross that no marked scan's did."""
        cells = self._cells(np.asarray(T_odom_base, dtype=float), points_base)
        if not len(cells):
            return 0.0
        H, W = self.covered.shape
        idx = cells - self.origin
        inside = (idx[:, 0] >= 0) & (idx[:, 1] >= 0) & (idx[:, 0] < W) & (idx[:, 1] < H)
        known = np.zeros(len(cells), dtype=bool)
        known[inside] = self.covered[idx[inside, 1], idx[inside, 0]]
        new = cells[~known]
        if not len(new):
            return 0.0
        new = new - new.min(axis=0)
        keys = new[:, 0] * (int(new[:, 1].max()) + 1) + new[:, 1]  # one int per cell, to count each once
        return float(len(np.unique(keys))) * self.res * self.res
