"""sources.load_source: every --map kind detected by content, free space built, one clear error otherwise."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mapg_robot.config.grounding import GroundingConfig, load_grounding_config
from mapg_robot.errors import ConfigError
from mapg_robot.grounding.pipeline import Grounder
from mapg_robot.grounding.sources import SourceError, detect_kind, load_source
from mapg_robot.scenegraph import from_groundtruth
from tests.conftest import REPO

GT = REPO / "logs" / "default.gt.json"
HYDRA = REPO / "tests" / "data" / "hydra" / "apartment_yup.json"
POSE = (4.0, 7.5, 0.0)


def _map_folder(tmp_path, full: bool = True):
    d = tmp_path / "maps" / "default"
    d.mkdir(parents=True)
    g = from_groundtruth(GT)
    g.occupancy = None  # a mapped graph points at map.yaml through the folder
    g.save(d / "scene_graph.json")
    shutil.copy(REPO / "logs" / "default.gt.pgm", d / "map.pgm")
    (d / "map.yaml").write_text("image: map.pgm\nmode: trinary\nresolution: 0.05\norigin: [-0.55, -0.55, 0.0]\n"
                                "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.25\n")
    if full:
        for name in ("summary.json", "pose_graph.json"):
            (d / name).write_text("{}")
        (d / "trajectory.tum").write_text("")
    return d


def test_sim_gt_restricted_to_rooms() -> None:
    src = load_source(GT)
    assert src.kind == "sim_gt" and len(src.graph.objects) == 53 and src.freespace.source.endswith("default.gt.pgm")
    assert not src.freespace.is_free_xy(-0.3, 7.975)  # the simulator's PGM is free outside the building
    raw = load_source(GT, GroundingConfig(map_source={"rooms_margin_m": None}))
    assert raw.freespace.is_free_xy(-0.3, 7.975) and src.freespace.is_free_xy(4.0, 7.5)
    assert json.loads(json.dumps(src.to_json()))["kind"] == "sim_gt"


@pytest.mark.parametrize("full", [True, False])
def test_map_folder(tmp_path, full: bool) -> None:
    d = _map_folder(tmp_path, full)
    for p in (d, d / "map.yaml", d / "scene_graph.json"):
        src = load_source(p)
        assert src.kind == "map_folder" and src.freespace.source.endswith("map.yaml")
    res = Grounder().ground("go two meters to the right of the fridge", src.graph, src.freespace, POSE)
    assert res.status == "grounded" and res.anchor.id == "fridge_1"


def test_our_json_and_its_occupancy(tmp_path) -> None:
    g = from_groundtruth(GT)
    g.save(tmp_path / "graph.json")
    src = load_source(tmp_path / "graph.json")  # the PGM is not next to it: open space, with a note
    assert src.kind == "scene_graph" and "not found" in src.notes[0]
    shutil.copy(REPO / "logs" / "default.gt.pgm", tmp_path / "default.gt.pgm")
    src = load_source(tmp_path / "graph.json")
    assert src.freespace.source.endswith("default.gt.pgm")


def test_hydra_open_space() -> None:
    src = load_source(HYDRA)
    assert src.kind == "hydra" and "y-up" in src.notes[0]
    fs = src.freespace
    a = src.graph.objects["appliance_1"]
    assert not fs.is_free_xy(*a.center[:2])  # footprints block
    assert fs.is_free_xy(4.0, 2.0)  # between the rooms (no walls known)
    z = load_source(HYDRA, GroundingConfig(map_source={"hydra_up_axis": "z"}))
    assert "z-up" in z.notes[0]


def test_detect_kind() -> None:
    assert detect_kind({"schema": "mapg-scene-graph/1"}) == "scene_graph"
    assert detect_kind({"schema": "mapg-sim-gt/1.2"}) == "sim_gt"
    assert detect_kind({"SPARK_DSG_header": {}, "nodes": []}) == "hydra"
    assert detect_kind({"nodes": [], "edges": []}) == "hydra"
    assert detect_kind({"schema": "mapg-other/1"}) is None and detect_kind([1, 2]) is None


def test_bad_sources(tmp_path) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "other.json").write_text('{"schema": "mapg-report/1"}')
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "broken.json").write_text('{"schema": "mapg-scene-graph/1", "objects": [')
    (tmp_path / "nan.json").write_text('{"schema": "mapg-scene-graph/1", "floor_z": NaN}')
    (tmp_path / "nothing.json").write_text('{"schema": "mapg-scene-graph/1"}')
    cases = {REPO / "logs" / "default.mcap": "is not a map", tmp_path / "empty": "without scene_graph.json",
             tmp_path / "missing.json": "does not exist", tmp_path / "other.json": "mapg-report/1 file, not a map",
             tmp_path / "list.json": "not a map", tmp_path / "broken.json": "not valid JSON",
             tmp_path / "nan.json": "not a map", tmp_path / "nothing.json": "no objects and no rooms"}
    for path, words in cases.items():
        with pytest.raises(SourceError, match=words):
            load_source(path)
        try:
            load_source(path)
        except SourceError as e:
            assert "\n" not in str(e)


def test_grounding_config_sections(tmp_path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("robot:\n  base:\n    footprint_radius: 0.3\nverifier:\n  min_top_prob: 0.9\n"
                   "spatial:\n  top_k: 3\nmap_source:\n  rooms_margin_m: null\n")
    g = load_grounding_config(cfg, environ={"MAPG_VERIFIER__MAX_RETRIES": "1"})
    assert g.verifier.min_top_prob == 0.9 and g.verifier.max_retries == 1 and g.spatial.top_k == 3
    assert g.footprint_radius == 0.3 and g.map_source.rooms_margin_m is None
    assert load_grounding_config(None, environ={}).footprint_radius == 0.44
    bad = tmp_path / "bad.yaml"
    bad.write_text("verifier:\n  min_top_prob: 2\n")
    with pytest.raises(ConfigError, match="min_top_prob"):
        load_grounding_config(bad, environ={})
    bad.write_text("verifier:\n  nonsense: 1\n")
    with pytest.raises(ConfigError, match="nonsense"):
        load_grounding_config(bad, environ={})
    assert np.isclose(GroundingConfig().spatial.footprint_radius, 0.44)
