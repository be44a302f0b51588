"""Hydra / spark_dsg JSON import: labelspaces, y-up conversion, rooms from places, legacy files, bad input."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.errors import MapgError
from mapg_robot.scenegraph import Edge, SceneGraph, from_hydra
from mapg_robot.scenegraph.hydra import R_ZUP_FROM_YUP, guess_up_axis, node_symbol

FIXTURE = Path(__file__).parent / "data" / "hydra" / "apartment_yup.json"
O = ord("O") << 56
R = ord("R") << 56


@pytest.fixture(scope="module")
def doc() -> dict:
    return json.loads(FIXTURE.read_text())


def single_object(position, bbox=None, label=1, **attrs) -> dict:
    """A minimal spark_dsg graph holding one object node."""
    a = {"type": "ObjectNodeAttributes", "position": position, "semantic_label": label,
         "bounding_box": bbox or {"type": "INVALID"}, "last_update_time_ns": 5} | attrs
    return {"nodes": [{"id": O | 7, "layer": 2, "partition": 0, "attributes": a}], "edges": [],
            "metadata": {"labelspaces": {"_l2p0": [[1, "seating"]]}}}


def test_fixture_import_y_up():
    g = from_hydra(FIXTURE, up_axis="y")
    assert [(o.id, o.label) for o in g.objects.values()] == [
        ("seating_0", "seating"), ("appliance_1", "appliance"), ("table_2", "table"), ("box_3", "box"),
        ("storage_4", "storage"), ("door_5", "door")]  # the agent node is not an object
    chair, fridge, cabinet = g.objects["seating_0"], g.objects["appliance_1"], g.objects["storage_4"]
    np.testing.assert_allclose(chair.center, [1.5, 1.0, 0.45], atol=1e-9)
    np.testing.assert_allclose(chair.size, [0.5, 0.5, 0.9], atol=1e-9)  # height ends up in size[2]
    np.testing.assert_allclose(fridge.center, [3.5, 2.6, 0.9], atol=1e-9)
    np.testing.assert_allclose(fridge.size, [0.7, 0.8, 1.8], atol=1e-9)
    assert fridge.yaw == pytest.approx(-math.pi / 2, abs=1e-6)
    assert abs(cabinet.yaw) == pytest.approx(math.pi, abs=1e-6)
    assert not fridge.has_front and fridge.front_confidence == 0.0
    assert fridge.source_id == "O(1)" and fridge.last_seen_ns == 1_700_000_001_000_000_000
    assert {r.id: r.label for r in g.rooms.values()} == {"kitchen_0": "kitchen", "living_room_1": "living room"}
    np.testing.assert_allclose(g.rooms["kitchen_0"].polygon, [[0.8, 0.6], [3.2, 0.6], [3.2, 2.4], [0.8, 2.4]],
                               atol=1e-9)
    assert {o.id: o.room for o in g.objects.values()} == {
        "seating_0": "kitchen_0", "appliance_1": "kitchen_0", "table_2": "living_room_1", "box_3": "living_room_1",
        "storage_4": "living_room_1", "door_5": "kitchen_0"}  # the door has no place: nearest room
    assert Edge("box_3", "table_2", "on") in g.edges
    assert g.floor_z == pytest.approx(0.0)
    assert g.metadata["up_axis"] == "y" and g.metadata["spark_dsg_version"] == "1.1.0"


def test_y_up_point_mapping():
    """Hydra (1, 2, 3) with y up is our (x, y, z) = (1, -3, 2): x kept, map y = -hydra z, map z = hydra y."""
    np.testing.assert_array_equal(R_ZUP_FROM_YUP @ [1.0, 2.0, 3.0], [1.0, -3.0, 2.0])
    assert np.linalg.det(R_ZUP_FROM_YUP) == pytest.approx(1.0)  # a rotation, handedness kept
    g = from_hydra(single_object([1.0, 2.0, 3.0]), up_axis="y")
    np.testing.assert_array_equal(g.objects["seating_7"].center, [1.0, -3.0, 2.0])
    assert g.objects["seating_7"].size.tolist() == [0.0, 0.0, 0.0]  # no box: a point object
    g = from_hydra(single_object([1.0, 2.0, 3.0]), up_axis="z")
    np.testing.assert_array_equal(g.objects["seating_7"].center, [1.0, 2.0, 3.0])


def test_up_axis_auto(doc):
    assert guess_up_axis(doc) == "y"
    assert from_hydra(doc, up_axis="auto").objects == from_hydra(doc, up_axis="y").objects
    with pytest.raises(MapgError, match="pass up_axis"):
        guess_up_axis(single_object([1.0, 2.0, 3.0]))


def test_z_up_yawed_obb():
    q = {"w": math.cos(0.3), "x": 0.0, "y": 0.0, "z": math.sin(0.3)}  # 0.6 rad about +z
    bbox = {"type": "OBB", "dimensions": [2.0, 1.0, 0.5], "world_P_center": [1.0, 2.0, 0.25], "world_R_center": q}
    o = from_hydra(single_object([1.0, 2.0, 0.25], bbox)).objects["seating_7"]
    assert o.yaw == pytest.approx(0.6) and o.size.tolist() == [2.0, 1.0, 0.5]


def test_label_weights_and_labelspace_override():
    g = from_hydra(single_object([0, 0, 0], label_weights=[[1, 3.0], [2, 1.0]]),
                   labelspace=[{"label": 1, "name": "chair"}, {"label": 2, "name": "Arm_chair"}])
    assert g.objects["chair_7"].labels == {"chair": 0.75, "arm chair": 0.25}
    g = from_hydra(single_object([0, 0, 0], label=4294967295))
    assert g.objects["unknown_7"].label == "unknown"


def test_legacy_file_without_header(doc):
    legacy = copy.deepcopy(doc)
    for key in ("SPARK_DSG_header", "layer_names"):
        legacy.pop(key)
    for node in legacy["nodes"]:
        node.pop("partition")
        a = node["attributes"]
        a["color"] = [a["color"]["r"], a["color"]["g"], a["color"]["b"]] if "color" in a else None
        bb = a.get("bounding_box")
        if bb and bb["type"] != "INVALID":  # before spark_dsg 1.0.3: min / max corners
            c, d = np.array(bb["world_P_center"]), np.array(bb.pop("dimensions"))
            bb["min"], bb["max"] = (c - d / 2).tolist(), (c + d / 2).tolist()
    g = from_hydra(legacy, up_axis="y")
    assert g.metadata["spark_dsg_version"] == "legacy"
    assert len(g.objects) == 6 and len(g.rooms) == 2
    np.testing.assert_allclose(g.objects["table_2"].size, [1.2, 0.8, 0.75], atol=1e-9)


def test_rooms_without_places_get_a_square():
    d = single_object([0, 0, 0])
    d["nodes"].append({"id": R | 3, "layer": 4, "partition": 0,
                       "attributes": {"type": "RoomNodeAttributes", "position": [5.0, 5.0, 1.0],
                                      "semantic_label": 4294967295}})
    g = from_hydra(d, room_square_m=2.0)
    room = g.rooms["room_3"]
    assert room.label == "room" and room.area_m2 == pytest.approx(4.0)
    assert g.objects["seating_7"].room == "room_3"  # nearest (the only) room


def test_node_symbol():
    assert node_symbol(O | 12) == "O(12)" and node_symbol(5) == "5"


@pytest.mark.parametrize("make, words", [
    (lambda d: [1, 2], "not a Hydra / spark_dsg scene graph"),
    (lambda d: {"edges": []}, "no \"nodes\" list"),
    (lambda d: {"schema": "mapg-scene-graph/1", "nodes": []}, "is a mapg-scene-graph/1 file"),
    (lambda d: d | {"nodes": [{"layer": 2, "attributes": {}}]}, "nodes\\[0\\] has no integer \"id\""),
    (lambda d: d | {"nodes": [{"id": 1, "layer": 2}]}, "no \"attributes\" object"),
    (lambda d: d | {"edges": [{"source": 1}]}, "edges\\[0\\]"),
    (lambda d: d | {"metadata": {}}, "no labelspace metadata.labelspaces._l2p0; pass labelspace="),
    (lambda d: single_object([0, 0, 0], label=9), "semantic label 9, which the labelspace _l2p0 does not name"),
    (lambda d: single_object([None, None, None]), "O\\(7\\) position must be 3 finite numbers"),
    (lambda d: single_object([0, 0, 0], {"type": "OBB", "dimensions": [1, 1, 1], "world_P_center": [0, 0, 0],
                                          "world_R_center": {"w": 0, "x": 0, "y": 0, "z": 0}}), "zero quaternion"),
    (lambda d: single_object([0, 0, 0], {"type": "AABB", "world_P_center": [0, 0, 0]}), "bounding_box.max"),
])
def test_malformed_hydra(doc, make, words):
    with pytest.raises(MapgError, match=words):
        from_hydra(make(copy.deepcopy(doc)), up_axis="y")


def test_bad_arguments_and_files(tmp_path: Path):
    with pytest.raises(MapgError, match="up_axis must be"):
        from_hydra(FIXTURE, up_axis="x")
    bad = tmp_path / "dsg.json"
    bad.write_text("{\"nodes\": [")
    with pytest.raises(MapgError, match="not valid JSON"):
        from_hydra(bad)
    with pytest.raises(MapgError, match="Hydra"):  # and the scene-graph loader points to the importer
        SceneGraph.load(FIXTURE)


def test_imported_graph_round_trips(tmp_path: Path):
    g = from_hydra(FIXTURE, up_axis="y")
    again = SceneGraph.load(g.save(tmp_path / "sg.json"))
    assert again.delta(SceneGraph.load(again.save(tmp_path / "sg2.json"))) == {"added": [], "removed": [],
                                                                                "changed": []}
    assert list(again.objects) == list(g.objects) and again.edges == g.edges
