"""`mapping.start_pose` / `mapg map --initial-pose` for a fresh map: the map frame is the site's frame.

The default log's robot starts at (1.0, 4.705, 0) in the simulator's world; mapped with that
start pose, the trajectory and the objects come out in world coordinates (checked against the
log's ground truth), the same map as without it moved by exactly that pose. A resumed map keeps
its own frame: a start pose there is refused in one sentence.
"""

from __future__ import annotations

import json
import math

import numpy as np

from mapg_robot.msgs.geometry import se2_matrix
from tests.conftest import REPO
from tests.test_map_resume import _main

START = (1.0, 4.705, 0.0)
END_S = "12"


def _tum(folder) -> np.ndarray:
    return np.loadtxt(folder / "trajectory.tum", ndmin=2)[:, 1:3]


def test_a_start_pose_puts_the_map_in_the_site_frame(tmp_path, monkeypatch):
    log = str(REPO / "logs/default.mcap")
    plain, placed = tmp_path / "plain", tmp_path / "placed"
    assert _main("map", log, "--end", END_S, "--out", str(plain))[0] == 0
    code, err = _main("map", log, "--end", END_S, "--initial-pose", ",".join(map(str, START)), "--out", str(placed))
    assert code == 0, err
    xy_plain, xy_placed = _tum(plain), _tum(placed)
    assert np.allclose(xy_placed[0], START[:2], atol=0.02)
    moved = (se2_matrix(*START)[:2, :2] @ xy_plain.T).T + np.array(START[:2])
    assert np.abs(moved - xy_placed).max() < 0.02  # the same map, moved by the start pose
    gt = json.loads((REPO / "logs/default.gt.json").read_text())
    mapped = json.loads((placed / "scene_graph.json").read_text())["objects"]
    assert mapped
    errs = [min(math.dist(o["center"][:2], g["center"][:2]) for g in gt["objects"] if g["label"] == o["label"])
            for o in mapped if any(g["label"] == o["label"] for g in gt["objects"])]
    assert np.median(errs) < 0.1, errs  # world coordinates, not the robot's start frame
    resolved = (placed / "config.resolved.yaml").read_text()
    assert "start_pose" in resolved and "4.705" in resolved

    monkeypatch.setenv("MAPG_MAPPING__START_POSE", "[1.0, 4.705, 0.0]")
    code, err = _main("map", log, "--start", END_S, "--end", "20", "--resume", str(placed), "--out", str(tmp_path / "r"))
    assert code != 0 and "resumed map keeps its own frame" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def test_a_bad_initial_pose_is_one_sentence(tmp_path):
    code, err = _main("map", str(REPO / "logs/default.mcap"), "--initial-pose", "1,north", "--out", str(tmp_path / "x"))
    assert code != 0 and "x,y,yaw" in err and "Traceback" not in err
