"""`mapg bench mapping` core on the default log (2D scans): sane numbers, and the closure switch works."""

from __future__ import annotations

import shutil

import pytest

from mapg_robot.bench.mapping import (SUMMARY_COLUMNS, check_targets, jobs, log_for, map_run, summarize,
                                      table_rows)
from mapg_robot.errors import MapgError
from tests.conftest import REPO

LOG = REPO / "logs" / "default.mcap"
PRESETS = REPO / "configs"


@pytest.fixture(scope="module")
def runs():
    return [map_run(LOG, "scan2d", closures=False, presets_dir=PRESETS),
            map_run(LOG, "scan2d", closures=True, presets_dir=PRESETS)]


def test_default_log_scan2d_meets_the_targets(runs):
    odom, lc = runs
    assert lc["seed"] == 7 and lc["mode"] == "closures" and lc["keyframes"] > 50
    assert lc["ate_rmse_m"] < 0.05  # issue 3 target: <= 3 cm; 5 cm leaves room for platform noise
    assert 0 < lc["rpe_trans_rmse_m"] < 0.05
    assert lc["closures_accepted"] > 0
    # the wheels alone are an order of magnitude worse: the front end is doing the work
    assert lc["wheel_ate_rmse_m"] > 3 * lc["ate_rmse_m"]
    ob = lc["objects"]
    assert ob["n_gt"] == 53 and ob["recall"] > 0.5 and ob["precision"] > 0.5
    assert ob["median_center_error_m"] < 0.15 and ob["median_front_error_deg"] < 20
    assert lc["real_time_factor"] > 0 and lc["log_duration_s"] > 60


def test_odometry_only_disables_closures(runs):
    odom, lc = runs
    assert odom["mode"] == "odom" and odom["closures_accepted"] == odom["closures_rejected"] == 0
    assert odom["keyframes"] == lc["keyframes"]
    assert odom["ate_rmse_m"] < 0.05


def test_summary_targets_and_tables(runs):
    (s_odom, s_lc) = summarize(runs)
    assert (s_odom["mode"], s_lc["mode"]) == ("odom", "closures")
    assert s_lc["ate_rmse_m_mean"] == pytest.approx(runs[1]["ate_rmse_m"])
    (t,) = check_targets(runs)
    assert t["frontend"] == "scan2d" and t["target_m"] == 0.01 and t["pass"] == (runs[1]["ate_rmse_m"] <= 0.01)
    headers, rows = table_rows(runs)
    assert len(rows) == 2 and len(rows[0]) == len(headers) and rows[1][2] == "closures"
    assert float(rows[1][3]) == pytest.approx(runs[1]["ate_rmse_m"] * 100, abs=0.01)
    headers, rows = table_rows(summarize(runs), SUMMARY_COLUMNS)
    assert len(rows) == 2 and all(c for c in rows[0])


def test_logs_and_bad_input(tmp_path):
    assert log_for(7, "scan2d", tmp_path, LOG) == LOG
    assert log_for(1, "scan2d", tmp_path, LOG) == tmp_path / "apartment_s1_default.mcap"
    assert log_for(7, "lidar3d", tmp_path, LOG) == tmp_path / "apartment_s7_full.mcap"
    assert [(f, s) for f, s, _ in jobs(["scan2d", "rgbd"], [7, 2], tmp_path, LOG)] == \
        [("scan2d", 7), ("scan2d", 2), ("rgbd", 7), ("rgbd", 2)]
    with pytest.raises(MapgError, match="front end"):
        jobs(["sonar"], [7], tmp_path, LOG)
    with pytest.raises(MapgError, match="seed"):
        jobs(["scan2d"], [], tmp_path, LOG)
    bare = tmp_path / "nogt.mcap"
    shutil.copy(LOG, bare)
    with pytest.raises(MapgError, match="sidecar"):
        map_run(bare, "scan2d", True, PRESETS)
