"""SceneGraph from a hand-made simulator ground-truth sidecar (design.md section 6)."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.errors import MapgError
from mapg_robot.scenegraph import Edge, SceneGraph, from_groundtruth

SIDECAR = {
    "schema": "mapg-sim-gt/1", "seed": 7, "floor_z": 0.0,
    "rooms": [
        {"id": "kitchen_0", "label": "kitchen", "polygon": [[0, 0], [4, 0], [4, 3], [0, 3]]},
        {"id": "living_room_0", "label": "living room", "polygon": [[4, 0], [9, 0], [9, 4], [4, 4]]},
    ],
    "objects": [
        {"id": "fridge_0", "label": "fridge", "synonyms": ["refrigerator"], "attributes": {"color": "white"},
         "center": [3.6, 2.6, 0.9], "size": [0.7, 0.8, 1.8], "yaw": -1.570796,  # the simulator writes 6 decimals
         "has_front": True,
         "room": "kitchen_0"},
        {"id": "table_0", "label": "table", "synonyms": ["desk"], "attributes": {"color": "brown"},
         "center": [6.0, 2.0, 0.375], "size": [1.2, 0.8, 0.75], "yaw": 0.0, "has_front": False,
         "room": "living_room_0"},
        {"id": "lamp_0", "label": "lamp", "synonyms": [], "attributes": {"color": "black"},
         "center": [6.2, 2.1, 0.95], "size": [0.2, 0.2, 0.4], "yaw": 0.0, "has_front": False,
         "room": "living_room_0"},
        {"id": "plant_0", "label": "plant", "synonyms": ["pot plant"], "attributes": {"color": "green"},
         "center": [8.5, 3.5, 0.5], "size": [0.4, 0.4, 1.0], "yaw": 0.3, "has_front": False},
    ],
    "trajectory": [[0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]],
    "occupancy": {"resolution": 0.05, "origin": [-0.5, -0.5], "pgm": "default.pgm"},
}


def test_from_groundtruth_dict():
    g = from_groundtruth(SIDECAR, created_ns=123)
    assert list(g.objects) == ["fridge_0", "table_0", "lamp_0", "plant_0"]
    fridge = g.objects["fridge_0"]
    assert fridge.labels == {"fridge": 1.0} and fridge.label == "fridge"
    assert fridge.synonyms == ["refrigerator"] and fridge.attributes == {"color": "white"}
    assert fridge.has_front and fridge.front_confidence == 1.0
    np.testing.assert_allclose(fridge.front_dir_map, [0.0, -1.0, 0.0], atol=1e-6)
    assert g.objects["plant_0"].room == "living_room_0"  # assigned by geometry
    assert g.rooms["living_room_0"].label == "living room"
    assert g.occupancy.resolution == 0.05 and g.occupancy.origin_xy == (-0.5, -0.5)
    assert g.metadata == {"source": "mapg-sim-gt/1", "seed": 7, "created_ns": 123}
    assert Edge("lamp_0", "table_0", "on") in g.edges
    assert Edge("fridge_0", "kitchen_0", "in") in g.edges


def test_from_groundtruth_file_round_trips(tmp_path: Path):
    p = tmp_path / "scene.gt.json"
    p.write_text(json.dumps(SIDECAR))
    g = from_groundtruth(p)
    assert g.metadata["source_path"] == str(p)
    assert SceneGraph.load(g.save(tmp_path / "sg.json")).objects == g.objects


def broken(**changes) -> dict:
    doc = copy.deepcopy(SIDECAR)
    for path, value in changes.items():
        *keys, last = path.split("__")
        node = doc
        for k in keys:
            node = node[int(k)] if k.isdigit() else node[k]
        if value is KeyError:
            del node[last]
        else:
            node[last] = value
    return doc


@pytest.mark.parametrize("doc, words", [
    (broken(schema="mapg-sim-gt/2"), "is a mapg-sim-gt/2 file; this version reads mapg-sim-gt/1"),
    (broken(schema="mapg-scene-graph/1"), "not a mapg-sim-gt/1 ground-truth sidecar"),
    (broken(objects__0__center=KeyError), "objects\\[0\\] \\(fridge_0\\) has no \"center\" field"),
    (broken(objects__1__size=[1.0, "wide", 1.0]), "table_0 size"),
    (broken(objects__1__room="garage_0"), "garage_0"),
    (broken(objects__2__id="table_0"), "already in the scene graph"),
    (broken(rooms__0__polygon=[[0, 0]]), "kitchen_0 polygon"),
    (broken(objects__0__attributes={"color": 5}), "attributes"),
    (broken(occupancy={"resolution": -1, "origin": [0, 0], "pgm": "x.pgm"}), "resolution must be positive"),
    (broken(objects="none"), "must be a list"),
])
def test_malformed_sidecars(doc, words):
    with pytest.raises(MapgError, match=words):
        from_groundtruth(doc)


def test_missing_sidecar_file(tmp_path: Path):
    with pytest.raises(MapgError, match="ground-truth sidecar .* does not exist"):
        from_groundtruth(tmp_path / "nope.json")
