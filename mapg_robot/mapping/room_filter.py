"""Which regions of a room segmentation are rooms, given the robot's path (steps 4-5 of mapping/rooms.py).

A region holding `path_min_keyframes` keyframes (the robot was in it) is a room. One it never
entered is a room only when it is enclosed and well seen (`region_support`): at most
`unvisited_max_open_boundary` of its outline faces unknown or stray free cells (cells within
`outline_wall_tolerance_m` of a hit are wall; other rooms count as closed) and at least
`unvisited_min_solid_fraction` of its free cells are solid (`solid_free`: covered by a free disk
of `solid_radius_m`; rays through a window are thinner). Rooms then lose their thin free cells
beside unknown space, except along the path (`trim_unseen`, `path_mask`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from mapg_robot.config.mapping_maps import RoomSegmentationConfig

EIGHT = np.ones((3, 3), dtype=bool)
_PATH_MAX_STEP_M = 2.0  # keyframes farther apart are not joined into one path (a session boundary)


def disk(radius_cells: int) -> np.ndarray:
    r = np.arange(-radius_cells, radius_cells + 1)
    return (r[:, None] ** 2 + r[None, :] ** 2) <= radius_cells ** 2


def solid_free(grid: np.ndarray, resolution: float, radius_m: float) -> np.ndarray:
    """(H, W) bool: free cells covered by a disk of free cells of `radius_m` (a morphological
    opening); thin free structures such as the rays of a fan seen through a window are not."""
    r = max(1, int(round(radius_m / resolution)))
    return ndimage.binary_opening(np.asarray(grid) == 0, structure=disk(r))


def path_cells(path_xy: np.ndarray | None, resolution: float, origin: tuple[float, float],
               shape: tuple[int, int]) -> np.ndarray | None:
    """(K, 2) int (row, col) grid cells of (K, 2) map-frame positions; positions off the grid are left out."""
    if path_xy is None:
        return None
    p = np.asarray(path_xy, dtype=float).reshape(-1, 2)
    rc = np.floor((p[:, ::-1] - (float(origin[1]), float(origin[0]))) / resolution).astype(np.int64)
    ok = (rc[:, 0] >= 0) & (rc[:, 0] < shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < shape[1])
    return rc[ok]


def region_support(labels: np.ndarray, grid: np.ndarray, resolution: float, path_rc: np.ndarray,
                   config: RoomSegmentationConfig | None = None, stray: bool = False) -> dict[int, dict[str, float]]:
    """{region id: {"keyframes", "open_boundary", "solid", "room"}} for the regions (ids > 0) of
    `labels` (step 4 of mapping/rooms.py's docstring). open_boundary (share of the outline facing neither
    a wall nor another room) and solid are measured for the regions the path did not enter only
    (NaN for the others). A region found to be no room counts as open outline for the others
    (iterated until none drops out).

    `stray=True` is the lenient test of the merge step: an unvisited region is no room ("room"
    False: a stray) only when more than `stray_min_open_boundary` of its outline is open, every
    other region counting as closed (over-segmented pieces of a room border each other)."""
    cfg = config or RoomSegmentationConfig()
    g = np.asarray(grid)
    n = int(labels.max(initial=0))
    rc = np.asarray(path_rc, dtype=np.int64).reshape(-1, 2)
    visits = np.bincount(labels[rc[:, 0], rc[:, 1]], minlength=n + 1)
    boxes = ndimage.find_objects(labels)
    out = {k: {"keyframes": int(visits[k]), "open_boundary": math.nan, "solid": math.nan,
               "room": bool(visits[k] >= cfg.path_min_keyframes)}
           for k in range(1, n + 1) if boxes[k - 1] is not None}
    unvisited = [k for k, v in out.items() if not v["room"]]
    if not unvisited:
        return out
    r = max(1, int(round(cfg.solid_radius_m / resolution)))
    t_wall = int(round(cfg.outline_wall_tolerance_m / resolution))
    pad = 2 * max(r, t_wall) + 1
    lab_p = np.pad(labels, pad)  # off the grid: unknown, no region
    g_p = np.pad(g, pad, constant_values=-1)
    rings = {}
    for k in unvisited:
        sl = tuple(slice(b.start, b.stop + 2 * pad) for b in boxes[k - 1])  # the box, in padded coordinates
        m = lab_p[sl] == k
        free = g_p[sl] == 0
        n_free = int((m & free).sum())
        solid = ndimage.binary_opening(free, structure=disk(r))
        out[k]["solid"] = float((m & free & solid).sum() / n_free) if n_free else 0.0
        wall = g_p[sl] >= 50
        if t_wall:
            wall = ndimage.binary_dilation(wall, structure=disk(t_wall))
        ring = ndimage.binary_dilation(m, structure=EIGHT) & ~m
        rings[k] = (lab_p[sl][ring], wall[ring])
    is_room = np.zeros(n + 1, dtype=bool)
    is_room[[k for k in out if k not in rings]] = True
    is_room[unvisited] = True  # candidates until their outline says otherwise
    changed = True
    while changed:
        changed = False
        for k in unvisited:
            if not is_room[k]:
                continue
            lab_ring, wall = rings[k]
            closed = ((lab_ring > 0) if stray else is_room[lab_ring]) | wall
            v = out[k]
            v["open_boundary"] = float(1.0 - closed.mean()) if closed.size else 1.0
            if stray:
                no_room = v["open_boundary"] > cfg.stray_min_open_boundary
            else:
                no_room = (v["open_boundary"] > cfg.unvisited_max_open_boundary
                           or v["solid"] < cfg.unvisited_min_solid_fraction)
            if no_room:
                is_room[k] = False
                changed = not stray
    for k in unvisited:
        out[k]["room"] = bool(is_room[k])
    return out


def path_mask(path_rc: np.ndarray, shape: tuple[int, int], radius_cells: float,
              max_step_cells: float = math.inf) -> np.ndarray:
    """(H, W) bool: cells within `radius_cells` of the polyline through `path_rc` (consecutive
    positions farther apart than `max_step_cells`, e.g. a session boundary, are not joined)."""
    rc = np.asarray(path_rc, dtype=float).reshape(-1, 2)
    pts = [rc]
    if len(rc) > 1:
        a, b = rc[:-1], rc[1:]
        length = np.hypot(*(b - a).T)
        for p, q, n in zip(a[length <= max_step_cells], b[length <= max_step_cells],
                           np.ceil(2 * length[length <= max_step_cells]).astype(int)):
            if n > 1:
                pts.append(p + (q - p) * np.linspace(0, 1, n + 1)[:, None])
    cells = np.rint(np.concatenate(pts)).astype(np.int64)
    ok = (cells[:, 0] >= 0) & (cells[:, 0] < shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < shape[1])
    mask = np.zeros(shape, dtype=bool)
    mask[cells[ok, 0], cells[ok, 1]] = True
    if radius_cells >= 1 and mask.any():
        mask = ndimage.distance_transform_edt(~mask) <= radius_cells
    return mask


def trim_unseen(labels: np.ndarray, g: np.ndarray, resolution: float, cfg: RoomSegmentationConfig,
                 path_rc: np.ndarray) -> np.ndarray:
    """Step 5 of mapping/rooms.py's docstring: rooms lose their thin free cells beside unknown space (rays
    through a window or an open door that the watershed flooded), except along the robot's path.
    Thin free space between walls and furniture stays."""
    if labels.max() == 0:
        return labels
    strip = path_mask(path_rc, labels.shape, cfg.solid_radius_m / resolution, _PATH_MAX_STEP_M / resolution)
    thin = (g == 0) & ~solid_free(g, resolution, cfg.solid_radius_m) & ~strip
    thin &= ndimage.binary_dilation(g < 0, structure=EIGHT)
    return np.where(thin, 0, labels).astype(np.int32)
