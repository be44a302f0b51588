"""Rooms from the free space of a 2D occupancy grid, and room labels from the objects in them.

Segmentation (`segment_room_labels`), on an (H, W) int8 grid in ROS semantics (row 0 = lowest y):
1. floor = free cells plus free-standing furniture and unseen pockets: compact non-free
   blobs (occupied or unknown) up to `furniture_max_area_m2` away from the grid border; blobs
   with long thin parts are wall pieces and stay (floor_mask).
2. distance transform of the floor (clearance to the nearest wall, m); watershed seeds are its
   local maxima at least `peak_min_distance_m` apart with `peak_min_clearance_m` clearance;
   watershed of -clearance over the floor gives an over-segmentation.
3. merging: neighbours A, B are joined while the widest opening between them (max clearance
   on their shared boundary, w) is not a door: w >= door_ratio * min(peak A, peak B), or
   2 w > door_max_width_m, or only w >= constriction_ratio * min(peak A, peak B) when the
   opening is no gap in a wall line (`door_like`: e.g. furniture narrowing a corridor).
   Regions under `min_room_area_m2` join the neighbour with the widest opening, isolated ones
   are dropped.
4. with the robot's path (keyframe positions, `path_xy` / `path_cells`) only supported free
   space makes rooms (`region_support`). A region holding `path_min_keyframes` keyframes (the
   robot was in it) is a room. One it never entered is a room only when it is enclosed and well
   seen: at most `unvisited_max_open_boundary` of its outline faces unknown or stray free cells
   (cells within `outline_wall_tolerance_m` of a hit are wall; other rooms count as closed: the
   door it was seen through) and at least `unvisited_min_solid_fraction` of its free cells are
   solid (covered by a free disk of `solid_radius_m`; rays through a window are thinner). Free
   space seen through a window or an open door (outside, a courtyard, a room glimpsed from its
   doorway) is bounded by unknown space and is no room; a fully walled room seen through its
   open door is. In step 3, stray regions (unvisited, more than `stray_min_open_boundary` of
   the outline open, e.g. the free space just beyond a window) join no room.
5. with the path, rooms lose their thin free cells beside unknown space (rays the watershed
   flooded through a window), except along the path. Without a path steps 4-5 do nothing.
`segment_rooms` turns the regions into RoomNodes (ids "room_0"..., label "room"), polygons from
the region contours (skimage find_contours + approximate_polygon) in `map` metres.
`label_rooms` names rooms from the objects assigned to them (fridge -> kitchen, bed ->
bedroom ...; long narrow rooms without hints -> hallway).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from mapg_robot.config.mapping_maps import RoomSegmentationConfig
from mapg_robot.scenegraph.geometry import polygon_area
from mapg_robot.scenegraph.model import RoomNode, SceneGraph
from mapg_robot.scenegraph.validate import normalize_label

_EIGHT = np.ones((3, 3), dtype=bool)
_PATH_MAX_STEP_M = 2.0  # keyframes farther apart are not joined into one path (a session boundary)

#: room label -> {object name: vote}; names are matched against an object's label and synonyms.
ROOM_HINTS: dict[str, dict[str, float]] = {
    "kitchen": {"fridge": 2, "refrigerator": 2, "oven": 2, "stove": 2, "microwave": 1.5, "dishwasher": 2,
                "kitchen island": 2, "counter": 1.5, "bar stool": 1, "dining table": 0.5, "sink": 0.5},
    "bedroom": {"bed": 3, "nightstand": 2, "wardrobe": 1.5, "dresser": 1.5, "table lamp": 0.5},
    "bathroom": {"toilet": 3, "bathtub": 3, "shower": 3, "washing machine": 1, "sink": 0.7, "mirror": 0.5},
    "living room": {"sofa": 2, "couch": 2, "l shaped sofa": 2, "2 seater sofa": 1.5, "tv": 1.5,
                    "tv stand": 1.5, "coffee table": 1.5, "armchair": 1, "piano": 1},
    "office": {"desk": 2, "office chair": 2, "monitor": 1.5, "computer": 1.5, "bookshelf": 0.5, "printer": 1},
    "hallway": {"shoe rack": 2, "coat rack": 2, "bicycle": 1},
}
#: a room needs this much hint weight for a semantic label
ROOM_HINT_MIN = 1.5


def _disk(radius_cells: int) -> np.ndarray:
    r = np.arange(-radius_cells, radius_cells + 1)
    return (r[:, None] ** 2 + r[None, :] ** 2) <= radius_cells ** 2


def _touching_border(labels: np.ndarray) -> np.ndarray:
    return np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))


def floor_mask(grid: np.ndarray, resolution: float, cfg: RoomSegmentationConfig) -> np.ndarray:
    """(H, W) bool: free cells plus free-standing furniture (see the module docstring).

    A connected non-free blob (occupied or unknown cells, 8-connected) is furniture, or an
    unseen pocket, when it is at most `furniture_max_area_m2`, does not touch the grid border,
    and is compact: its thin cells (those a morphological opening of `wall_max_thickness_m`
    removes) lie within `outline_margin_m` of its thick part, except for at most
    `wall_min_length_m` of them. A blob with more thin cells is a wall piece and stays.
    Tiny specks (chair legs) are floor too."""
    g = np.asarray(grid)
    free = g == 0
    nonfree = ~free
    blobs, n = ndimage.label(nonfree, structure=_EIGHT)
    if n == 0:
        return free
    idx = np.arange(n + 1)
    res2 = resolution ** 2
    area = np.bincount(blobs.ravel(), minlength=n + 1) * res2
    r_open = max(1, int(round(0.5 * cfg.wall_max_thickness_m / resolution)))
    rr = np.arange(-r_open, r_open + 1)
    thick = ndimage.binary_opening(nonfree, structure=(rr[:, None] ** 2 + rr[None, :] ** 2) <= r_open ** 2)
    far_thin = nonfree & (ndimage.distance_transform_edt(~thick) * resolution > cfg.outline_margin_m)
    wall_cells = ndimage.sum(far_thin, blobs, index=idx)
    compact = wall_cells * res2 / (0.5 * cfg.wall_max_thickness_m) <= cfg.wall_min_length_m  # thin area -> length
    furniture = (area <= cfg.furniture_max_area_m2) & (compact | (area <= cfg.speck_max_area_m2))
    furniture[0] = False
    furniture[_touching_border(blobs)] = False
    return free | furniture[blobs]


def _openings(labels: np.ndarray, clearance: np.ndarray) -> dict[tuple[int, int], tuple[float, int, int]]:
    """{(a, b): (widest opening half-width, row, col of it)} for 4-adjacent regions a < b."""
    opening: dict[tuple[int, int], tuple[float, int, int]] = {}
    H, W = labels.shape
    for a_lab, b_lab, a_c, b_c, dr, dc in ((labels[:, :-1], labels[:, 1:], clearance[:, :-1], clearance[:, 1:], 0, 1),
                                           (labels[:-1], labels[1:], clearance[:-1], clearance[1:], 1, 0)):
        m = (a_lab != b_lab) & (a_lab > 0) & (b_lab > 0)
        rows, cols = np.nonzero(m)
        pa, pb, w = a_lab[m], b_lab[m], np.minimum(a_c[m], b_c[m])
        lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
        for a, b, val, r, c in zip(lo.tolist(), hi.tolist(), w.tolist(), rows.tolist(), cols.tolist()):
            if val > opening.get((a, b), (-1.0, 0, 0))[0]:
                opening[(a, b)] = (val, r, c)
    return opening


def door_like(floor: np.ndarray, nearest_rc: np.ndarray, r: int, c: int, w_m: float, resolution: float,
              cfg: RoomSegmentationConfig) -> bool:
    """Whether the opening at cell (r, c) of half-width w_m is a gap in a wall line.

    The obstacles within w + door_probe_m of the opening are split by the line through the
    opening along its nearest obstacle direction n; on one side at least door_line_fraction of
    them, on the other (often cluttered) door_line_fraction_other, must lie within
    door_wall_tolerance_m of that line: two wall ends facing each other. Constrictions
    between furniture and a wall running along the passage fail this."""
    q = nearest_rc[:, r, c].astype(float)
    n_vec = q - (r, c)
    norm = float(np.hypot(*n_vec))
    if norm == 0:
        return False
    n_vec /= norm
    R = int(math.ceil((w_m + cfg.door_probe_m) / resolution))
    r0, c0 = max(r - R, 0), max(c - R, 0)
    win = ~floor[r0:r + R + 1, c0:c + R + 1]
    rr, cc = np.nonzero(win)
    d = np.column_stack([rr + r0 - r, cc + c0 - c]).astype(float)
    d = d[np.hypot(d[:, 0], d[:, 1]) <= R]
    s, t = d @ n_vec, d @ np.array([-n_vec[1], n_vec[0]])
    tol = cfg.door_wall_tolerance_m / resolution
    frac = [float(np.mean(np.abs(t[side]) <= tol)) if side.any() else 0.0 for side in (s > 0, s < 0)]
    return max(frac) >= cfg.door_line_fraction and min(frac) >= cfg.door_line_fraction_other


def _merge_regions(labels: np.ndarray, clearance: np.ndarray, resolution: float, cfg: RoomSegmentationConfig,
                   floor: np.ndarray | None = None, nearest_rc: np.ndarray | None = None,
                   grid: np.ndarray | None = None, path_rc: np.ndarray | None = None) -> np.ndarray:
    """Join regions across non-door openings and absorb small regions (union-find on region ids).

    With the robot's path (`grid` and `path_rc`), stray regions (`region_support(stray=True)`:
    unvisited, outline mostly open, e.g. the free space just beyond a window) join nothing."""
    n = int(labels.max())
    if n < 1:
        return labels
    raw = _openings(labels, clearance)
    opening = {k: v[0] for k, v in raw.items()}
    is_door = {k: True if floor is None else door_like(floor, nearest_rc, r, c, w, resolution, cfg)
               for k, (w, r, c) in raw.items()}
    stray: set[int] = set()
    if path_rc is not None:
        stray = {k for k, v in region_support(labels, grid, resolution, path_rc, cfg, stray=True).items()
                 if not v["room"]}
        opening = {k: w for k, w in opening.items() if stray.isdisjoint(k)}
    idx = np.arange(n + 1)
    peak = ndimage.maximum(clearance, labels, index=idx)
    area = np.bincount(labels.ravel(), minlength=n + 1) * resolution ** 2
    parent = list(range(n + 1))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def union(a: int, b: int) -> None:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[rb] = ra
            peak[ra] = max(peak[ra], peak[rb])
            area[ra] += area[rb]

    def edges(with_doors: bool = False) -> dict[tuple[int, int], float]:
        out: dict[tuple[int, int], float] = {}
        door: dict[tuple[int, int], bool] = {}
        for (a, b), w in opening.items():
            ra, rb = find(a), find(b)
            if ra != rb:
                key = (min(ra, rb), max(ra, rb))
                if w > out.get(key, -1.0):
                    out[key], door[key] = w, is_door[(a, b)]
        return {k: (w, door[k]) for k, w in out.items()} if with_doors else out

    while True:  # open joins, widest relative opening first
        best, best_score = None, 0.0
        for (a, b), (w, at_door) in edges(with_doors=True).items():
            score = w / max(min(peak[a], peak[b]), 1e-9)
            need = cfg.door_ratio if at_door else cfg.constriction_ratio
            if (score >= need or 2 * w > cfg.door_max_width_m) and score > best_score:
                best, best_score = (a, b), score
        if best is None:
            break
        union(*best)
    while True:  # small regions join the neighbour with the widest opening
        small = [r for r in set(find(a) for a in range(1, n + 1)) if area[r] < cfg.min_room_area_m2]
        nbrs = edges()
        moved = False
        for r in sorted(small, key=lambda r: area[r]):
            cand = [(w, b if a == r else a) for (a, b), w in nbrs.items() if r in (a, b)]
            if cand:
                union(max(cand)[1], r)
                moved = True
                break
        if not moved:
            break
    roots = np.array([find(a) for a in range(n + 1)])
    roots[0] = 0
    keep = {r for r in set(roots[1:].tolist()) if area[r] >= cfg.min_room_area_m2}
    out_ids = {r: k + 1 for k, r in enumerate(sorted(keep))}
    lut = np.array([out_ids.get(int(r), 0) for r in roots], dtype=np.int32)
    return lut[labels]


def solid_free(grid: np.ndarray, resolution: float, radius_m: float) -> np.ndarray:
    """(H, W) bool: free cells covered by a disk of free cells of `radius_m` (a morphological
    opening); thin free structures such as the rays of a fan seen through a window are not."""
    r = max(1, int(round(radius_m / resolution)))
    return ndimage.binary_opening(np.asarray(grid) == 0, structure=_disk(r))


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
    `labels` (step 4 of the module docstring). open_boundary (share of the outline facing neither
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
        solid = ndimage.binary_opening(free, structure=_disk(r))
        out[k]["solid"] = float((m & free & solid).sum() / n_free) if n_free else 0.0
        wall = g_p[sl] >= 50
        if t_wall:
            wall = ndimage.binary_dilation(wall, structure=_disk(t_wall))
        ring = ndimage.binary_dilation(m, structure=_EIGHT) & ~m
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


def segment_room_labels(grid: np.ndarray, resolution: float,
                        config: RoomSegmentationConfig | None = None,
                        path_cells: np.ndarray | None = None) -> np.ndarray:
    """(H, W) int32 room index per cell (0 = not in a room, rooms 1..n).

    `path_cells`: (K, 2) (row, col) of the robot's keyframe positions; given, only regions the
    robot was in or enclosed, well-seen ones are rooms (step 4 of the module docstring)."""
    from skimage.feature import peak_local_max
    from skimage.segmentation import watershed

    cfg = config or RoomSegmentationConfig()
    g = np.asarray(grid)
    if g.ndim != 2 or g.size == 0:
        return np.zeros(g.shape if g.ndim == 2 else (0, 0), dtype=np.int32)
    floor = floor_mask(g, resolution, cfg)
    dist, nearest_rc = ndimage.distance_transform_edt(floor, return_indices=True)
    clearance = dist * resolution
    peaks = peak_local_max(clearance, min_distance=max(1, int(round(cfg.peak_min_distance_m / resolution))),
                           threshold_abs=cfg.peak_min_clearance_m, exclude_border=False,
                           labels=ndimage.label(floor, structure=_EIGHT)[0])
    markers = np.zeros(g.shape, dtype=np.int32)
    markers[tuple(peaks.T)] = np.arange(1, len(peaks) + 1)
    if len(peaks) == 0:
        return markers
    regions = watershed(-clearance, markers, mask=floor)
    labels = _merge_regions(regions, clearance, resolution, cfg, floor, nearest_rc, g, path_cells)
    if path_cells is None or labels.max() == 0:
        return labels
    support = region_support(labels, g, resolution, path_cells, cfg)
    lut = np.zeros(int(labels.max()) + 1, dtype=np.int32)
    kept = [k for k, v in support.items() if v["room"]]
    lut[kept] = np.arange(1, len(kept) + 1)
    return _trim_unseen(lut[labels], g, resolution, cfg, path_cells)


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


def _trim_unseen(labels: np.ndarray, g: np.ndarray, resolution: float, cfg: RoomSegmentationConfig,
                 path_rc: np.ndarray) -> np.ndarray:
    """Step 5 of the module docstring: rooms lose their thin free cells beside unknown space (rays
    through a window or an open door that the watershed flooded), except along the robot's path.
    Thin free space between walls and furniture stays."""
    if labels.max() == 0:
        return labels
    strip = path_mask(path_rc, labels.shape, cfg.solid_radius_m / resolution, _PATH_MAX_STEP_M / resolution)
    thin = (g == 0) & ~solid_free(g, resolution, cfg.solid_radius_m) & ~strip
    thin &= ndimage.binary_dilation(g < 0, structure=_EIGHT)
    return np.where(thin, 0, labels).astype(np.int32)


def region_polygon(mask: np.ndarray, resolution: float, origin_xy: tuple[float, float],
                   tolerance_m: float) -> np.ndarray | None:
    """(K, 2) counter-clockwise outline in `map` of the largest part of a region mask, or None."""
    from skimage.measure import find_contours

    filled = ndimage.binary_fill_holes(mask)
    contours = find_contours(np.pad(filled.astype(float), 1), 0.5)
    if not contours:
        return None
    c = max(contours, key=len)
    c = _approximate_polygon(c, tolerance=tolerance_m / resolution) if tolerance_m > 0 else c
    if len(c) > 3 and np.allclose(c[0], c[-1]):
        c = c[:-1]
    xy = np.column_stack([origin_xy[0] + (c[:, 1] - 0.5) * resolution, origin_xy[1] + (c[:, 0] - 0.5) * resolution])
    if len(xy) < 3 or abs(polygon_area(xy)) <= resolution ** 2:
        return None
    return xy if polygon_area(xy) > 0 else xy[::-1]


def _approximate_polygon(coords: np.ndarray, tolerance: float) -> np.ndarray:
    """skimage.measure.approximate_polygon (Douglas-Peucker), the same arithmetic step for step.

    Copied from scikit-image 0.26 (BSD-3-Clause, (c) the scikit-image team) because importing it
    imports scipy.signal, half a second that `mapg map` spent on this one function."""
    if tolerance <= 0:
        return coords
    chain = np.zeros(coords.shape[0], "bool")
    dists = np.zeros(coords.shape[0])  # distances of all points, filled per segment
    chain[0] = True
    chain[-1] = True
    pos_stack = [(0, chain.shape[0] - 1)]
    end_of_chain = False
    while not end_of_chain:
        start, end = pos_stack.pop()
        r0, c0 = coords[start, :]
        r1, c1 = coords[end, :]
        dr = r1 - r0
        dc = c1 - c0
        segment_angle = -np.arctan2(dr, dc)
        segment_dist = c0 * np.sin(segment_angle) + r0 * np.cos(segment_angle)
        segment_coords = coords[start + 1: end, :]
        segment_dists = dists[start + 1: end]
        # perpendicular distance where the point projects inside the segment, else to the nearer end
        dr0 = segment_coords[:, 0] - r0
        dc0 = segment_coords[:, 1] - c0
        dr1 = segment_coords[:, 0] - r1
        dc1 = segment_coords[:, 1] - c1
        projected_lengths0 = dr0 * dr + dc0 * dc
        projected_lengths1 = -dr1 * dr - dc1 * dc
        perp = np.logical_and(projected_lengths0 > 0, projected_lengths1 > 0)
        eucl = np.logical_not(perp)
        segment_dists[perp] = np.abs(segment_coords[perp, 0] * np.cos(segment_angle)
                                     + segment_coords[perp, 1] * np.sin(segment_angle) - segment_dist)
        segment_dists[eucl] = np.minimum(np.sqrt(dc0[eucl] ** 2 + dr0[eucl] ** 2),
                                         np.sqrt(dc1[eucl] ** 2 + dr1[eucl] ** 2))
        if np.any(segment_dists > tolerance):
            new_end = start + np.argmax(segment_dists) + 1  # the point farthest from the segment
            pos_stack.append((new_end, end))
            pos_stack.append((start, new_end))
            chain[new_end] = True
        if len(pos_stack) == 0:
            end_of_chain = True
    return coords[chain, :]


def segment_rooms(grid: np.ndarray, resolution: float, origin: tuple[float, float],
                  config: RoomSegmentationConfig | None = None, path_xy: np.ndarray | None = None) -> list[RoomNode]:
    """Rooms ("room_0", ...; label "room") with outlines in `map`, from an occupancy grid.

    `path_xy`: (K, 2) map-frame keyframe positions of the robot; given, free space the robot
    neither entered nor saw enclosed by walls is no room (see the module docstring, step 4)."""
    cfg = config or RoomSegmentationConfig()
    g = np.asarray(grid)
    cells = path_cells(path_xy, resolution, origin, g.shape) if g.ndim == 2 else None
    labels = segment_room_labels(g, resolution, cfg, cells)
    rooms: list[RoomNode] = []
    for k in range(1, int(labels.max(initial=0)) + 1):
        poly = region_polygon(labels == k, resolution, (float(origin[0]), float(origin[1])), cfg.polygon_tolerance_m)
        if poly is not None:
            rooms.append(RoomNode(f"room_{len(rooms)}", "room", poly))
    return rooms


def _elongation(polygon: np.ndarray) -> float:
    """Length / width of the polygon's principal axes (>= 1)."""
    p = polygon - polygon.mean(axis=0)
    ev = np.linalg.eigvalsh(np.cov(p.T))
    return float(math.sqrt(ev[1] / max(ev[0], 1e-12)))


def room_label_votes(graph: SceneGraph, room_id: str) -> dict[str, float]:
    """{room label: hint weight} from the objects assigned to the room."""
    votes: dict[str, float] = {}
    for o in graph.objects.values():
        if o.room != room_id:
            continue
        names = {normalize_label(o.label)} | {normalize_label(s) for s in o.synonyms}
        for label, hints in ROOM_HINTS.items():
            w = max((hints.get(n, 0.0) for n in names), default=0.0)
            if w:
                votes[label] = votes.get(label, 0.0) + w * o.label_confidence
    return votes


def label_rooms(graph: SceneGraph, only_generic: bool = True) -> dict[str, str]:
    """Give rooms semantic labels from their objects (see ROOM_HINTS); returns room id -> label.

    Only rooms labelled "room" change unless `only_generic` is False. A room without enough
    hints becomes "hallway" when it is long and narrow (principal axes >= 2.5 : 1), else stays."""
    out = {}
    for room in graph.rooms.values():
        if only_generic and room.label != "room":
            out[room.id] = room.label
            continue
        votes = room_label_votes(graph, room.id)
        best = max(votes.items(), key=lambda kv: (kv[1], kv[0]), default=("room", 0.0))
        if best[1] >= ROOM_HINT_MIN:
            room.label = best[0]
        elif _elongation(room.polygon) >= 2.5:
            room.label = "hallway"
        out[room.id] = room.label
    return out
