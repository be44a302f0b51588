"""Scene-graph files: round trip, rounding, atomic save, schema/version checks, NaN rejection."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.scenegraph import (
    SCHEMA,
    ObjectNode,
    ObservationRef,
    OccupancyRef,
    RoomNode,
    SceneGraph,
    io,
)


def sample_graph() -> SceneGraph:
    g = SceneGraph(floor_z=0.0, occupancy=OccupancyRef(0.05, (-1.0, -2.5), "default.pgm"),
                   metadata={"source": "test", "created_ns": 1_700_000_000_000_000_000})
    g.add_room(RoomNode("kitchen_0", "kitchen", [[0, 0], [4, 0], [4, 3], [0, 3]]))
    g.add_object(ObjectNode("fridge_0", {"fridge": 0.75, "cabinet": 0.25}, [3.5, 2.5, 0.9], [0.7, 0.7, 1.8],
                            yaw=-1.570796, has_front=True, front_confidence=0.9, synonyms=["refrigerator"],
                            attributes={"color": "white", "shape": "L shaped"}, observations=12,
                            first_seen_ns=5, last_seen_ns=99,
                            observation_refs=[ObservationRef(3, (1.0, 0.5, 0.9), (0.0, 0.0, 0.6, 0.8), 42)],
                            source_id="O(4)"))
    g.add_object(ObjectNode("table_0", {"table": 1.0}, [1.5, 1.2, 0.375], [1.2, 0.8, 0.75]))
    g.add_object(ObjectNode("cup_0", {"cup": 1.0}, [1.5, 1.2, 0.8], [0.1, 0.1, 0.1], embedding=[0.5, -0.25]))
    g.assign_rooms()
    g.derive_edges()
    return g


def test_round_trip_is_exact_for_values_on_the_grid(tmp_path: Path):
    g = sample_graph()
    path = g.save(tmp_path / "sg.json")
    loaded = SceneGraph.load(path)
    assert loaded == g
    assert list(loaded.objects) == ["fridge_0", "table_0", "cup_0"]
    assert loaded.objects["cup_0"].embedding.tolist() == [0.5, -0.25]
    assert io.save(loaded, tmp_path / "again.json").read_bytes() == path.read_bytes()  # stable file


def test_values_are_rounded_and_files_stay_stable(tmp_path: Path):
    g = SceneGraph()
    g.add_object(ObjectNode("chair_0", {"chair": 2.0, "stool": 1.0}, [1.23456789, -0.00001, 0.5],
                            [0.5, 0.5, 0.9], yaw=math.pi - 1e-9,
                            observation_refs=[ObservationRef.from_matrix(1, se2_matrix(0.1, 0.2, 0.3))]))
    first = io.dumps(g)
    loaded = io.from_dict(json.loads(first))
    o = loaded.objects["chair_0"]
    assert o.center.tolist() == [1.2346, 0.0, 0.5]
    assert o.labels == {"chair": 0.666667, "stool": 0.333333}
    assert o.yaw == 3.141593  # round(pi - 1e-9, 6): kept, not wrapped to -pi
    assert io.dumps(loaded) == first
    assert '"-0.0' not in first and "NaN" not in first


def test_one_record_per_line(tmp_path: Path):
    lines = sample_graph().save(tmp_path / "sg.json").read_text().splitlines()
    assert lines[1] == f'  "schema": "{SCHEMA}",'
    assert sum('"id": "' in line and '"labels"' in line for line in lines) == 3


def test_atomic_save_keeps_the_old_file_when_replace_fails(tmp_path: Path, monkeypatch):
    path = tmp_path / "sg.json"
    sample_graph().save(path)
    before = path.read_bytes()
    bigger = sample_graph()
    bigger.add_object(ObjectNode("lamp_0", {"lamp": 1.0}, [0.5, 0.5, 0.8], [0.3, 0.3, 1.6]))

    def crash(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(MapgError, match="cannot write scene graph"):
        bigger.save(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sg.json"]  # no temp file left behind


def test_atomic_save_cleans_up_on_any_exception(tmp_path: Path, monkeypatch):
    def boom(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(KeyboardInterrupt):
        sample_graph().save(tmp_path / "sg.json")
    assert list(tmp_path.iterdir()) == []


def test_save_into_missing_directory(tmp_path: Path):
    with pytest.raises(MapgError, match="does not exist"):
        sample_graph().save(tmp_path / "nope" / "sg.json")


def write(tmp_path: Path, doc) -> Path:
    p = tmp_path / "in.json"
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


def test_other_major_version_is_refused(tmp_path: Path):
    doc = io.to_dict(sample_graph())
    doc["schema"] = "mapg-scene-graph/2"
    p = write(tmp_path, doc)
    with pytest.raises(MapgError) as e:
        SceneGraph.load(p)
    assert str(e.value) == f"{p} is a mapg-scene-graph/2 file; this version reads mapg-scene-graph/1"


def test_minor_version_and_unknown_keys_are_read(tmp_path: Path):
    doc = io.to_dict(sample_graph())
    doc["schema"] = "mapg-scene-graph/1.3"
    doc["future_top_level"] = {"x": 1}
    doc["objects"][0]["future_field"] = [1, 2, 3]
    doc["rooms"][0]["area"] = 12.0
    assert SceneGraph.load(write(tmp_path, doc)) == sample_graph()


@pytest.mark.parametrize("doc, words", [
    ([1, 2, 3], "top level is not a JSON object"),
    ({"objects": []}, "no \"schema\" field"),
    ({"nodes": [], "edges": []}, "Hydra"),
    ({"schema": "mapg-sim-gt/1"}, "from_groundtruth"),
    ({"schema": "something-else/1"}, "is a something-else/1 file"),
    ("{\"schema\": ", "not valid JSON"),
    ("{\"schema\": \"mapg-scene-graph/1\", \"floor_z\": NaN}", "non-finite"),
    ("{\"schema\": \"mapg-scene-graph/1\", \"floor_z\": 1e999}", "infinity"),
])
def test_not_a_scene_graph(tmp_path: Path, doc, words):
    with pytest.raises(MapgError, match=words):
        SceneGraph.load(write(tmp_path, doc))


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d["objects"][0].pop("center"), "objects\\[0\\] has no \"center\" field"),
    (lambda d: d["objects"][1].update(size=[1, 2]), "table_0 size must be 3 finite numbers"),
    (lambda d: d["edges"].append({"source": "cup_0", "target": "ghost_0", "relation": "near"}), "existing object"),
    (lambda d: d["edges"].append({"source": "cup_0", "target": "table_0", "relation": "under"}), "relation"),
    (lambda d: d["objects"].append(dict(d["objects"][0])), "already in the scene graph"),
])
def test_malformed_records(tmp_path: Path, mutate, words):
    doc = io.to_dict(sample_graph())
    mutate(doc)
    with pytest.raises(MapgError, match=words):
        SceneGraph.load(write(tmp_path, doc))


def test_missing_file_and_nan_on_save(tmp_path: Path):
    with pytest.raises(MapgError, match="does not exist"):
        SceneGraph.load(tmp_path / "missing.json")
    g = sample_graph()
    g.metadata["bad"] = float("nan")
    with pytest.raises(MapgError, match="metadata"):
        g.save(tmp_path / "sg.json")
    assert not (tmp_path / "sg.json").exists()
    g.metadata.pop("bad")
    g.objects["cup_0"].center = np.array([np.inf, 0.0, 0.0])  # bypassing validation is still caught
    with pytest.raises(MapgError, match="cup_0 holds a non-finite number"):
        g.save(tmp_path / "sg.json")
    assert not (tmp_path / "sg.json").exists()
