"""Free space Ω_free for the Spatial Agent: an occupancy grid plus object boxes with heights.

Grid convention (nav_msgs/OccupancyGrid): row 0 is the lowest y; cell (i, j) covers
[origin + (j, i)·res, origin + (j + 1, i + 1)·res). Sources:
- a ROS occupancy grid (int8: −1 unknown, 0..100 occupancy) — `from_occupancy`;
- a Nav2 map_server PGM (254 free, 0 occupied, 205 unknown; first image row = highest y) —
  `from_pgm`, or the scene graph's `occupancy` reference — `for_graph`;
- no occupancy (Hydra exports): free = inside a room polygon and outside object footprints —
  `from_rooms`.
Floor-level free space (`free`) excludes every blocking object's footprint (cell center
inside the box); the footprint counts as known (what is there is the object, even where the
grid never observed the floor), so the air above a box is free at its height. 3D free space at a height z (`free3d`) keeps cells above or below object
boxes; cells occupied in the grid but not explained by any object count as structure
(walls) at every height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.grounding.kernels import AnchorGeom, box_inside
from mapg_robot.scenegraph import geometry as geo
from mapg_robot.scenegraph.model import SceneGraph

if TYPE_CHECKING:
    from mapg_robot.config.motion import PlannerConfig
    from mapg_robot.motion.costmap import Costmap

#: Labels whose boxes never block the floor (flat, openable or wall-mounted things).
NON_BLOCKING = frozenset({"door", "doorway", "window", "rug", "carpet", "mat", "curtain", "picture", "painting",
                          "mirror", "poster", "floor", "ceiling", "wall", "light", "ceiling light"})


class FreeSpaceError(MapgError):
    """Occupancy data that cannot be used as free space."""


def _read_pgm(data: bytes) -> np.ndarray:
    """(rows, cols) uint8 of a binary (P5) or ASCII (P2) 8-bit PGM, row 0 = highest y (image order)."""
    from mapg_robot.pgm import PgmError, read_pgm

    try:
        return read_pgm(data, "the occupancy image")
    except PgmError as e:
        raise FreeSpaceError(str(e)) from None


@dataclass
class FreeSpace:
    """Where a goal may be. `free`: floor-level free cells; `known`; `structure`: walls (all heights)."""

    origin: tuple[float, float]
    resolution: float
    free: np.ndarray  # (rows, cols) bool
    known: np.ndarray  # (rows, cols) bool
    structure: np.ndarray  # (rows, cols) bool
    boxes: list[AnchorGeom] = field(default_factory=list)
    floor_z: float = 0.0
    source: str = ""
    # where the base may drive through (`components`): the grid's own free cells, object boxes included
    # where the grid saw the floor free (the planner plans on the grid; a box is a goal rule: an L-shaped
    # sofa's box covers floor its L leaves open, a box mapped too large or in the air closes a doorway);
    # None without a grid (free space from room polygons): `free`
    passable: np.ndarray | None = None
    _cache: dict = field(default_factory=dict, repr=False)

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_masks(cls, origin: tuple[float, float], resolution: float, occupied: np.ndarray, known: np.ndarray,
                   objects: Iterable[AnchorGeom] = (), floor_z: float = 0.0, block_height_m: float = 2.0,
                   source: str = "", sensed: bool = True) -> "FreeSpace":
        """`sensed`: the masks are a sensor's grid, whose free cells are `passable` whatever boxes lie over
        them; without one (room polygons, a scene graph's places, open space) the boxes block (passable None)."""
        occupied = np.asarray(occupied, bool)
        known = np.asarray(known, bool)
        if occupied.shape != known.shape or occupied.ndim != 2 or occupied.size == 0:
            raise FreeSpaceError("occupancy masks must be two non-empty arrays of the same shape")
        if not resolution > 0:
            raise FreeSpaceError(f"occupancy resolution must be positive, got {resolution}")
        boxes = [a for a in objects if a.kind == "object" and a.label.lower() not in NON_BLOCKING
                 and a.z_min - floor_z < block_height_m]
        fs = cls((float(origin[0]), float(origin[1])), float(resolution), np.zeros_like(occupied), known,
                 np.zeros_like(occupied), boxes, float(floor_z), source)
        footprint = fs.footprints()
        explained = np.zeros_like(occupied)
        for a in boxes:
            sl, x, y = fs._block_of(a, pad=2.0 * resolution)
            if sl is None:
                continue
            explained[sl] |= box_inside(x, y, a, inset=-1.5 * resolution)
        fs.structure = occupied & ~explained
        fs.free = known & ~occupied & ~footprint
        fs.passable = known & ~occupied if sensed else None
        # a box's footprint is known space (the object is there) even where the grid never saw the
        # floor (under a bathtub, a bed): so the air above a mapped object is free at its height
        fs.known = known | footprint
        return fs

    @classmethod
    def from_occupancy(cls, data: np.ndarray, resolution: float, origin: tuple[float, float],
                       objects: Iterable[AnchorGeom] = (), occupied_thresh: int = 65, free_thresh: int = 25,
                       **kw) -> "FreeSpace":
        """From a ROS OccupancyGrid array (int8, row 0 = lowest y): −1 unknown, ≥ occupied_thresh occupied."""
        d = np.asarray(data).astype(np.int16)
        occupied = d >= occupied_thresh
        known = (d >= 0) & ((d <= free_thresh) | occupied)
        return cls.from_masks(origin, resolution, occupied, known, objects, source="occupancy grid", **kw)

    @classmethod
    def from_pgm(cls, path: str | Path, resolution: float, origin: tuple[float, float],
                 objects: Iterable[AnchorGeom] = (), negate: bool = False, occupied_thresh: float = 0.65,
                 free_thresh: float = 0.25, **kw) -> "FreeSpace":
        """From a Nav2 map_server image (trinary or scale): p = (255 − v)/255 (negate: v/255)."""
        p = Path(path)
        try:
            img = _read_pgm(p.read_bytes())[::-1]  # row 0 = lowest y
        except OSError as e:
            raise FreeSpaceError(f"cannot read the occupancy image {p}: {e.strerror or e}") from None
        except (ValueError, IndexError):
            raise FreeSpaceError(f"the occupancy image {p} is not a valid PGM") from None
        occ_p = img / 255.0 if negate else (255.0 - img) / 255.0
        occupied = occ_p > occupied_thresh
        known = occupied | (occ_p < free_thresh)
        return cls.from_masks(origin, resolution, occupied, known, objects, source=str(p), **kw)

    @classmethod
    def from_rooms(cls, graph: SceneGraph, resolution: float = 0.05, front_confidence_min: float = 0.5,
                   margin_m: float = 0.5, **kw) -> "FreeSpace":
        """Without occupancy (Hydra): free = inside a room polygon, outside object footprints.

        Without rooms: the objects' bounding box plus 2 m, all known."""
        objs = [AnchorGeom.from_object(o, front_confidence_min) for o in graph.objects.values()]
        polys = [r.polygon for r in graph.rooms.values()]
        pts = np.vstack(polys) if polys else (np.vstack([a.polygon for a in objs]) if objs else None)
        if pts is None:
            raise FreeSpaceError("the scene graph has no occupancy, no rooms and no objects to derive free space from")
        pad = margin_m if polys else 2.0
        lo = np.floor((pts.min(axis=0) - pad) / resolution) * resolution
        hi = pts.max(axis=0) + pad
        shape = (int(np.ceil((hi[1] - lo[1]) / resolution)), int(np.ceil((hi[0] - lo[0]) / resolution)))
        xs = lo[0] + (np.arange(shape[1]) + 0.5) * resolution
        ys = lo[1] + (np.arange(shape[0]) + 0.5) * resolution
        if polys:
            X, Y = np.meshgrid(xs, ys)
            pts_xy = np.column_stack([X.ravel(), Y.ravel()])
            known = np.zeros(X.size, bool)
            for poly in polys:
                known |= geo.polygon_contains_xy(poly, pts_xy)
            known = known.reshape(shape)
        else:
            known = np.ones(shape, bool)
        return cls.from_masks((float(lo[0]), float(lo[1])), resolution, np.zeros(shape, bool), known, objs,
                              floor_z=graph.floor_z, source="rooms" if polys else "object bounds", sensed=False, **kw)

    @classmethod
    def for_graph(cls, graph: SceneGraph, base_dir: str | Path | None = None, resolution: float = 0.05,
                  front_confidence_min: float = 0.5, block_height_m: float = 2.0) -> "FreeSpace":
        """The graph's occupancy PGM (relative to base_dir, else to metadata["source_path"]) or its rooms."""
        objs = [AnchorGeom.from_object(o, front_confidence_min) for o in graph.objects.values()]
        occ = graph.occupancy
        if occ is not None:
            if base_dir is None and graph.metadata.get("source_path"):
                base_dir = Path(str(graph.metadata["source_path"])).parent
            path = Path(occ.pgm) if Path(occ.pgm).is_absolute() else Path(base_dir or ".") / occ.pgm
            if path.is_file():
                return cls.from_pgm(path, occ.resolution, occ.origin_xy, objs, floor_z=graph.floor_z,
                                    block_height_m=block_height_m)
        return cls.from_rooms(graph, resolution, front_confidence_min, block_height_m=block_height_m)

    def footprints(self) -> np.ndarray:
        """(rows, cols) bool: cells whose center lies inside a blocking object's box (cached)."""
        if "footprints" not in self._cache:
            out = np.zeros(self.free.shape, bool)
            for a in self.boxes:
                sl, x, y = self._block_of(a, pad=2.0 * self.resolution)
                if sl is not None:
                    out[sl] |= box_inside(x, y, a)
            self._cache["footprints"] = out
        return self._cache["footprints"]

    # ---------------------------------------------------------------- geometry helpers
    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape  # type: ignore[return-value]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) of the grid."""
        r, c = self.shape
        ox, oy, res = self.origin[0], self.origin[1], self.resolution
        return (ox, ox + c * res, oy, oy + r * res)

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        res = self.resolution
        return int(math.floor((y - self.origin[1]) / res)), int(math.floor((x - self.origin[0]) / res))

    def center_of(self, row: int, col: int) -> tuple[float, float]:
        return (self.origin[0] + (col + 0.5) * self.resolution, self.origin[1] + (row + 0.5) * self.resolution)

    def in_grid(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]

    def _block_of(self, a: AnchorGeom, pad: float) -> tuple[tuple[slice, slice] | None, np.ndarray, np.ndarray]:
        x0, x1, y0, y1 = a.bounds_xy()
        r0, c0 = self.cell_of(x0 - pad, y0 - pad)
        r1, c1 = self.cell_of(x1 + pad, y1 + pad)
        r0, c0 = max(r0, 0), max(c0, 0)
        r1, c1 = min(r1, self.shape[0] - 1), min(c1, self.shape[1] - 1)
        if r1 < r0 or c1 < c0:
            return None, np.empty(0), np.empty(0)
        xs = self.origin[0] + (np.arange(c0, c1 + 1) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(r0, r1 + 1) + 0.5) * self.resolution
        return (slice(r0, r1 + 1), slice(c0, c1 + 1)), xs[None, :], ys[:, None]

    def lookup(self, grid: np.ndarray, xs: np.ndarray, ys: np.ndarray, fill: bool = False) -> np.ndarray:
        """(len(ys), len(xs)) values of a grid-shaped array at points (nearest cell); `fill` outside."""
        cols = np.floor((np.asarray(xs) - self.origin[0]) / self.resolution).astype(np.int64)
        rows = np.floor((np.asarray(ys) - self.origin[1]) / self.resolution).astype(np.int64)
        ok_c = (cols >= 0) & (cols < self.shape[1])
        ok_r = (rows >= 0) & (rows < self.shape[0])
        out = np.full((rows.size, cols.size), fill, dtype=grid.dtype)
        if not ok_c.any() or not ok_r.any():
            return out
        rc, cc = rows[ok_r], cols[ok_c]
        if np.all(np.diff(rc) == 1) and np.all(np.diff(cc) == 1):  # aligned window: a slice
            block = grid[rc[0]:rc[-1] + 1, cc[0]:cc[-1] + 1]
            if rc.size == rows.size and cc.size == cols.size:  # all inside the grid: the slice itself
                return block.astype(grid.dtype, copy=True)
            ir, ic = np.flatnonzero(ok_r), np.flatnonzero(ok_c)
            if ir[-1] - ir[0] + 1 == ir.size and ic[-1] - ic[0] + 1 == ic.size:  # partly outside: into a
                out[ir[0]:ir[-1] + 1, ic[0]:ic[-1] + 1] = block  # slice of `out` (boolean ix_ cost 0.2 ms)
                return out
        else:
            block = grid[np.ix_(rc, cc)]
        out[np.ix_(ok_r, ok_c)] = block
        return out

    # ---------------------------------------------------------------- queries
    def free2d(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Floor-level free cells of the window (xs, ys are cell-center coordinates)."""
        return self.lookup(self.free, xs, ys, False)

    def free3d(self, xs: np.ndarray, ys: np.ndarray, z: float, exempt: Iterable[str] = ()) -> np.ndarray:
        """Free at height z: known, not structure, not inside a (non-exempt) object box at z."""
        ok = self.lookup(self.known & ~self.structure, xs, ys, False)
        ex = set(exempt)
        x, y = np.asarray(xs)[None, :], np.asarray(ys)[:, None]
        wx0, wx1, wy0, wy1 = float(np.min(xs)), float(np.max(xs)), float(np.min(ys)), float(np.max(ys))
        for a in self.boxes:
            if a.id in ex or not (a.z_min - 0.02 < z < a.z_max):
                continue
            bx0, bx1, by0, by1 = a.bounds_xy()
            if bx1 < wx0 or bx0 > wx1 or by1 < wy0 or by0 > wy1:
                continue
            ok &= ~box_inside(x, y, a)
        return ok

    def is_free_xy(self, x: float, y: float) -> bool:
        r, c = self.cell_of(x, y)
        return self.in_grid(r, c) and bool(self.free[r, c])

    def costmap(self) -> "Costmap":
        """The floor-level free space as a planner `Costmap` (free cells FREE, all others blocking), cached.

        Its clearance is the project's one convention (`motion.costmap`: distance to the nearest
        non-free cell's edge, bilinear between cell centres), so nav poses chosen on it are valid
        planner states on the occupancy grid it came from (whose free cells are a superset)."""
        if "costmap" not in self._cache:
            from mapg_robot.motion.costmap import FREE, OCCUPIED, Costmap

            cells = np.where(self.free, FREE, OCCUPIED).astype(np.uint8)
            self._cache["costmap"] = Costmap(cells, self.resolution, self.origin)
        return self._cache["costmap"]

    def passable_costmap(self) -> "Costmap":
        """`passable` (else `free`) as a planner Costmap: the planner's view of where the base can drive, cached."""
        if self.passable is None:
            return self.costmap()
        if "passable_costmap" not in self._cache:
            from mapg_robot.motion.costmap import FREE, OCCUPIED, Costmap

            cells = np.where(self.passable, FREE, OCCUPIED).astype(np.uint8)
            self._cache["passable_costmap"] = Costmap(cells, self.resolution, self.origin)
        return self._cache["passable_costmap"]

    def clearance(self) -> np.ndarray:
        """(rows, cols) distance (m) from each cell center to the nearest non-free cell's edge (cached).

        Everything outside the grid counts as non-free (see `motion.costmap.clearance_grid_m`)."""
        return self.costmap().clearance_grid

    def required_clearance(self, footprint_radius: float, planner_cfg: "PlannerConfig | None" = None) -> float:
        """Clearance (m) a base pose of this footprint needs here: `motion.costmap.required_clearance_m`
        (footprint + planner inflation + the planner's state-check margin at this resolution)."""
        from mapg_robot.motion.costmap import required_clearance_m

        return required_clearance_m(footprint_radius, planner_cfg, self.resolution)

    def reachable_mask(self, radius: float, planner_cfg: "PlannerConfig | None" = None) -> np.ndarray:
        """Cells whose center is a valid planner state for a base of footprint `radius` (cached)."""
        return self.components(radius, planner_cfg)[0] > 0

    def components(self, radius: float, planner_cfg: "PlannerConfig | None" = None) -> tuple[np.ndarray, int]:
        """8-connected components (labels, count) of the cell centres where a base of footprint
        `radius` can drive with the planner's margins (`required_clearance`) in `passable`, cached.
        A pose must also be valid in `free` (clearance() >= the need) to stand there."""
        need = self.required_clearance(radius, planner_cfg)
        key = ("labels", round(need, 9))
        if key not in self._cache:
            labels = self.passable_costmap().components(need)
            self._cache[key] = (labels, int(labels.max()))
        return self._cache[key]


def stacked_objects(graph: SceneGraph, oid: str, up: bool, tol: float = 0.05) -> set[str]:
    """Objects resting on `oid` (up) or supporting it (down), transitively: "on" edges plus box contact."""
    out: set[str] = set()
    todo = [oid]
    while todo:
        cur = graph.objects[todo.pop()]
        for e in graph.edges:
            if e.relation == "on" and (e.target if up else e.source) == cur.id:
                nxt = e.source if up else e.target
                if nxt in graph.objects and nxt not in out and nxt != oid:
                    out.add(nxt)
                    todo.append(nxt)
        for o in graph.objects.values():
            if o.id in out or o.id == oid or o.id == cur.id:
                continue
            touching = abs(o.z_min - cur.z_max) <= tol if up else abs(o.z_max - cur.z_min) <= tol
            if touching and (o.contains_xy(cur.center[None, :2])[0] or cur.contains_xy(o.center[None, :2])[0]):
                out.add(o.id)
                todo.append(o.id)
    return out
