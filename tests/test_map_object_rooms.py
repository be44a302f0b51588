"""Objects outside every room outline join the room they were seen from (mapping/object_rooms.py)."""

from __future__ import annotations

import numpy as np

from mapg_robot.mapping.object_rooms import RoomRaster, first_room_towards, reassign_outside_objects
from mapg_robot.mapping.objects import ObjectFusion
from mapg_robot.msgs.detections import Detection
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.scenegraph.model import ObjectNode, RoomNode, SceneGraph

T0 = 1_700_000_000_000_000_000


def rect(x0, y0, x1, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def two_rooms_and_a_hallway() -> SceneGraph:
    """Bedroom x in [0, 4], office x in [4.1, 8] (a wall between at x = 4.0 .. 4.1), both y in [0, 4];
    a hallway y in [4.1, 6] along both. The outlines stop short of the furniture along the walls:
    the bedroom's at x = 3.2 (a nightstand stands at x 3.55 .. 3.98, a bed beside it), the office's
    at x = 4.2."""
    g = SceneGraph()
    g.add_room(RoomNode("room_0", "room", rect(0.0, 0.0, 3.2, 4.0)))
    g.add_room(RoomNode("room_1", "room", rect(4.2, 0.0, 8.0, 4.0)))
    g.add_room(RoomNode("room_2", "room", rect(0.0, 4.1, 8.0, 6.0)))
    g.add_object(ObjectNode("nightstand_0", {"nightstand": 1.0}, np.array([3.77, 2.0, 0.27]),
                            np.array([0.43, 0.45, 0.54]), yaw=np.pi))
    return g


def test_nearest_outline_is_behind_the_wall_but_the_views_decide():
    g = two_rooms_and_a_hallway()
    g.assign_rooms()
    assert g.objects["nightstand_0"].room == "room_1"  # nearest outline: the office, 0.43 m away through the wall
    # seen twice from inside the bedroom and once from the hallway, looking in through the bedroom
    views = np.array([[1.5, 2.0], [2.0, 1.0], [1.0, 5.0]])
    changed = reassign_outside_objects(g, lambda oid: views)
    assert changed == {"nightstand_0": "room_0"} and g.objects["nightstand_0"].room == "room_0"


def test_the_line_to_a_view_in_the_hallway_enters_the_bedroom_first():
    g = two_rooms_and_a_hallway()
    rooms = RoomRaster(list(g.rooms.values()))
    assert first_room_towards(rooms, np.array([3.77, 2.0]), np.array([[1.0, 5.0]])) == [0]
    assert first_room_towards(rooms, np.array([3.77, 2.0]), np.array([[6.0, 2.0]])) == [1]
    assert list(rooms.room_at(np.array([[1.0, 1.0], [3.77, 2.0], [6.0, 5.0], [20.0, 2.0]]))) == [0, -1, 2, -1]
    assert first_room_towards(rooms, np.array([3.77, 2.0]), np.array([[3.77, 2.0]])) == [None]


def test_objects_inside_an_outline_or_without_views_keep_their_room():
    g = two_rooms_and_a_hallway()
    g.add_object(ObjectNode("desk_0", {"desk": 1.0}, np.array([6.0, 2.0, 0.4]), np.array([0.7, 1.4, 0.8])))
    g.assign_rooms()
    assert reassign_outside_objects(g, lambda oid: np.array([[1.5, 2.0]]) if oid == "desk_0" else None) == {}
    assert g.objects["desk_0"].room == "room_1" and g.objects["nightstand_0"].room == "room_1"


def test_fusion_assigns_a_wall_side_object_to_the_room_it_was_seen_from():
    """End to end through ObjectFusion.to_scene_graph: the camera (at the map origin of the camera
    frame, moved by the keyframe pose) stood in the bedroom for every view; the bedroom gets the
    nightstand, and with it the label "bedroom"."""
    g = two_rooms_and_a_hallway()
    rooms = list(g.rooms.values())
    f = ObjectFusion()
    T_map_kf = se2_matrix(1.5, 2.0, 0.0, 0.0)  # the robot in the bedroom, camera at the keyframe origin
    T_kc = np.eye(4)
    for k in range(3):
        box = np.linalg.inv(T_map_kf) @ se2_matrix(3.77, 2.0, np.pi, 0.27)
        f.add_detections(T0 + k * 500_000_000, 0, T_map_kf, T_kc,
                         [Detection([("nightstand", 0.9)], box, np.array([0.43, 0.45, 0.54]))])
    out = f.to_scene_graph(rooms)
    (o,) = out.objects.values()
    assert o.room == "room_0"
    assert out.rooms["room_0"].label == "bedroom"
    assert np.allclose(f.viewpoints(o.id), [[1.5, 2.0]] * 3)
    assert f.viewpoints("no_such_object") is None


def test_a_map_without_objects_builds_no_room_raster(monkeypatch):
    """A real building's room outlines rasterise slowly (fr-clinic: minutes); with no object there is nothing
    to re-assign, so no raster is built."""
    import mapg_robot.mapping.object_rooms as object_rooms

    g = two_rooms_and_a_hallway()
    g.remove_object("nightstand_0")
    built = []
    monkeypatch.setattr(object_rooms, "_raster", lambda rooms: built.append(rooms) or RoomRaster(rooms))
    assert reassign_outside_objects(g, lambda oid: None) == {} and built == []
    g.add_object(ObjectNode("desk_0", {"desk": 1.0}, np.array([6.0, 2.0, 0.4]), np.array([0.7, 1.4, 0.8])))
    reassign_outside_objects(g, lambda oid: None)
    assert len(built) == 1  # with an object it is built (and the test sees the hook)
