"""The simulated world: a seeded apartment layout, its furniture, and its 2D occupancy.

Deterministic: everything random comes from one numpy Generator seeded by (seed, stream).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from mapg_robot.sim.layout import Layout, generate_layout
from mapg_robot.sim.objects import SimObject
from mapg_robot.sim.occupancy import GridSpec, obb_corners, rasterize
from mapg_robot.sim.placement import Placer
from mapg_robot.sim.rng import STREAM_WORLD, stream

GRID_RESOLUTION = 0.05
FLOOR_Z = 0.0


@dataclass(frozen=True)
class World:
    seed: int
    layout: Layout
    objects: tuple[SimObject, ...]
    grid: GridSpec
    occupied: np.ndarray  # (rows, cols) bool, walls + furniture footprints
    known: np.ndarray  # (rows, cols) bool, inside the apartment's outer walls
    start_xy_yaw: tuple[float, float, float]
    floor_z: float = FLOOR_Z

    def object(self, object_id: str) -> SimObject:
        return next(o for o in self.objects if o.id == object_id)

    def category_counts(self) -> Counter:
        return Counter(o.category.key for o in self.objects)


def _start_pose(layout: Layout) -> tuple[float, float, float]:
    front = next(d for d in layout.doors if d.closed)
    room = next(r for r in front.rooms if r is not None)
    n = front.normal_into(room)
    xy = np.asarray(front.center) + 1.0 * n
    return round(float(xy[0]), 3), round(float(xy[1]), 3), float(np.arctan2(n[1], n[0]))


def obstacle_polygons(layout: Layout, objects: tuple[SimObject, ...] | list[SimObject]) -> list[np.ndarray]:
    """(4, 2) counter-clockwise map corners of every wall box and object part: what blocks the robot."""
    polys = [np.array([[w[0], w[1]], [w[2], w[1]], [w[2], w[3]], [w[0], w[3]]]) for w in layout.walls]
    for o in objects:
        polys.extend(o.part_footprints())
    return polys


def occupancy_of(layout: Layout, objects: tuple[SimObject, ...] | list[SimObject], grid: GridSpec) -> np.ndarray:
    """(rows, cols) bool: cells overlapped by a wall box or a floor-standing object part."""
    return rasterize(grid, obstacle_polygons(layout, objects))


def build_world(seed: int, footprint_radius: float = 0.44, clearance_margin: float = 0.12) -> World:
    """The apartment of `seed`: rooms, walls, doors, >= 25 objects, and its ground-truth occupancy.

    Furniture is placed so that every doorway stays reachable for a disc of radius
    `footprint_radius + clearance_margin`.
    """
    rng = stream(seed, STREAM_WORLD)
    layout = generate_layout(rng)
    grid = GridSpec.covering(layout.outline, GRID_RESOLUTION, pad=0.5)
    placer = Placer(layout, rng, grid, footprint_radius + clearance_margin)
    placer.furnish()
    objects = tuple(placer.objects)
    occupied = occupancy_of(layout, objects, grid)
    x0, y0, x1, y1 = layout.outline
    known = rasterize(grid, [obb_corners((x0 + x1) / 2, (y0 + y1) / 2, 0.0, x1 - x0 - 1e-6, y1 - y0 - 1e-6)])
    return World(seed, layout, objects, grid, occupied, known, _start_pose(layout))
