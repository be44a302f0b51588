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
Steps 4-5 (which regions are rooms) are in mapping/room_filter.py, the outlines in
mapping/polygon.py; their public names are imported here.
`label_rooms` names rooms from the objects assigned to them (fridge -> kitchen, bed ->
bedroom ...; long narrow rooms without hints -> hallway).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from mapg_robot.config.mapping_maps import RoomSegmentationConfig
from mapg_robot.mapping.polygon import region_polygon
from mapg_robot.mapping.rooms_hints import ROOM_HINT_MIN, ROOM_HINTS
from mapg_robot.mapping.room_filter import EIGHT, disk, path_cells, path_mask, region_support, solid_free, trim_unseen
from mapg_robot.scenegraph.model import RoomNode, SceneGraph
from mapg_robot.scenegraph.validate import normalize_label

__all__ = ["ROOM_HINTS", "ROOM_HINT_MIN", "door_like", "floor_mask", "label_rooms", "path_cells", "path_mask",
           "region_polygon", "region_support", "room_label_votes", "segment_room_labels", "segment_rooms", "solid_free"]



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
    blobs, n = ndimage.label(nonfree, structure=EIGHT)
    if n == 0:
        return free
    idx = np.arange(n + 1)
    res2 = resolution ** 2
    area = np.bincount(blobs.ravel(), minlength=n + 1) * res2
    r_open = max(1, int(round(0.5 * cfg.wall_max_thickness_m / resolution)))
    thick = ndimage.binary_opening(nonfree, structure=disk(r_open))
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
                           labels=ndimage.label(floor, structure=EIGHT)[0])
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
    return trim_unseen(lut[labels], g, resolution, cfg, path_cells)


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
