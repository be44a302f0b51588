"""Scene-graph model: box geometry, rooms, room assignment, derived edges, delta, re-anchoring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.scenegraph import Edge, ObjectNode, ObservationRef, RoomNode, SceneGraph
from mapg_robot.scenegraph import geometry as geo


def obj(oid: str, label: str, center, size, yaw: float = 0.0, **kw) -> ObjectNode:
    return ObjectNode(id=oid, labels={label: 1.0}, center=center, size=size, yaw=yaw, **kw)


def two_rooms() -> SceneGraph:
    g = SceneGraph()
    g.add_room(RoomNode("kitchen_0", "kitchen", [[0, 0], [4, 0], [4, 3], [0, 3]]))
    g.add_room(RoomNode("living_0", "living room", [[4, 0], [9, 0], [9, 4], [4, 4]]))
    return g


# ---------------------------------------------------------------- object geometry
def test_corners_of_a_yawed_box():
    o = obj("box_0", "box", [1.0, 2.0, 0.5], [2.0, 1.0, 1.0], yaw=math.pi / 2)
    c = o.corners_map()
    assert c.shape == (8, 3)
    # local (+-1, +-0.5) turned by 90 deg: x' = -y, y' = x
    expected_fp = np.array([[1.5, 1.0], [1.5, 3.0], [0.5, 3.0], [0.5, 1.0]])
    np.testing.assert_allclose(c[:4, :2], expected_fp, atol=1e-12)
    np.testing.assert_allclose(c[4:, :2], expected_fp, atol=1e-12)
    np.testing.assert_allclose(c[:4, 2], 0.0)
    np.testing.assert_allclose(c[4:, 2], 1.0)
    np.testing.assert_allclose(o.footprint_polygon(), expected_fp, atol=1e-12)
    assert geo.polygon_area(o.footprint_polygon()) == pytest.approx(2.0)  # counter-clockwise


def test_front_direction_and_pose():
    o = obj("sofa_0", "sofa", [0.0, 0.0, 0.4], [0.9, 2.0, 0.8], yaw=math.pi / 2, has_front=True)
    np.testing.assert_allclose(o.front_dir_map, [0.0, 1.0, 0.0], atol=1e-12)
    T = o.T_map_object
    np.testing.assert_allclose(T[:3, 0], o.front_dir_map, atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.0, 0.4])
    assert o.front_confidence == 1.0
    assert obj("plant_0", "plant", [0, 0, 0], [0.3, 0.3, 1.0]).front_confidence == 0.0


def test_contains_and_distance_to_surface():
    o = obj("table_0", "table", [0.0, 0.0, 0.4], [2.0, 1.0, 0.8], yaw=0.0)
    pts = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [1.3, 0.9], [0.0, -3.0]])
    np.testing.assert_array_equal(o.contains_xy(pts), [True, True, False, False, False])
    np.testing.assert_allclose(o.distance_to_surface_xy(pts), [0.0, 0.0, 1.0, 0.5, 2.5])
    turned = obj("table_1", "table", [0.0, 0.0, 0.4], [2.0, 1.0, 0.8], yaw=math.pi / 2)
    np.testing.assert_allclose(turned.distance_to_surface_xy([[0.0, 2.0], [1.0, 0.0]]), [1.0, 0.5], atol=1e-12)


def test_labels_normalised_and_argmax():
    o = ObjectNode("chair_0", {"chair": 3.0, "stool": 1.0}, [0, 0, 0], [1, 1, 1])
    assert o.labels == {"chair": 0.75, "stool": 0.25}
    assert o.label == "chair" and o.label_confidence == 0.75
    tie = ObjectNode("x_0", {"b": 1.0, "a": 1.0}, [0, 0, 0], [1, 1, 1])
    assert tie.label == "a"


@pytest.mark.parametrize("kw, words", [
    ({"center": [0, np.nan, 0]}, "center"),
    ({"size": [1, -1, 1]}, "size"),
    ({"labels": {}}, "labels"),
    ({"labels": {"chair": -1.0}}, "negative"),
    ({"front_confidence": 1.5}, "front_confidence"),
    ({"attributes": {"color": 3}}, "attributes"),
])
def test_invalid_objects_raise_one_sentence(kw, words):
    args = {"id": "chair_0", "labels": {"chair": 1.0}, "center": [0, 0, 0], "size": [1, 1, 1]} | kw
    with pytest.raises(MapgError, match=words):
        ObjectNode(**args)


def test_room_contains_and_polygon_checks():
    r = RoomNode("l_0", "living room", [[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]])  # L shaped
    np.testing.assert_array_equal(r.contains([[1, 1], [3, 3], [1, 3], [4, 1], [5, 1]]),
                                  [True, False, True, True, False])
    assert r.area_m2 == pytest.approx(12.0)
    with pytest.raises(MapgError, match="at least 3"):
        RoomNode("bad_0", "kitchen", [[0, 0], [1, 1]])


# ---------------------------------------------------------------- rooms and edges
def test_assign_rooms_containing_then_nearest():
    g = two_rooms()
    g.add_object(obj("fridge_0", "fridge", [3.5, 2.5, 0.9], [0.7, 0.7, 1.8]))
    g.add_object(obj("sofa_0", "sofa", [6.0, 3.0, 0.4], [2.0, 0.9, 0.8]))
    g.add_object(obj("bike_0", "bicycle", [-0.5, 1.0, 0.5], [1.7, 0.5, 1.0]))  # outside: nearest is kitchen
    g.add_object(obj("lamp_0", "lamp", [9.2, 2.0, 0.8], [0.3, 0.3, 1.6], room="kitchen_0"))
    rooms = g.assign_rooms(overwrite=False)
    assert rooms == {"fridge_0": "kitchen_0", "sofa_0": "living_0", "bike_0": "kitchen_0", "lamp_0": "kitchen_0"}
    assert g.assign_rooms()["lamp_0"] == "living_0"
    assert g.room_of_xy([4.0, 1.0]) == "kitchen_0"  # on the shared wall: the smaller room


def test_edges_lamp_on_table_and_chairs_near():
    g = two_rooms()
    g.add_object(obj("table_0", "table", [6.0, 2.0, 0.375], [1.2, 0.8, 0.75]))
    g.add_object(obj("lamp_0", "lamp", [6.2, 2.1, 0.95], [0.2, 0.2, 0.4]))
    g.add_object(obj("chair_0", "chair", [1.0, 1.0, 0.45], [0.5, 0.5, 0.9]))
    g.add_object(obj("chair_1", "chair", [2.0, 1.0, 0.45], [0.5, 0.5, 0.9]))  # 0.5 m gap
    g.add_object(obj("chair_2", "chair", [1.0, 2.9, 0.45], [0.5, 0.5, 0.9], yaw=0.7))  # > 1 m from the others
    g.assign_rooms()
    edges = g.derive_edges(near_m=1.0)
    assert Edge("lamp_0", "table_0", "on") in edges
    assert Edge("table_0", "lamp_0", "on") not in edges
    assert Edge("chair_0", "chair_1", "near") in edges
    assert not any(e.relation == "on" and "chair" in e.source for e in edges)
    assert {e.target for e in edges if e.source == "chair_2" or e.target == "chair_2"} == {"kitchen_0"}
    assert Edge("table_0", "living_0", "in") in edges and Edge("chair_0", "kitchen_0", "in") in edges
    assert g.derive_edges(near_m=0.4) == [e for e in edges if e.relation != "near" or e.source == "table_0"]
    assert g.edges_of("lamp_0", "on") == [Edge("lamp_0", "table_0", "on")]


def test_near_uses_vertical_gap_and_on_needs_overlap():
    g = SceneGraph()
    g.add_object(obj("shelf_0", "shelf", [0.0, 0.0, 2.0], [1.0, 0.3, 0.2]))
    g.add_object(obj("sofa_0", "sofa", [0.0, 0.0, 0.4], [2.0, 0.9, 0.8]))  # 1.1 m below the shelf
    g.add_object(obj("cup_0", "cup", [5.0, 0.0, 0.85], [0.1, 0.1, 0.1]))
    g.add_object(obj("box_0", "box", [5.2, 0.0, 0.4], [0.2, 0.2, 0.8]))  # top 0.8 = cup bottom, only touching
    edges = g.derive_edges(near_m=1.0)
    assert Edge("shelf_0", "sofa_0", "near") not in edges
    assert Edge("cup_0", "box_0", "near") in edges and Edge("cup_0", "box_0", "on") not in edges


def test_add_remove_and_labels():
    g = two_rooms()
    g.add_object(obj("chair_0", "chair", [1, 1, 0.45], [0.5, 0.5, 0.9], synonyms=["seat"]))
    g.add_object(obj("chair_1", "Chair", [2, 1, 0.45], [0.5, 0.5, 0.9]))
    g.add_object(obj("table_0", "table", [1.5, 1.8, 0.4], [1, 1, 0.8]))
    with pytest.raises(MapgError, match="already"):
        g.add_object(obj("chair_0", "chair", [0, 0, 0], [1, 1, 1]))
    assert [o.id for o in g.objects_by_label("chair")] == ["chair_0", "chair_1"]
    assert [o.id for o in g.objects_by_label("seat", include_synonyms=True)] == ["chair_0"]
    assert g.new_object_id("chair") == "chair_2" and g.new_object_id("Trash can") == "trash_can_0"
    g.assign_rooms()
    g.derive_edges()
    g.remove_object("chair_0")
    assert "chair_0" not in g.objects and not g.edges_of("chair_0")
    with pytest.raises(MapgError, match="no object"):
        g.remove_object("chair_0")


def test_delta():
    old = two_rooms()
    old.add_object(obj("chair_0", "chair", [1, 1, 0.45], [0.5, 0.5, 0.9]))
    old.add_object(obj("table_0", "table", [2, 1, 0.4], [1, 1, 0.8]))
    new = old.copy()
    new.remove_object("table_0")
    new.objects["chair_0"].center = np.array([1.1, 1.0, 0.45])
    new.add_object(obj("lamp_0", "lamp", [3, 1, 0.8], [0.3, 0.3, 1.6]))
    assert old.delta(new) == {"added": ["lamp_0"], "removed": ["table_0"], "changed": ["chair_0"]}
    assert old.delta(old.copy()) == {"added": [], "removed": [], "changed": []}


def test_reanchor_moves_objects_with_keyframes():
    T_kf_obj = se2_matrix(1.0, 0.0, 0.5, 0.4)
    o = obj("chair_0", "chair", [1.0, 0.0, 0.4], [0.5, 0.5, 0.9], yaw=0.5,
            observation_refs=[ObservationRef.from_matrix(7, T_kf_obj, stamp_ns=10)])
    np.testing.assert_allclose(o.observation_refs[0].T_keyframe_object, T_kf_obj, atol=1e-12)
    g = SceneGraph(objects={"chair_0": o})
    moved = g.reanchor({7: se2_matrix(2.0, 1.0, math.pi / 2)})
    assert moved == ["chair_0"]
    np.testing.assert_allclose(g.objects["chair_0"].center, [2.0, 2.0, 0.4], atol=1e-12)
    assert g.objects["chair_0"].yaw == pytest.approx(math.pi / 2 + 0.5)
    assert g.reanchor({99: np.eye(4)}) == []


def test_vectorised_rectangle_gap_matches_generic_convex_geometry():
    rng = np.random.default_rng(3)
    for _ in range(300):
        ca, cb = rng.uniform(-2, 2, 2), rng.uniform(-2, 2, 2)
        ya, yb = rng.uniform(-3, 3, 2)
        sa, sb = rng.uniform(0, 2, 2), rng.uniform(0, 2, 2)
        gap, pen = geo.rect_pairs_gap_xy(ca[None], np.array([ya]), sa[None], cb[None], np.array([yb]), sb[None])
        P, Q = geo.rect_corners_xy(*ca, ya, *sa), geo.rect_corners_xy(*cb, yb, *sb)
        assert gap[0] == pytest.approx(geo.convex_distance(P, Q), abs=1e-9)
        assert pen[0] == pytest.approx(geo.convex_penetration(P, Q), abs=1e-9)
