"""A simulated scene read straight from its ground-truth sidecar (design.md section 6).

Everything the benchmark's ground truth needs is computed here from the sidecar JSON and its
occupancy PGM alone (no scene-graph or grounding code): object boxes and frames, rooms, floor
free space (PGM free and outside every object footprint), clearance, connectivity, line of
sight, 3D free space, robot poses and reference navigation poses.

Grid convention (Nav2 / nav_msgs): row 0 = lowest y, first PGM row = highest y, 254 free,
0 occupied, 205 unknown.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from scipy import ndimage

#: Height of the simulated rooms (m); 3D goals above it are not free.
CEILING_Z = 2.5
#: The robot's footprint radius (design.md: Nav2 footprint 0.44 m).
FOOTPRINT_M = 0.44


@dataclass(frozen=True)
class GtObject:
    id: str
    label: str
    synonyms: tuple[str, ...]
    color: str | None
    center: np.ndarray  # (3,)
    size: np.ndarray  # (3,) along the object's x (front), y (left), z
    yaw: float
    has_front: bool
    room: str | None

    @cached_property
    def names(self) -> frozenset[str]:
        return frozenset( {self.label.lower(), *(s.lower() for s in self.synonyms)})

    @property
    def xy(self) -> np.ndarray:
        return self.center[:2]

    @property
    def front(self) -> np.ndarray:
        return np.array([math.cos(self.yaw), math.sin(self.yaw)])

    @property
    def z_min(self) -> float:
        return float(self.center[2] - self.size[2] / 2)

    @property
    def z_max(self) -> float:
        return float(self.center[2] + self.size[2] / 2)

    def local(self, pts: np.ndarray) -> np.ndarray:
        """(N, 2) map points in the object's horizontal frame."""
        d = np.atleast_2d(pts)[:, :2] - self.xy
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])

    def surface_distance(self, pts: np.ndarray) -> np.ndarray:
        """(N,) horizontal distance to the box footprint (0 inside)."""
        q = np.abs(self.local(pts)) - self.size[:2] / 2
        return np.linalg.norm(np.maximum(q, 0.0), axis=1)

    def box_distance(self, pts: np.ndarray) -> np.ndarray:
        """(N,) 3D distance to the box (0 inside)."""
        p = np.atleast_2d(pts)
        q = np.abs(self.local(p)) - self.size[:2] / 2
        qz = np.abs(p[:, 2] - self.center[2]) - self.size[2] / 2
        return np.linalg.norm(np.maximum(np.column_stack([q, qz]), 0.0), axis=1)

    def ray_exit(self, u: np.ndarray) -> float:
        """Distance from the center to the footprint boundary along horizontal unit vector u."""
        lu = self.local(self.xy + np.asarray(u[:2], float))[0]
        t = [self.size[k] / 2 / abs(lu[k]) for k in (0, 1) if abs(lu[k]) > 1e-9]
        return float(min(t)) if t else 0.0


@dataclass(frozen=True)
class GtRoom:
    id: str
    label: str
    polygon: np.ndarray  # (K, 2)

    @property
    def centroid(self) -> np.ndarray:
        p = self.polygon
        x, y = p[:, 0], p[:, 1]
        x1, y1 = np.roll(x, -1), np.roll(y, -1)
        cr = x * y1 - x1 * y
        a = cr.sum() / 2
        if abs(a) < 1e-12:
            return p.mean(axis=0)
        return np.array([((x + x1) * cr).sum() / (6 * a), ((y + y1) * cr).sum() / (6 * a)])

    def contains(self, xy: np.ndarray) -> bool:
        x, y = float(xy[0]), float(xy[1])
        inside, p = False, self.polygon
        for i in range(len(p)):
            (x0, y0), (x1, y1) = p[i], p[(i + 1) % len(p)]
            if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
                inside = not inside
        return inside


def read_pgm(path: Path) -> np.ndarray:
    """(rows, cols) uint8 of a P5 PGM in image order (first row = highest y)."""
    from mapg_robot.pgm import read_pgm as read_image

    return read_image(path.read_bytes(), str(path))


@dataclass
class GtScene:
    """One simulated apartment: objects, rooms and free space from its sidecar."""

    path: Path
    seed: int
    floor_z: float
    objects: list[GtObject]
    rooms: list[GtRoom]
    resolution: float
    origin: tuple[float, float]
    pgm_free: np.ndarray  # (rows, cols) bool, row 0 = lowest y
    pgm_occupied: np.ndarray
    floor_free: np.ndarray = field(init=False)  # PGM free and outside every object footprint
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        boxes = np.zeros_like(self.pgm_free)
        ys, xs = self._centers()
        for o in self.objects:
            x0, y0 = o.xy - np.linalg.norm(o.size[:2]) / 2
            x1, y1 = o.xy + np.linalg.norm(o.size[:2]) / 2
            c0, c1 = np.searchsorted(xs, [x0, x1])
            r0, r1 = np.searchsorted(ys, [y0, y1])
            if c1 <= c0 or r1 <= r0:
                continue
            gx, gy = np.meshgrid(xs[c0:c1], ys[r0:r1])
            inside = o.surface_distance(np.column_stack([gx.ravel(), gy.ravel()])) <= 0.0
            boxes[r0:r1, c0:c1] |= inside.reshape(gx.shape)
        self.box_mask = boxes
        self.floor_free = self.pgm_free & ~boxes

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, path: str | Path) -> "GtScene":
        p = Path(path)
        doc = json.loads(p.read_text())
        if not str(doc.get("schema", "")).startswith("mapg-sim-gt/"):
            raise ValueError(f"{p} is not a mapg-sim-gt sidecar")
        objs = [GtObject(o["id"], o["label"], tuple(o.get("synonyms") or ()),
                         (o.get("attributes") or {}).get("color"), np.asarray(o["center"], float),
                         np.asarray(o["size"], float), float(o.get("yaw", 0.0)), bool(o.get("has_front")),
                         o.get("room")) for o in doc["objects"]]
        rooms = [GtRoom(r["id"], r["label"], np.asarray(r["polygon"], float)) for r in doc["rooms"]]
        occ = doc["occupancy"]
        img = read_pgm(p.parent / occ["pgm"])[::-1]
        return cls(p, int(doc["seed"]), float(doc.get("floor_z", 0.0)), objs, rooms, float(occ["resolution"]),
                   (float(occ["origin"][0]), float(occ["origin"][1])), img >= 250, img <= 50)

    # ------------------------------------------------------------------ grid helpers
    def _centers(self) -> tuple[np.ndarray, np.ndarray]:
        r, c = self.pgm_free.shape
        return (self.origin[1] + (np.arange(r) + 0.5) * self.resolution,
                self.origin[0] + (np.arange(c) + 0.5) * self.resolution)

    def cell(self, xy: np.ndarray) -> tuple[int, int]:
        return (int(math.floor((xy[1] - self.origin[1]) / self.resolution)),
                int(math.floor((xy[0] - self.origin[0]) / self.resolution)))

    def center(self, rc: tuple[int, int]) -> np.ndarray:
        return np.array([self.origin[0] + (rc[1] + 0.5) * self.resolution,
                         self.origin[1] + (rc[0] + 0.5) * self.resolution])

    def inside(self, rc: tuple[int, int]) -> bool:
        return 0 <= rc[0] < self.pgm_free.shape[0] and 0 <= rc[1] < self.pgm_free.shape[1]

    def clearance(self) -> np.ndarray:
        """(rows, cols) distance (m) from each cell center to the nearest non-free cell center."""
        if "clear" not in self._cache:
            pad = np.pad(self.floor_free, 1, constant_values=False)
            self._cache["clear"] = ndimage.distance_transform_edt(pad)[1:-1, 1:-1] * self.resolution
        return self._cache["clear"]

    def clearance_at(self, xy: np.ndarray) -> float:
        rc = self.cell(xy)
        return float(self.clearance()[rc]) if self.inside(rc) else 0.0

    def components(self, min_clear: float) -> np.ndarray:
        key = ("comp", round(min_clear, 4))
        if key not in self._cache:
            self._cache[key] = ndimage.label(self.clearance() >= min_clear, structure=np.ones((3, 3), int))[0]
        return self._cache[key]

    def component_at(self, xy: np.ndarray, min_clear: float) -> int:
        rc = self.cell(xy)
        return int(self.components(min_clear)[rc]) if self.inside(rc) else 0

    # ------------------------------------------------------------------ semantics
    def object(self, oid: str) -> GtObject:
        return next(o for o in self.objects if o.id == oid)

    def matching(self, phrase: str) -> list[GtObject]:
        """Objects named by a phrase (label or synonym, case-insensitive)."""
        if "names" not in self._cache:
            idx: dict[str, list[GtObject]] = {}
            for o in self.objects:
                for n in o.names:
                    idx.setdefault(n, []).append(o)
            self._cache["names"] = idx
        return list(self._cache["names"].get(phrase.lower(), ()))

    def room(self, rid: str | None) -> GtRoom | None:
        return next((r for r in self.rooms if r.id == rid), None)

    def room_at(self, xy: np.ndarray) -> GtRoom | None:
        return next((r for r in self.rooms if r.contains(xy)), None)

    # ------------------------------------------------------------------ free space
    def goal_ok(self, xy: np.ndarray, clearance: float = 0.2) -> bool:
        """A floor-level goal: free cell, `clearance` from walls and furniture footprints."""
        return self.clearance_at(xy) >= clearance

    def free3d(self, xyz: np.ndarray, margin: float = 0.05) -> bool:
        """A 3D point inside the apartment, not in a wall, not in (or within margin of) any object box."""
        rc = self.cell(xyz)
        if not self.inside(rc) or not (self.floor_z + margin < xyz[2] < CEILING_Z - margin):
            return False
        if self.pgm_occupied[rc] and not self.box_mask[rc]:  # structure: a wall
            return False
        if not (self.pgm_free[rc] or self.box_mask[rc]):
            return False
        p = np.asarray(xyz, float)[None, :]
        return all(float(o.box_distance(p)[0]) > margin for o in self.objects)

    def line_of_sight(self, a: np.ndarray, b: np.ndarray, target: GtObject | None = None, pad: float = 0.1) -> bool:
        """The segment a -> b crosses only floor-free cells (or cells within pad of the target's box)."""
        length = float(np.linalg.norm(b[:2] - a[:2]))
        n = max(2, int(length / (0.5 * self.resolution)) + 1)
        pts = a[None, :2] + np.linspace(0, 1, n)[:, None] * (b[:2] - a[:2])[None, :]
        cells = np.floor((pts - self.origin) / self.resolution).astype(int)
        r, c = cells[:, 1], cells[:, 0]
        if (r < 0).any() or (c < 0).any() or (r >= self.pgm_free.shape[0]).any() or (c >= self.pgm_free.shape[1]).any():
            return False
        ok = self.floor_free[r, c]
        if target is not None:
            ok |= target.surface_distance(pts) <= pad
        return bool(ok.all())

    def pose_cells(self) -> np.ndarray:
        """(N, 2) centers of the cells where the robot's footprint fits (every 2nd row and column)."""
        if "cand" not in self._cache:
            rc = np.argwhere(self.clearance() >= FOOTPRINT_M + self.resolution)
            rc = rc[(rc[:, 0] % 2 == 0) & (rc[:, 1] % 2 == 0)]
            self._cache["cand"] = np.column_stack([self.origin[0] + (rc[:, 1] + 0.5) * self.resolution,
                                                   self.origin[1] + (rc[:, 0] + 0.5) * self.resolution])
        return self._cache["cand"]

    def visible_from(self, o: GtObject, d_max: float = 8.0, pad: float = 0.1) -> np.ndarray:
        """(N,) bool over pose_cells(): line of sight to o's center within d_max (cached per object)."""
        key = ("vis", o.id, d_max)
        if key not in self._cache:
            ctr = self.pose_cells()
            vis = np.zeros(len(ctr), bool)
            idx = np.flatnonzero(np.linalg.norm(ctr - o.xy, axis=1) <= d_max)
            n = int(d_max / (0.8 * self.resolution)) + 2
            t = np.linspace(0.0, 1.0, n)
            for chunk in np.array_split(idx, max(1, len(idx) // 512)):
                a = ctr[chunk]
                pts = a[:, None, :] + t[None, :, None] * (o.xy - a)[:, None, :]  # (k, n, 2)
                cells = np.floor((pts - self.origin) / self.resolution).astype(int)
                r = np.clip(cells[..., 1], 0, self.pgm_free.shape[0] - 1)
                c = np.clip(cells[..., 0], 0, self.pgm_free.shape[1] - 1)
                ok = self.floor_free[r, c]
                bad = ~ok
                ok[bad] = o.surface_distance(pts[bad]) <= pad
                vis[chunk] = ok.all(axis=1)
            self._cache[key] = vis
        return self._cache[key]

    def sample_robot_pose(self, rng: np.random.Generator, anchors: list[GtObject], d_min: float = 1.0,
                          d_max: float = 6.0, tries: int = 60, accept=None) -> tuple[float, float, float] | None:
        """A free pose (footprint clearance) with line of sight to every anchor, d_min..d_max from the
        first one's center and ≥ 0.5 m from every anchor's box; `accept(xy) -> bool` adds a condition."""
        ctr = self.pose_cells()
        a0 = anchors[0]
        d = np.linalg.norm(ctr - a0.xy, axis=1)
        ok = (d >= d_min) & (d <= d_max)
        for o in anchors:
            ok &= self.visible_from(o) & (o.surface_distance(ctr) >= 0.5)
        pool = np.flatnonzero(ok)
        if pool.size == 0:
            return None
        for _ in range(tries):
            xy = ctr[int(rng.choice(pool))]
            if accept is not None and not accept(xy):
                continue
            to = a0.xy - xy
            yaw = math.atan2(to[1], to[0]) + float(rng.uniform(-0.35, 0.35))
            return (round(float(xy[0]), 3), round(float(xy[1]), 3), round(math.atan2(math.sin(yaw), math.cos(yaw)), 4))
        return None

    def nav_pose(self, goal: np.ndarray, robot_xy: np.ndarray, narrow: bool = False) -> np.ndarray | None:
        """Reference base pose: the cell nearest the goal's floor point where the footprint fits,
        connected to the robot, in line of sight of the goal; heading toward the goal. None when
        no such cell exists within 256 candidates. `narrow`: with the robot's own narrow-passage rule
        (`grounding.goals.nav_pose`: the narrow margin's pose when the full margin's is farther from the
        goal by more than `narrow_gain_m`); the generated query sets keep the full margin's."""
        from mapg_robot.config.motion import PlannerConfig
        from mapg_robot.grounding.goals import narrow_gain_m

        cfg = PlannerConfig()
        wide = self._nav_pose_at(goal, robot_xy, cfg)
        tight_cfg, gain = cfg.narrowed(), narrow_gain_m(cfg, self.resolution)
        if not narrow or tight_cfg is None:
            return wide
        away = (lambda p: float(np.hypot(p[0] - goal[0], p[1] - goal[1])))  # noqa: E731
        if wide is not None and away(wide) <= gain:
            return wide
        tight = self._nav_pose_at(goal, robot_xy, tight_cfg)
        if tight is not None and (wide is None or away(wide) - away(tight) > gain):
            return tight
        return wide

    def _nav_pose_at(self, goal: np.ndarray, robot_xy: np.ndarray, planner_cfg) -> np.ndarray | None:
        """`nav_pose` at the margin of one planner config."""
        # Where the robot may stand: the planner's required clearance (footprint + inflation + its check
        # margin, measured to the obstacle cell's edge), + half a cell for this grid's centre-to-centre
        # distances. The robot cannot stop closer to furniture than its own safety margins allow.
        from mapg_robot.motion.costmap import required_clearance_m

        clear = required_clearance_m(FOOTPRINT_M, planner_cfg, self.resolution) + 0.5 * self.resolution
        lab = self.component_at(robot_xy, clear)
        if lab == 0:
            return None
        g = np.asarray(goal[:2], float)
        if self.component_at(g, clear) == lab:
            return np.array([g[0], g[1], 0.0])
        key = ("cells", round(clear, 9), lab)  # labels are per clearance
        if key not in self._cache:
            rc = np.argwhere(self.components(clear) == lab)
            self._cache[key] = np.column_stack([self.origin[0] + (rc[:, 1] + 0.5) * self.resolution,
                                                self.origin[1] + (rc[:, 0] + 0.5) * self.resolution])
        xy = self._cache[key]
        order = np.argsort(np.linalg.norm(xy - g, axis=1))[:256]
        pick = next((k for k in order if self._los_pose(xy[k], g)), None)
        if pick is None:
            return None
        p = xy[pick]
        return np.array([p[0], p[1], math.atan2(g[1] - p[1], g[0] - p[0])])

    def _los_pose(self, a: np.ndarray, b: np.ndarray) -> bool:
        length = float(np.linalg.norm(b - a))
        n = max(2, int(length / (0.5 * self.resolution)) + 1)
        pts = a[None, :] + np.linspace(0, 1, n)[:, None] * (b - a)[None, :]
        cells = np.floor((pts - self.origin) / self.resolution).astype(int)
        r = np.clip(cells[:, 1], 0, self.pgm_free.shape[0] - 1)
        c = np.clip(cells[:, 0], 0, self.pgm_free.shape[1] - 1)
        free = self.floor_free[r, c]
        blocked = np.flatnonzero(~free)
        return blocked.size == 0 or bool((~free[blocked[0]:]).all())


def ensure_sidecar(seed: int, cache_dir: str | Path = "cache/bench_grounding/scenes",
                   logs_dir: str | Path = "cache/logs") -> Path:
    """The sidecar of `seed`: logs_dir/s<seed>.gt.json if `mapg sim` wrote it, else written here
    from the simulator's world and route (the same files `mapg sim --seed N` writes, without the MCAP)."""
    existing = Path(logs_dir) / f"s{seed}.gt.json"
    if existing.is_file():
        return existing
    out = Path(cache_dir) / f"s{seed}.mcap"
    gt = out.with_name(f"s{seed}.gt.json")
    if gt.is_file():
        return gt
    from mapg_robot.config.app import load_config
    from mapg_robot.sim.gt import write_ground_truth
    from mapg_robot.sim.record import plan

    app = load_config(None)
    cfg = app.sim.model_copy(update={"seed": int(seed)})
    p = plan(cfg, app.robot)
    out.parent.mkdir(parents=True, exist_ok=True)
    json_path, _, _ = write_ground_truth(p.world, p.trajectory, out, cfg.start_time_s, p.duration_s)
    return json_path
