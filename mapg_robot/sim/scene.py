"""The world as triangle meshes in an open3d RaycastingScene, with per-geometry materials.

Geometry ids map to a surface kind (floor, wall, ceiling, object), a colour, a lidar
reflectivity and, for objects, the index into `World.objects`. A missed ray gets the
extra id `Scene.miss` so every lookup is a plain numpy index.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mapg_robot.sim.catalog import CEILING_COLOR, COLORS, FLOOR_COLOR, WALL_COLOR
from mapg_robot.sim.world import World

KIND_FLOOR, KIND_WALL, KIND_CEILING, KIND_OBJECT, KIND_NONE = 0, 1, 2, 3, 4

# triangles of a box with corners indexed by bits (x, y, z), outward winding
_BOX_TRIS = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                      [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]], dtype=np.uint32)


def box_mesh(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (8, 3), triangles (12, 3)) of an axis-aligned box."""
    bits = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], dtype=float)
    return lo + bits * (np.asarray(hi) - np.asarray(lo)), _BOX_TRIS.copy()


def merge(meshes: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    verts, tris, n = [], [], 0
    for v, t in meshes:
        verts.append(v)
        tris.append(t + n)
        n += len(v)
    return np.vstack(verts), np.vstack(tris)


@dataclass
class Surface:
    vertices: np.ndarray  # (V, 3) map
    triangles: np.ndarray  # (T, 3)
    kind: int
    color: tuple[float, float, float]
    object_index: int = -1


class Scene:
    """Ray casting against the world; `cast` returns hits with geometry ids as numpy arrays."""

    def __init__(self, surfaces: list[Surface], nthreads: int = 0):
        import open3d as o3d

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene(nthreads=nthreads)
        ids = []
        for s in surfaces:
            ids.append(self._scene.add_triangles(
                o3d.core.Tensor(np.ascontiguousarray(s.vertices, dtype=np.float32)),
                o3d.core.Tensor(np.ascontiguousarray(s.triangles, dtype=np.uint32))))
        if ids != list(range(len(surfaces))):
            raise RuntimeError("open3d returned unexpected geometry ids")
        self.miss = len(surfaces)
        self.kind = np.array([s.kind for s in surfaces] + [KIND_NONE], dtype=np.int64)
        self.color = np.array([s.color for s in surfaces] + [(0.0, 0.0, 0.0)], dtype=np.float32)
        self.object_index = np.array([s.object_index for s in surfaces] + [-1], dtype=np.int64)
        self.reflectivity = (0.1 + 0.8 * self.color.mean(axis=1)).astype(np.float32)

    def add(self, surface: Surface) -> int:
        """Put one more surface into the world (a box dropped in after the start); its geometry id.
        The next `cast` sees it (open3d rebuilds its BVH on the next query). Not thread-safe."""
        o3d = self._o3d
        gid = self._scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(surface.vertices, dtype=np.float32)),
                                        o3d.core.Tensor(np.ascontiguousarray(surface.triangles, dtype=np.uint32)))
        if gid != self.miss:
            raise RuntimeError("open3d returned an unexpected geometry id")
        self.miss = gid + 1
        self.kind = np.concatenate([self.kind[:-1], [surface.kind, KIND_NONE]])
        self.color = np.vstack([self.color[:-1], [surface.color], [(0.0, 0.0, 0.0)]]).astype(np.float32)
        self.object_index = np.concatenate([self.object_index[:-1], [surface.object_index, -1]])
        self.reflectivity = (0.1 + 0.8 * self.color.mean(axis=1)).astype(np.float32)
        return gid

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For rays (..., 3) + (..., 3): t_hit (...) in units of |direction| (inf = miss),
        geometry id (...) int64 (`miss` for none) and unit normals (..., 3)."""
        shape = np.broadcast_shapes(np.shape(origins), np.shape(directions))[:-1]
        rays = np.empty(shape + (6,), dtype=np.float32)
        rays[..., :3] = origins
        rays[..., 3:] = directions
        ans = self._scene.cast_rays(self._o3d.core.Tensor(rays.reshape(-1, 6)))
        t = ans["t_hit"].numpy().reshape(shape)
        gid = ans["geometry_ids"].numpy().astype(np.int64).reshape(shape)
        gid[gid == self._scene.INVALID_ID] = self.miss
        normals = ans["primitive_normals"].numpy().reshape(shape + (3,))
        return t, gid, normals


def world_surfaces(world: World) -> list[Surface]:
    """Floor, ceiling, walls, then one surface per object (object_index = its index in world.objects)."""
    x0, y0, x1, y1 = world.layout.outline
    h = world.layout.wall_height
    fz = world.floor_z
    floor = box_mesh(np.array([x0, y0, fz - 0.05]), np.array([x1, y1, fz]))
    ceiling = box_mesh(np.array([x0, y0, fz + h]), np.array([x1, y1, fz + h + 0.05]))
    walls = merge([box_mesh(np.array([w[0], w[1], fz]), np.array([w[2], w[3], fz + h])) for w in world.layout.walls])
    out = [Surface(*floor, KIND_FLOOR, FLOOR_COLOR), Surface(*ceiling, KIND_CEILING, CEILING_COLOR),
           Surface(*walls, KIND_WALL, WALL_COLOR)]
    for i, o in enumerate(world.objects):
        v, t = merge([box_mesh(b[0], b[1]) for b in o.part_boxes()])
        T = o.T_map_obj
        out.append(Surface(v @ T[:3, :3].T + T[:3, 3], t, KIND_OBJECT, COLORS[o.color], i))
    return out


def box_surface(center_xy, size, yaw: float, floor_z: float, color=(0.55, 0.5, 0.45)) -> Surface:
    """A box standing on the floor: centre (x, y) in map, size (sx, sy, sz) along its own axes, yaw (rad)."""
    sx, sy, sz = (float(v) for v in size)
    v, t = box_mesh(np.array([-sx / 2, -sy / 2, 0.0]), np.array([sx / 2, sy / 2, sz]))
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Surface(v @ R.T + np.array([center_xy[0], center_xy[1], floor_z]), t, KIND_OBJECT, tuple(color))


def build_scene(world: World, nthreads: int = 0) -> Scene:
    return Scene(world_surfaces(world), nthreads=nthreads)
