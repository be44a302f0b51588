"""Room segmentation of synthetic grids (doorway, furniture, corridor, a window with a ray fan, rooms the
robot never entered) and room labels from objects."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mapg_robot.mapping.objects import ObjectFusion
from mapg_robot.mapping.rooms import label_rooms, path_cells, region_support, segment_room_labels, segment_rooms
from mapg_robot.msgs.detections import Detection
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.scenegraph.model import SceneGraph

RES = 0.05
ORIGIN = (-2.0, 1.0)


def apartment(width_m: float = 10.0, depth_m: float = 5.0, door_m: float | None = 0.9,
              mid_wall: bool = True) -> np.ndarray:
    """Unknown outside, 0.1 m walls, free inside; an interior wall at x = width / 2 with a doorway."""
    pad, wall = 10, 2
    W, H = int(width_m / RES) + 2 * pad, int(depth_m / RES) + 2 * pad
    g = np.full((H, W), -1, dtype=np.int8)
    g[pad:H - pad, pad:W - pad] = 100
    g[pad + wall:H - pad - wall, pad + wall:W - pad - wall] = 0
    mid = W // 2
    if not mid_wall:
        return g
    g[pad:H - pad, mid - 1:mid + 1] = 100
    if door_m:
        y0 = H // 2 - int(door_m / RES) // 2
        g[y0:y0 + int(door_m / RES), mid - 1:mid + 1] = 0
    return g


def xy(col: float, row: float) -> tuple[float, float]:
    return ORIGIN[0] + (col + 0.5) * RES, ORIGIN[1] + (row + 0.5) * RES


def test_two_rooms_with_a_doorway_and_objects_assigned():
    g = apartment()
    H, W = g.shape
    g[40:60, 40:70] = 100  # a free-standing table in the left room must not split it
    rooms = segment_rooms(g, RES, ORIGIN)
    assert [r.id for r in rooms] == ["room_0", "room_1"] and {r.label for r in rooms} == {"room"}
    left, right = sorted(rooms, key=lambda r: r.centroid_xy[0])
    x_mid = xy(W // 2, 0)[0]
    assert left.polygon[:, 0].max() < x_mid + 0.1 and right.polygon[:, 0].min() > x_mid - 0.1
    assert 15.0 < left.area_m2 < 25.0 and 15.0 < right.area_m2 < 25.0  # ~ 4.8 x 4.8 m each
    f = ObjectFusion()
    bed = se2_matrix(*xy(30, 70), 0.0, 0.3)
    fridge = se2_matrix(*xy(W - 30, 30), np.pi, 0.9)
    for k in range(3):
        f.add_detections(k, 0, np.eye(4), np.eye(4), [Detection([("bed", 0.9)], bed, np.array([2.0, 1.6, 0.6])),
                                                      Detection([("fridge", 0.9)], fridge, np.array([0.7, 0.7, 1.8]))])
    graph = f.to_scene_graph(rooms)
    by_label = {o.label: o for o in graph.objects.values()}
    assert by_label["bed"].room == left.id and by_label["fridge"].room == right.id
    assert graph.rooms[left.id].label == "bedroom" and graph.rooms[right.id].label == "kitchen"


def test_without_a_doorway_the_rooms_are_separate_and_a_wide_opening_joins_them():
    assert len(segment_rooms(apartment(door_m=None), RES, ORIGIN)) == 2
    assert len(segment_rooms(apartment(door_m=3.0), RES, ORIGIN)) == 1  # wider than any door


def test_furniture_narrowing_a_corridor_does_not_split_it():
    g = apartment(width_m=12.0, depth_m=1.8, mid_wall=False)
    g[12:22, 80:110] = 100  # a cabinet against the lower wall (0.4 m deep): the corridor narrows to 1.3 m
    labels = segment_room_labels(g, RES)
    assert labels.max() == 1
    rooms = segment_rooms(g, RES, ORIGIN)
    assert len(rooms) == 1 and rooms[0].area_m2 > 15.0


def test_degenerate_grids_give_no_rooms():
    assert segment_rooms(np.full((50, 50), -1, dtype=np.int8), RES, ORIGIN) == []
    assert segment_rooms(np.zeros((0, 0), dtype=np.int8), RES, ORIGIN) == []
    tiny = np.full((30, 30), 100, dtype=np.int8)
    tiny[10:20, 10:20] = 0  # 0.25 m^2: too small for a room
    assert segment_rooms(tiny, RES, ORIGIN) == []


def test_label_rooms_hallway_from_shape():
    g = apartment(width_m=10.0, depth_m=1.8, mid_wall=False)
    graph = SceneGraph()
    for r in segment_rooms(g, RES, ORIGIN):
        graph.add_room(r)
    assert label_rooms(graph) == {"room_0": "hallway"}


# ------------------------------------------------------------------ rooms need the robot's path
def room_with_window(window_m: float = 0.8, step_deg: float = 1.0,
                     fan_m: float = 7.0) -> tuple[np.ndarray, np.ndarray, float]:
    """A walled 5 x 4 m room, unknown outside, with a window in its right wall: the lidar 2 m inside
    casts rays through it (rasterised as the occupancy grid does: one cell per step along the major
    axis), leaving a fan of free cells outside. Returns (grid, path in map, x of the wall's outer face)."""
    pad, wall, inside = 10, 2, 40
    W, H = int(5.0 / RES) + 2 * pad + int(fan_m / RES) + 10, int(4.0 / RES) + 2 * pad + 120
    g = np.full((H, W), -1, dtype=np.int8)
    r0, r1, c0, c1 = 60 + pad, 60 + pad + int(4.0 / RES), pad, pad + int(5.0 / RES)
    g[r0:r1, c0:c1] = 100
    g[r0 + wall:r1 - wall, c0 + wall:c1 - wall] = 0
    cy, hw = (r0 + r1) // 2, int(window_m / RES) // 2
    g[cy - hw:cy + hw, c1 - wall:c1] = 0  # glass: the rays pass
    src = np.array([cy, c1 - inside], dtype=float)
    half = np.degrees(np.arctan2(hw, inside))
    for a in np.radians(np.arange(-half, half + 1e-9, step_deg)):
        d = (inside + fan_m / RES) * np.array([np.sin(a), np.cos(a)])
        n = int(np.ceil(np.abs(d).max())) + 1
        rc = np.floor(src + 0.5 + d * np.linspace(0, 1, n)[:, None]).astype(int)
        rc = rc[(rc[:, 0] >= 0) & (rc[:, 0] < H) & (rc[:, 1] >= 0) & (rc[:, 1] < W)]
        hit = g[rc[:, 0], rc[:, 1]] == 100
        rc = rc[: np.argmax(hit)] if hit.any() else rc
        g[rc[:, 0], rc[:, 1]] = 0
    path = np.array([xy(c1 - inside, cy), xy(c0 + 30, cy), xy(c0 + 30, cy + 20)])
    return g, path, xy(c1, 0)[0] - 0.5 * RES


@pytest.mark.parametrize("step_deg", [0.25, 1.0, 2.5])  # a dense fan (its own region) ... single rays
def test_free_space_seen_through_a_window_is_no_room(step_deg):
    g, path, x_wall = room_with_window(step_deg=step_deg)
    before = segment_rooms(g, RES, ORIGIN)  # without the path: the fan is a room, or the room reaches into it
    assert len(before) == 2 or max(r.polygon[:, 0].max() for r in before) > x_wall + 1.0
    rooms = segment_rooms(g, RES, ORIGIN, path_xy=path)
    assert len(rooms) == 1
    assert rooms[0].polygon[:, 0].max() < x_wall + 0.1  # nothing of it outside the wall
    assert 15.0 < rooms[0].area_m2 < 20.0  # ~ 4.8 x 3.8 m


def test_window_fan_support_values():
    g, path, _ = room_with_window(step_deg=0.25)
    labels = segment_room_labels(g, RES)
    support = region_support(labels, g, RES, path_cells(path, RES, ORIGIN, g.shape))
    inside, outside = sorted(support.values(), key=lambda v: -v["keyframes"])
    assert inside["room"] and inside["keyframes"] == 3 and np.isnan(inside["open_boundary"])
    assert not outside["room"] and outside["keyframes"] == 0 and outside["open_boundary"] > 0.8  # unknown around


def test_an_unvisited_room_counts_when_walled_in_or_seen_in_part_but_not_when_mostly_open():
    """Decision: a room the robot never entered is still a room when its outline is walls (and the
    door to a room it was in), and also when only part of it has been seen through the door yet (a
    live map mid-tour: its free space is where commands will send the robot; the first version of
    this rule dropped it, and "1 m in front of the sofa" then had no free space half-way through
    the default log); a region whose outline is mostly unknown is not."""
    g = apartment()
    H, W = g.shape
    path = np.array([xy(40, 50), xy(60, 60), xy(80, 50)])  # the left room only
    assert len(segment_rooms(g, RES, ORIGIN, path_xy=path)) == 2
    glimpsed = g.copy()
    glimpsed[:, W // 2 + 40:] = -1  # the right room's far 3 m (and its outer wall) never seen yet
    assert len(segment_rooms(glimpsed, RES, ORIGIN)) == 2
    rooms = segment_rooms(glimpsed, RES, ORIGIN, path_xy=path)
    assert len(rooms) == 2
    open_ = glimpsed.copy()
    open_[: H // 3, W // 2:] = -1  # and its walls on one side too: most of its outline unknown
    open_[2 * H // 3:, W // 2:] = -1
    assert len(segment_rooms(open_, RES, ORIGIN, path_xy=path)) == 1
    path_both = np.vstack([path, [xy(W // 2 + 20, 50)]])  # the robot went in: a room again
    assert len(segment_rooms(open_, RES, ORIGIN, path_xy=path_both)) == 2


def test_path_cells_and_an_empty_path():
    g = apartment()
    assert path_cells(np.array([xy(3, 7), xy(-5, 0)]), RES, ORIGIN, g.shape).tolist() == [[7, 3]]  # off-grid left out
    assert path_cells(None, RES, ORIGIN, g.shape) is None
    assert len(segment_rooms(g, RES, ORIGIN, path_xy=np.zeros((0, 2)))) == 2  # walled rooms need no visit


def test_the_simulated_apartment_keeps_its_six_rooms_with_the_path():
    """The true occupancy of logs/default.mcap and the true trajectory: the path rule changes nothing."""
    import json

    from mapg_robot.mapping.occupancy import load_map

    log = Path(__file__).resolve().parent.parent / "logs" / "default"
    view = load_map(log.with_suffix(".gt.yaml"))
    path = np.asarray(json.loads(log.with_suffix(".gt.json").read_text())["trajectory"], dtype=float)[:, 1:3]
    plain = segment_rooms(view.grid, view.resolution, view.origin_xy)
    rooms = segment_rooms(view.grid, view.resolution, view.origin_xy, path_xy=path)
    assert len(rooms) == len(plain) == 6
    assert [round(r.area_m2, 1) for r in rooms] == [round(r.area_m2, 1) for r in plain]
