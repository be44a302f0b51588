"""`mapg bench motion`'s miss diagnosis (bench/motion_diag.py) and its runs' spread (motion.pool_runs),
on hand-made scenes and grids with known answers (no simulator)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from mapg_robot.bench.grounding.scene import GtObject
from mapg_robot.bench.motion import pool_runs
from mapg_robot.bench.motion_diag import cause, diagnose, free_space_report, miss_table, pose_error
from mapg_robot.mapping.grid_view import GridView


def _obj(id_, label, x, y, sx=1.0, sy=0.5):
    return GtObject(id_, label, (), None, np.array([x, y, 0.4]), np.array([sx, sy, 0.8]), 0.0, True, None)


def _scene(objects, free=None):
    res = 0.05
    shape = (100, 100)  # 5 x 5 m from (0, 0)
    f = np.ones(shape, bool) if free is None else free
    return SimpleNamespace(objects=objects, resolution=res, origin=(0.0, 0.0), pgm_free=f, pgm_occupied=~f)


def test_pose_error_is_distance_and_wrapped_yaw():
    e = pose_error((1.0, 1.0, math.pi - 0.01), (1.3, 1.4, -math.pi + 0.01))
    assert e["xy_m"] == 0.5 and abs(e["yaw_deg"] - math.degrees(0.02)) < 0.01
    assert pose_error(None, (0, 0, 0))["xy_m"] is None


def test_free_space_counts_cells_gt_free_but_live_unknown_occupied_or_free():
    scene = _scene([])
    grid = np.zeros((100, 100), np.int8)
    grid[:, :50] = -1  # x < 2.5 unknown in the live map
    grid[50:, 50:] = 100  # x >= 2.5, y >= 2.5 occupied
    fs = free_space_report(scene, GridView(grid, 0.05, (0.0, 0.0)), (2.5, 2.5), radius_m=1.0)
    half = math.pi / 2  # half the disc unknown, a quarter occupied (m^2, cell-quantised)
    assert abs(fs["gt_free_live_unknown_m2"] - half) < 0.1
    assert abs(fs["gt_free_live_occupied_m2"] - half / 2) < 0.1
    assert fs["gt_occupied_live_free_m2"] == 0.0
    assert fs["footprint"]["unknown"] > 0 and fs["footprint"]["occupied"] > 0
    none = free_space_report(scene, None, (2.5, 2.5), radius_m=1.0)  # no live map: all unknown
    assert abs(none["gt_free_live_unknown_m2"] - math.pi) < 0.1


def _query(anchor="wardrobe_1"):
    return SimpleNamespace(anchor_id=anchor, anchor2_id=None, nav_pose=[2.5, 1.5, 0.0], goal=None)


def _result(anchor_id, label):
    return {"status": "grounded", "will_move": True, "message": "going", "anchor": {"id": anchor_id, "label": label}}


def test_an_anchor_missing_from_the_live_map_is_named():
    scene = _scene([_obj("wardrobe_1", "wardrobe", 2.5, 3.5), _obj("desk_1", "desk", 1.0, 1.0)])
    graph = {"objects": [{"id": "desk_0", "label": "desk", "center": [1.0, 1.05, 0.4], "size": [1.0, 0.5, 0.8]}]}
    d = diagnose(scene, _query(), _result("desk_0", "desk"), (2.5, 1.5, 0.0), (2.5, 1.5, 0.0), None, graph)
    assert d["objects"][0]["in_live_map"] is False and d["objects"][0]["live"] == []
    assert cause({"status": "arrived", "diag": d}) == "not in the live map: wardrobe"


def test_grounding_on_another_object_is_told_from_an_offset_anchor():
    scene = _scene([_obj("wardrobe_1", "wardrobe", 2.5, 3.5), _obj("wardrobe_2", "wardrobe", 0.5, 0.5)])
    graph = {"objects": [{"id": "wardrobe_0", "label": "wardrobe", "center": [2.8, 3.5, 0.4], "size": [1, 0.5, 0.8]},
                         {"id": "wardrobe_1", "label": "wardrobe", "center": [0.5, 0.5, 0.4], "size": [1, 0.5, 0.8]}]}
    wrong = diagnose(scene, _query(), _result("wardrobe_1", "wardrobe"), None, (0, 0, 0), None, graph)
    assert wrong["grounded"]["is_gt"] == "wardrobe_2"
    assert cause({"status": "arrived", "diag": wrong}).startswith("grounded on the wrong object")
    right = diagnose(scene, _query(), _result("wardrobe_0", "wardrobe"), (2.5, 1.5, 0.0), (2.5, 1.5, 0.0), None, graph)
    assert right["objects"][0]["grounded_on_it"] and right["objects"][0]["live"][0]["offset_m"] == 0.3
    assert cause({"status": "arrived", "error_gt_m": 0.4, "diag": right}) == "anchor mapped 0.30 m off"


def test_a_pose_error_at_command_time_comes_first():
    scene = _scene([_obj("wardrobe_1", "wardrobe", 2.5, 3.5)])
    d = diagnose(scene, _query(), None, (2.0, 1.5, 0.0), (2.5, 1.5, 0.0), None, None)
    assert cause({"status": "error", "message": "x", "diag": d}).startswith("pose error 0.50 m")


def test_a_collision_is_named_first_with_where_and_how_fast():
    row = {"status": "arrived", "error_gt_m": 0.05, "collisions": 1, "diag": {"pose": {"xy_m": 0.5, "yaw_deg": 1}},
           "contacts": [[12.5, 1.0, -2.25, math.pi / 2, 0.3, 0.0, 0.1, 0.28]]}
    assert cause(row) == "collision at (1.00, -2.25) yaw 90 deg at 0.28 m/s, commanded (0.30, 0.00, 0.10)"


def test_pool_runs_reports_each_run_and_the_spread():
    def run(ok):
        rows = [{"id": f"q{i}", "text": "t", "success": s, "status": "arrived", "length_m": 1.0,
                 "error_gt_m": 0.1 if s else 0.9} for i, s in enumerate(ok)]
        return {"localisation": "tour", "stale_after_s": 0.6, "deadline_s": 0.3, "tsr": sum(ok) / len(ok),
                "successes": sum(ok), "queries": len(ok), "collisions": 0, "trajectories": len(ok),
                "violating_trajectories": 0, "runs": rows}

    p = pool_runs([run([1, 1, 1, 0]), run([1, 1, 0, 0])])
    assert p["tsr"] == 0.625 and p["tsr_min"] == 0.5 and p["tsr_max"] == 0.75 and p["tsr_mean"] == 0.625
    assert [r["tsr"] for r in p["per_run"]] == [0.75, 0.5]
    misses = miss_table(p["runs"])
    assert [(m[0], m[1]) for m in misses] == [("0", "q3"), ("1", "q2"), ("1", "q3")]


def test_the_realistic_noise_profile_reaches_a_simulator_subprocess_through_its_environment():
    import json

    from mapg_robot.config.app import load_config
    from mapg_robot.config.sim import REALISTIC_NOISE, NoiseConfig, realistic_noise

    noise = realistic_noise(NoiseConfig(enabled=False))
    assert noise.enabled and noise.lidar_2d_range_std == 0.02 and noise.odom_scale_std == 0.03
    # what bench/sim_handle.SimProcess sets for `mapg sim --live`
    cfg = load_config(None, environ={"MAPG_SIM__NOISE": json.dumps(noise.model_dump())})
    assert all(getattr(cfg.sim.noise, k) == v for k, v in REALISTIC_NOISE.items())
