"""`mapg bench slam --drift-yaw-deg-s`: a small synthetic CARMEN log (a 180-degree laser driving circles
in a furnished room) mapped clean and with drifting wheel odometry, as a user runs the command."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np

from mapg_robot.bench.slam_drift import DriftModel, drift_tag
from tests.test_map_scan2d import cast_ranges, room_segments

HZ = 5.0
SECONDS = 40.0
RADIUS, SPEED = 1.2, 0.3  # m, m/s: a lap in 25 s
CENTRE = (-0.5, -0.5)


def _write_carmen(path) -> None:
    """ODOM + FLASER (181 beams, 1 deg) at 5 Hz; the odometry is exact (the drift is the bench's)."""
    segs = room_segments(0)
    ang = np.radians(np.arange(-90, 91))
    rng = np.random.default_rng(3)
    w = SPEED / RADIUS
    lines = ["PARAM robot_front_laser_max 50.0 nohost 0.0"]
    for k in range(int(SECONDS * HZ) + 1):
        t = k / HZ
        a = w * t
        x, y, th = CENTRE[0] + RADIUS * math.sin(a), CENTRE[1] - RADIUS * math.cos(a), a  # starts heading +x
        r = cast_ranges(x, y, th, ang, segs)
        r = np.where(np.isfinite(r), r + rng.normal(0, 0.005, r.shape), 81.9)
        stamp = 1000.0 + t
        pose = f"{x:.6f} {y:.6f} {th:.6f}"
        lines.append(f"ODOM {pose} {SPEED:.3f} {w:.6f} 0.0 {stamp:.6f} nohost {stamp:.6f}")
        lines.append(f"FLASER {len(r)} " + " ".join(f"{v:.3f}" for v in r) + f" {pose} {pose} {stamp + 0.001:.6f} nohost "
                     f"{stamp + 0.001:.6f}")
    path.write_text("\n".join(lines) + "\n")


def test_bench_slam_maps_a_drifted_copy_next_to_each_log_and_scores_it_against_the_clean_map(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    _write_carmen(logs / "room.clf")
    report = tmp_path / "bench.json"
    res = subprocess.run([sys.executable, "-m", "mapg_robot", "bench", "slam", "--logs", str(logs), "--cache",
                          str(tmp_path / "cache"), "--report", str(report), "--drift-yaw-deg-s", "0.5",
                          "--drift-scale", "0"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    rep = json.loads(report.read_text())
    tag = drift_tag(DriftModel(yaw_bias_deg_s=0.5, scale_error=0.0))
    assert tag == "drift-yaw0.5-scale0" and rep["meta"]["drift"]["yaw_bias_deg_s"] == 0.5
    rows = {r["name"]: r for r in rep["logs"]}
    assert list(rows) == ["room", f"room+{tag}"]
    clean, drifted = rows["room"], rows[f"room+{tag}"]
    assert clean["status"] == drifted["status"] == "ok" and clean.get("drift") is None
    d = drifted["drift"]
    # the copy's wheels are off by the bias over the log (0.5 deg/s x 40 s = 20 deg, 0.44 m at the end) ...
    assert abs(abs(d["odom_final_offset_deg"]) - 0.5 * SECONDS) < 0.5, d
    assert d["odom_final_offset_m"] > 0.3, d
    # ... and the scans hold the map to the clean one's (0.4 / 0.6 cm here)
    assert d["vs_clean_matched"] == drifted["keyframes"] > 20
    assert d["vs_clean_mean_m"] < 0.02 and d["vs_clean_max_m"] < 0.05, d
    assert drifted["mcap"].endswith(f"room.{tag}.mcap") and drifted["command"].endswith(
        str(tmp_path / "cache" / "maps" / f"room+{tag}"))
    assert f"room+{tag}" in res.stdout and "from the clean map" in res.stdout


def test_the_drifted_copy_is_cached_until_its_source_changes(tmp_path):
    import os

    from mapg_robot.bench.slam_drift import drifted_copy
    from tests.test_bench_slam_drift import _write_log

    src = tmp_path / "still.mcap"
    _write_log(src, 10.0)
    model = DriftModel(yaw_bias_deg_s=1.0, scale_error=0.0)
    out, rep = drifted_copy(src, tmp_path / "cache", model)
    assert out == tmp_path / "cache" / f"still.{drift_tag(model)}.mcap" and abs(rep["final_offset_yaw_deg"] - 10.0) < 1e-6
    t = out.stat().st_mtime_ns
    again, rep2 = drifted_copy(src, tmp_path / "cache", model)
    assert again == out and out.stat().st_mtime_ns == t and rep2 == rep  # reused, report from beside it
    os.utime(src, ns=(t + 10**9, t + 10**9))  # the source is newer: made again
    drifted_copy(src, tmp_path / "cache", model)
    assert out.stat().st_mtime_ns != t
    assert drift_tag(DriftModel(yaw_noise_deg_sqrt_s=0.1, seed=4)) == "drift-yaw0.5-scale0.03-noise0.1-seed4"
