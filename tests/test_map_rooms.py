"""Room segmentation of synthetic grids (doorway, furniture, corridor) and room labels from objects."""

from __future__ import annotations

import numpy as np

from mapg_robot.mapping.objects import ObjectFusion
from mapg_robot.mapping.rooms import label_rooms, segment_room_labels, segment_rooms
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
