"""Free space from the scene graph itself, for graphs without an occupancy grid (Hydra exports).

Used by `sources.load_source` before the open-space fallback; the first source that applies:
1. 2D places with boundaries (Hydra mesh places, `SceneGraph.places`): inside a boundary is floor
   the camera saw (known, free), and so are cracks narrower than 2 x `PLACE_GAP_M` between places;
   3D places add their free discs (position, `radius`); everything else is unknown — not blocked
   (grounding says "in space the map has not seen").
2. A triangle mesh next to the graph (`mesh.ply` in the folder of the JSON, read with Open3D), also
   combined with 1: points on upward-facing triangles within `FLOOR_TOL_M` of the floor are free;
   points of any triangle between `FLOOR_STEP_M` and `block_height_m` above the floor are occupied
   (walls, furniture); cells with neither are unknown. The floor is the up-facing height with the
   most area near the graph's floor_z. A Hydra y-up graph's mesh is turned like the graph.
3. Places without boundaries (3D places only): inside the convex hull of their discs and of the
   room polygons is known and free.
Object boxes block in every case (`FreeSpace.from_masks`). `graph_freespace` returns None when the
graph has no places and no mesh is next to it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.kernels import AnchorGeom
from mapg_robot.grounding.raster import polygon_cells
from mapg_robot.gridops import binary_closing
from mapg_robot.scenegraph import geometry as geo
from mapg_robot.scenegraph.model import SceneGraph

MESH_NAME = "mesh.ply"
FLOOR_TOL_M = 0.08  # a mesh point this close to the floor height (on an up-facing triangle) is floor
FLOOR_STEP_M = 0.12  # a mesh point higher than this above the floor is an obstacle (up to block_height_m)
UP_COS = math.cos(math.radians(25.0))  # "facing up": normal within 25 deg of +z
PAD_M = 1.0  # grid margin around everything the graph holds
#: Cracks between neighbouring places narrower than twice this are floor too: Hydra cuts a region's
#: mesh vertices into places and outlines each, so adjacent boundaries leave a vertex spacing between them.
PLACE_GAP_M = 0.15


def rasterize(polygons: list[np.ndarray], origin: tuple[float, float], res: float,
              shape: tuple[int, int]) -> np.ndarray:
    """(rows, cols) bool: cells whose center lies inside any of the polygons (map xy)."""
    out = np.zeros(shape, bool)
    for poly in polygons:
        p = np.asarray(poly, float)
        rr, cc = polygon_cells((p[:, 1] - origin[1]) / res - 0.5, (p[:, 0] - origin[0]) / res - 0.5, shape)
        out[rr, cc] = True
        pr = np.round((p[:, 1] - origin[1]) / res - 0.5).astype(int)  # tiny polygons: at least their corners
        pc = np.round((p[:, 0] - origin[0]) / res - 0.5).astype(int)
        ok = (pr >= 0) & (pr < shape[0]) & (pc >= 0) & (pc < shape[1])
        out[pr[ok], pc[ok]] = True
    return out


def _disc(center: np.ndarray, r: float, n: int = 16) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack([center[0] + r * np.cos(a), center[1] + r * np.sin(a)])


def mesh_path(graph: SceneGraph, base_dir: str | Path | None) -> Path | None:
    """`mesh.ply` next to the graph's file (base_dir, else metadata["source_path"]'s folder), if there is one."""
    if base_dir is None and graph.metadata.get("source_path"):
        base_dir = Path(str(graph.metadata["source_path"])).parent
    p = None if base_dir is None else Path(base_dir) / MESH_NAME
    return p if p is not None and p.is_file() else None


def read_mesh(path: Path, up_axis: str = "z") -> tuple[np.ndarray, np.ndarray]:
    """(V (N, 3) in map, F (M, 3) vertex indices) of a PLY triangle mesh; ValueError when unusable."""
    import open3d as o3d

    m = o3d.io.read_triangle_mesh(str(path))
    V, F = np.asarray(m.vertices, float), np.asarray(m.triangles, np.int64)
    if len(V) == 0 or len(F) == 0:
        raise ValueError(f"{path} has no triangles")
    if not np.all(np.isfinite(V)) or F.min() < 0 or F.max() >= len(V):
        raise ValueError(f"{path} has non-finite vertices or bad triangle indices")
    if up_axis == "y":
        from mapg_robot.scenegraph.hydra import R_ZUP_FROM_YUP

        V = V @ R_ZUP_FROM_YUP.T
    return V, F


def _samples(V: np.ndarray, F: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points on every triangle, at most `step` apart (barycentric grid), and the triangle of each."""
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    edge = np.max(np.stack([np.linalg.norm(B - A, axis=1), np.linalg.norm(C - B, axis=1),
                            np.linalg.norm(A - C, axis=1)]), axis=0)
    k = np.clip(np.ceil(edge / step), 1, 400).astype(int)
    pts, tri = [], []
    for n in np.unique(k):
        idx = np.nonzero(k == n)[0]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        u, v = (i[keep] / n)[None, :, None], (j[keep] / n)[None, :, None]
        a, b, c = A[idx][:, None, :], B[idx][:, None, :], C[idx][:, None, :]
        p = a + u * (b - a) + v * (c - a)
        pts.append(p.reshape(-1, 3))
        tri.append(np.repeat(idx, keep.sum()))
    return np.vstack(pts), np.concatenate(tri)


def mesh_masks(V: np.ndarray, F: np.ndarray, floor_hint: float, block_height: float, origin: tuple[float, float],
               res: float, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, float]:
    """(free, occupied, floor z) cell masks of a mesh (see the module docstring)."""
    A, B, C = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    n = np.cross(B - A, C - A)
    area = 0.5 * np.linalg.norm(n, axis=1)
    up = n[:, 2] / np.maximum(2.0 * area, 1e-12) >= UP_COS
    zc = (A[:, 2] + B[:, 2] + C[:, 2]) / 3.0
    floor = floor_hint
    if up.any():  # the up-facing height with the most area, within 0.5 m of the graph's floor if any is
        near = up & (np.abs(zc - floor_hint) <= 0.5)
        sel = near if near.any() else up
        bins = np.floor(zc[sel] / 0.05).astype(int)
        ub, inv = np.unique(bins, return_inverse=True)
        w = np.bincount(inv, weights=area[sel])
        floor = float(np.median(zc[sel][inv == int(np.argmax(w))]))
    P, T = _samples(V, F, 0.5 * res)
    rows = np.floor((P[:, 1] - origin[1]) / res).astype(int)
    cols = np.floor((P[:, 0] - origin[0]) / res).astype(int)
    ok = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    h = P[:, 2] - floor
    is_floor = ok & up[T] & (np.abs(h) <= FLOOR_TOL_M)
    is_obst = ok & (h > FLOOR_STEP_M) & (h < block_height)
    free, occ = np.zeros(shape, bool), np.zeros(shape, bool)
    free[rows[is_floor], cols[is_floor]] = True
    occ[rows[is_obst], cols[is_obst]] = True
    return free & ~occ, occ, floor


def graph_freespace(graph: SceneGraph, base_dir: str | Path | None, resolution: float, block_height_m: float,
                    front_confidence_min: float, notes: list[str]) -> FreeSpace | None:
    """The free space the graph holds (module docstring), or None when it holds none."""
    boundaries = [p.boundary for p in graph.places.values() if p.boundary is not None]
    discs = [_disc(p.position, p.radius) if p.radius > 0 else p.position[None, :2] for p in graph.places.values()
             if p.boundary is None]
    mpath = mesh_path(graph, base_dir)
    mesh = None
    if mpath is not None:
        try:
            mesh = read_mesh(mpath, str(graph.metadata.get("up_axis", "z")))
        except (ValueError, RuntimeError, OSError) as e:
            notes.append(f"{mpath} not used: {e}")
    if not boundaries and mesh is None and not discs:
        return None
    objs = [AnchorGeom.from_object(o, front_confidence_min) for o in graph.objects.values()]
    rooms = [r.polygon for r in graph.rooms.values()]
    pts = [np.vstack(boundaries + discs + rooms + [a.polygon for a in objs])]
    if mesh is not None:
        keep = mesh[0][:, 2] < graph.floor_z + block_height_m
        pts.append(mesh[0][keep, :2] if keep.any() else mesh[0][:, :2])
    allp = np.vstack(pts)
    res = resolution
    lo = np.floor((allp.min(axis=0) - PAD_M) / res) * res
    hi = allp.max(axis=0) + PAD_M
    shape = (int(np.ceil((hi[1] - lo[1]) / res)), int(np.ceil((hi[0] - lo[0]) / res)))
    origin = (float(lo[0]), float(lo[1]))
    free, occ, used = np.zeros(shape, bool), np.zeros(shape, bool), []
    floor_z = graph.floor_z
    if boundaries:
        places = rasterize(boundaries + [d for d in discs if len(d) >= 3], origin, res, shape)
        n = int(math.ceil(PLACE_GAP_M / res))
        yy, xx = np.mgrid[-n:n + 1, -n:n + 1]
        free |= binary_closing(places, xx * xx + yy * yy <= n * n) | places
        used.append(f"{len(boundaries)} 2D places")
    if mesh is not None:
        mfree, occ, floor_z = mesh_masks(*mesh, graph.floor_z, block_height_m, origin, res, shape)
        free |= mfree
        used.append(f"the mesh {mpath.name} (floor at z={floor_z:.2f})")
    if not used:  # 3D places only: the hull of their free discs (and the rooms)
        hull = geo.convex_hull_xy(np.vstack(discs + rooms))
        if hull is None:
            return None
        free = rasterize([hull], origin, res, shape)
        used.append(f"the hull of {len(discs)} places")
    fs = FreeSpace.from_masks(origin, res, occ, free | occ, objs, floor_z=floor_z, block_height_m=block_height_m,
                              source="scene graph: " + " and ".join(used) + " (no occupancy grid)", sensed=False)
    notes.append(f"free space from {' and '.join(used)}; the rest is unknown")
    return fs


__all__ = ["MESH_NAME", "graph_freespace", "mesh_masks", "mesh_path", "rasterize", "read_mesh"]
