"""The robot's scripted route: visit every room, close a loop, keep clear of every obstacle.

Planned on the ground-truth occupancy grid: cells whose clearance (Euclidean distance
transform) is at least footprint + margin form a graph, Dijkstra (scipy.sparse.csgraph)
with a cost that prefers the middle of corridors joins the waypoints, then the path is
string-pulled and corner-cut (Chaikin) as long as the clearance still holds.

Waypoint order: along the hallway into each room on one side (in and out), then into the
far room on the other side, through the inner doorway into its neighbour, out of that
room's own door and back to the start. The hallway stretch between the two top-room
doors is driven twice, once in each sense, with the two rooms above it: a real loop.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from mapg_robot.errors import MapgError
from mapg_robot.sim.occupancy import clearance_m, connected_to
from mapg_robot.sim.world import World


@dataclass(frozen=True)
class Stretch:
    """A polyline (N, 2) in `map` driven without stopping; the robot stops (and dwells if asked) at its end."""

    points: np.ndarray
    dwell: bool
    label: str  # what the end is: a room id or "start"


@dataclass(frozen=True)
class Route:
    stretches: tuple[Stretch, ...]
    waypoints: tuple[tuple[str, tuple[float, float]], ...]  # (name, xy) in visiting order

    @property
    def points(self) -> np.ndarray:
        return np.vstack([s.points for s in self.stretches])

    @property
    def length_m(self) -> float:
        return float(sum(np.linalg.norm(np.diff(s.points, axis=0), axis=1).sum() for s in self.stretches))


class GridPlanner:
    """Shortest central paths on the cells with clearance >= `min_clearance`."""

    def __init__(self, world: World, min_clearance: float, start_xy: np.ndarray):
        self.world, self.grid = world, world.grid
        self.clear = clearance_m(world.occupied | ~world.known, world.grid.resolution)
        free = self.clear >= min_clearance
        ok, comp = connected_to(free, self.grid.cell_of(start_xy))
        if not ok:
            raise MapgError("the route start has no room for the robot footprint in this world")
        self.free, self.min_clearance = comp, min_clearance
        rows, cols = comp.shape
        idx = -np.ones(comp.shape, dtype=np.int64)
        idx[comp] = np.arange(int(comp.sum()))
        self.idx, self.cells = idx, np.argwhere(comp)
        cost = 1.0 + 3.0 * np.clip(1.0 - self.clear, 0.0, None)
        src, dst, w = [], [], []
        R, C = np.nonzero(comp)
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            r2, c2 = R + dr, C + dc
            ok = (r2 >= 0) & (r2 < rows) & (c2 >= 0) & (c2 < cols)
            ok[ok] = comp[r2[ok], c2[ok]]
            src.append(idx[R[ok], C[ok]])
            dst.append(idx[r2[ok], c2[ok]])
            w.append(np.hypot(dr, dc) * 0.5 * (cost[R[ok], C[ok]] + cost[r2[ok], c2[ok]]))
        n = len(self.cells)
        s, d, ww = np.concatenate(src), np.concatenate(dst), np.concatenate(w)
        self.graph = coo_matrix((np.concatenate([ww, ww]), (np.concatenate([s, d]), np.concatenate([d, s]))), shape=(n, n)).tocsr()

    def node(self, xy: np.ndarray) -> int:
        """The graph node nearest to xy."""
        rc = self.grid.cell_of(np.asarray(xy))[0]
        if 0 <= rc[0] < self.free.shape[0] and 0 <= rc[1] < self.free.shape[1] and self.idx[rc[0], rc[1]] >= 0:
            return int(self.idx[rc[0], rc[1]])
        d = np.hypot(*(self.cells - rc).T)
        return int(np.argmin(d))

    def reaches(self, xy: np.ndarray) -> bool:
        """Whether the cell of xy is one of the paths' cells (clear enough and connected to the start)."""
        r, c = self.grid.cell_of(np.asarray(xy, dtype=float))[0]
        return bool(0 <= r < self.free.shape[0] and 0 <= c < self.free.shape[1] and self.free[r, c])

    def path(self, a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
        """(N, 2) cell centers from a to b."""
        a, b = self.node(a_xy), self.node(b_xy)
        _, pred = dijkstra(self.graph, indices=a, return_predecessors=True)
        if pred[b] < 0 and a != b:
            raise MapgError("a room of this world cannot be reached with the robot's footprint")
        nodes = [b]
        while nodes[-1] != a:
            nodes.append(int(pred[nodes[-1]]))
        return self.grid.center_of(self.cells[nodes[::-1]])

    def segment_clear(self, p: np.ndarray, q: np.ndarray, need: float) -> bool:
        n = max(2, int(np.ceil(np.linalg.norm(q - p) / (0.5 * self.grid.resolution))) + 1)
        pts = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)
        rc = self.grid.cell_of(pts)
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < self.clear.shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < self.clear.shape[1])
        return bool(np.all(inside) and np.all(self.clear[rc[:, 0], rc[:, 1]] >= need))

    def polyline_clear(self, pts: np.ndarray, need: float) -> bool:
        return all(self.segment_clear(p, q, need) for p, q in zip(pts[:-1], pts[1:]))

    def shortcut(self, pts: np.ndarray) -> np.ndarray:
        """Greedy string pulling that keeps `min_clearance` along every segment."""
        out, i = [pts[0]], 0
        while i < len(pts) - 1:
            j = len(pts) - 1
            while j > i + 1 and not self.segment_clear(pts[i], pts[j], self.min_clearance):
                j = max(i + 1, i + (j - i) // 2) if j - i > 8 else j - 1
            out.append(pts[j])
            i = j
        return np.array(out)


def chaikin(pts: np.ndarray, ok: Callable[[np.ndarray, np.ndarray], bool] | None = None) -> np.ndarray:
    """One corner-cutting pass, endpoints kept; a corner whose cut fails `ok(p, q)` stays as it is."""
    if len(pts) < 3:
        return pts
    q = 0.75 * pts[:-1] + 0.25 * pts[1:]
    r = 0.25 * pts[:-1] + 0.75 * pts[1:]
    out = [pts[0]]
    for i in range(1, len(pts) - 1):
        if ok is not None and not ok(r[i - 1], q[i]):
            out += [r[i - 1], pts[i], q[i]]
        else:
            out += [r[i - 1], q[i]]
    out.append(pts[-1])
    return np.array(out)


def resample(pts: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    pts = pts[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s[-1] < 1e-9:
        return pts[:1]
    n = max(2, int(np.ceil(s[-1] / step)) + 1)
    u = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(u, s, pts[:, 0]), np.interp(u, s, pts[:, 1])], axis=1)


def _visit_point(planner: GridPlanner, rect: tuple[float, float, float, float]) -> np.ndarray:
    """The reachable cell of a room that is roomy and close to its middle."""
    x0, y0, x1, y1 = rect
    xy = planner.grid.center_of(planner.cells)
    inside = (xy[:, 0] > x0 + 0.2) & (xy[:, 0] < x1 - 0.2) & (xy[:, 1] > y0 + 0.2) & (xy[:, 1] < y1 - 0.2)
    if not np.any(inside):
        raise MapgError("a room of this world has no place the robot can reach")
    cand, rc = xy[inside], planner.cells[inside]
    mid = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    score = np.minimum(planner.clear[rc[:, 0], rc[:, 1]], 1.2) - 0.25 * np.linalg.norm(cand - mid, axis=1)
    return cand[int(np.argmax(score))]


def waypoints(world: World, planner: GridPlanner) -> list[tuple[str, np.ndarray, bool]]:
    """(name, xy, stop-and-dwell) in visiting order, starting at the start pose."""
    lay = world.layout
    start = np.array(world.start_xy_yaw[:2])
    hall = next(r for r in lay.rooms if r.label == "hallway")
    by_room = {}
    for d in lay.doors:
        if hall.id in d.rooms and not d.closed:
            room = next(r for r in d.rooms if r != hall.id)
            by_room[room] = (np.asarray(d.center), d.normal_into(hall.id))
    inner = next(d for d in lay.doors if hall.id not in d.rooms and None not in d.rooms)
    top = [r for r in lay.rooms if r.id in inner.rooms]
    bottom = [r for r in lay.rooms if r.id in by_room and r not in top]
    dist = lambda r: abs(by_room[r.id][0][0] - start[0])  # noqa: E731
    bottom.sort(key=dist)
    a, b = sorted(top, key=dist)
    out: list[tuple[str, np.ndarray, bool]] = [("start", start, False)]
    for r in bottom:
        c, n = by_room[r.id]
        out += [(f"hall@{r.id}", c + 0.8 * n, False), (r.id, _visit_point(planner, r.rect), True)]
    cb, nb = by_room[b.id]
    ca, na = by_room[a.id]
    out += [(f"hall@{b.id}", cb + 0.8 * nb, False), (b.id, _visit_point(planner, b.rect), True),
            ("inner_door", np.asarray(inner.center), False), (a.id, _visit_point(planner, a.rect), True),
            (f"hall@{a.id}", ca + 0.8 * na, False), ("start", start, True)]
    return out


def plan_route(world: World, footprint_radius: float = 0.44, margin: float = 0.12) -> Route:
    """A collision-free route through every room of `world` with at least one loop."""
    start = np.array(world.start_xy_yaw[:2])
    planner = GridPlanner(world, footprint_radius + margin, start)
    wps = waypoints(world, planner)
    stretches, cur = [], []
    for (_, p, _), (name, q, dwell) in zip(wps[:-1], wps[1:]):
        cells = planner.path(p, q)
        cells[0], cells[-1] = p, q
        piece = planner.shortcut(cells)
        cur.append(piece if not cur else piece[1:])
        if dwell:
            pts = np.vstack(cur)
            need = footprint_radius + 0.5 * margin
            for _ in range(5):
                pts = chaikin(pts, lambda a, b: planner.segment_clear(a, b, need))
            stretches.append(Stretch(resample(pts, 0.02), True, name))
            cur = []
    names = tuple((n, (round(float(p[0]), 3), round(float(p[1]), 3))) for n, p, _ in wps)
    return Route(tuple(stretches), names)
