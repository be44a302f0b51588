"""Rooms segmented from a Hydra graph's places come from the on-disk cache when it holds them
(rooms_cache.py): the very rooms, names and object assignments of a fresh segmentation, another
grid or a damaged file segments again, and a cache hit imports no scipy.ndimage."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.grounding import rooms_cache as RC

REPO = Path(__file__).resolve().parent.parent
ZED = REPO / "tests" / "data" / "hydra" / "zed_places2d.json"  # 2D places, no room layer


def _floor() -> np.ndarray:
    g = np.full((60, 90), 100, dtype=np.int8)
    g[5:55, 5:40] = 0  # two rooms joined by a door
    g[5:55, 45:85] = 0
    g[28:34, 40:45] = 0
    return g


def _rooms(rooms):
    return [(r.id, r.label, r.polygon.tolist()) for r in rooms]


def test_cached_rooms_are_the_segmentation(tmp_path, monkeypatch):
    from mapg_robot.mapping.rooms import segment_rooms

    g = _floor()
    fresh = segment_rooms(g, 0.05, (1.0, -2.0))
    assert len(fresh) == 2
    first = RC.segmented(g, 0.05, (1.0, -2.0), tmp_path)
    path = RC.rooms_path(RC.rooms_key(g, 0.05, (1.0, -2.0)), tmp_path)
    assert path.is_file()
    monkeypatch.setattr("mapg_robot.mapping.rooms.segment_rooms", lambda *a, **k: pytest.fail("segmented again"))
    again = RC.segmented(g, 0.05, (1.0, -2.0), tmp_path)
    assert _rooms(first) == _rooms(fresh) == _rooms(again)  # polygons bit for bit


def test_another_grid_or_a_damaged_file_segments_again(tmp_path):
    g = _floor()
    RC.segmented(g, 0.05, (0.0, 0.0), tmp_path)
    k0 = RC.rooms_key(g, 0.05, (0.0, 0.0))
    g2 = g.copy()
    g2[28:34, 40:45] = 100  # the door closed
    assert RC.rooms_key(g2, 0.05, (0.0, 0.0)) != k0
    assert RC.rooms_key(g, 0.05, (0.05, 0.0)) != k0 and RC.rooms_key(g, 0.1, (0.0, 0.0)) != k0
    path = RC.rooms_path(k0, tmp_path)
    path.write_text("{not json")
    assert len(RC.segmented(g, 0.05, (0.0, 0.0), tmp_path)) == 2  # damaged: segmented and written again
    assert json.loads(path.read_text())["key"] == k0
    doc = json.loads(path.read_text())
    doc["version"] = RC.CACHE_VERSION + 1
    path.write_text(json.dumps(doc))
    assert RC._read(path, k0) is None


def test_an_unwritable_cache_only_keeps_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert len(RC.segmented(_floor(), 0.05, (0.0, 0.0), blocker)) == 2  # rooms/ cannot be made under a file


def test_a_hydra_graph_gets_the_same_rooms_from_the_cache_without_scipy_ndimage(tmp_path):
    code = ("import json, sys\n"
            "from mapg_robot.grounding.sources import load_source\n"
            f"g = load_source({str(ZED)!r}).graph\n"
            "print(json.dumps({'rooms': [(r.id, r.label, r.polygon.tolist()) for r in g.rooms.values()],"
            " 'objects': [(o.id, o.room) for o in g.objects.values()],"
            " 'ndimage': 'scipy.ndimage' in sys.modules}))\n")
    env = {**os.environ, "MAPG_CACHE_DIR": str(tmp_path)}
    runs = [json.loads(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                      check=True, cwd=REPO).stdout) for _ in range(2)]
    assert runs[0]["ndimage"] and not runs[1]["ndimage"]  # segmented, then read back
    assert list((tmp_path / "rooms").glob("rooms-*.json"))
    assert runs[0]["rooms"] == runs[1]["rooms"] and runs[0]["objects"] == runs[1]["objects"]
