"""`mapg bench slam` plumbing: log discovery, conversion cache, error sentences, the report of a map folder,
and one real run of the bench (mapg map in a subprocess) on a copy of the default log."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.bench.map_run import error_sentence, map_command
from mapg_robot.bench.slam import (LogSource, bench_log, discover_logs, ensure_mcap, read_map_dir, relations_for,
                                   table_rows)
from mapg_robot.errors import MapgError
from tests.conftest import REPO

LOG = REPO / "logs" / "default.mcap"
RELATIONS = REPO / "logs" / "default.relations"
CARMEN = """PARAM robot_front_laser_max 50.0 nohost 0.0
ODOM 0.0 0.0 0.0 0.0 0.0 0.0 1000.000000 nohost 0.0
FLASER 3 1.0 2.0 3.0 0.0 0.0 0.0 0.0 0.0 0.0 1000.100000 nohost 0.0
FLASER 3 1.0 2.0 3.0 0.1 0.0 0.0 0.1 0.0 0.0 1000.200000 nohost 0.0
"""


def test_discovery_names_and_relations(tmp_path):
    (tmp_path / "intel.clf.bz2").write_bytes(b"BZh9")
    (tmp_path / "fr079.clf").write_text(CARMEN)
    (tmp_path / "fr079.relations").write_text("0 1 0 0 0 0 0 0\n")
    (tmp_path / "intel.clf.relations").write_text("0 1 0 0 0 0 0 0\n")
    (tmp_path / "aces.log").write_text(CARMEN)
    (tmp_path / "notes.log").write_text("just a text file\n")  # a .log that is not CARMEN
    (tmp_path / "README.md").write_text("# logs")
    (tmp_path / "LICENSE").write_text("CC-BY")
    (tmp_path / "run1.bag").write_bytes(b"#ROSBAG V2.0\n")
    bag = tmp_path / "rosbag2_x"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {relative_file_paths: [rosbag2_x_0.mcap]}")
    (bag / "rosbag2_x_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    shutil.copyfile(LOG, tmp_path / "default.mcap")
    logs = discover_logs(tmp_path)
    assert [(s.name, s.kind) for s in logs] == [("aces", "carmen"), ("default", "mcap"), ("fr079", "carmen"),
                                                ("intel", "carmen"), ("rosbag2_x", "ros2"), ("run1", "ros1")]
    by = {s.name: s for s in logs}
    assert relations_for(by["fr079"]) == tmp_path / "fr079.relations"
    assert relations_for(by["intel"]) == tmp_path / "intel.clf.relations"
    assert relations_for(by["default"]) is None
    assert [s.name for s in discover_logs(tmp_path, ["intel", "default"])] == ["intel", "default"]
    with pytest.raises(MapgError, match="no log named nope"):
        discover_logs(tmp_path, ["nope"])
    with pytest.raises(MapgError, match="does not exist"):
        discover_logs(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(MapgError, match="holds no logs"):
        discover_logs(tmp_path / "empty")


def test_conversion_is_cached_until_the_source_changes(tmp_path):
    src = tmp_path / "tiny.clf"
    src.write_text(CARMEN)
    log = LogSource("tiny", src, "carmen")
    out, converted, warning = ensure_mcap(log, tmp_path / "cache")
    assert out == tmp_path / "cache" / "tiny.mcap" and converted and warning is None and out.stat().st_size > 0
    assert ensure_mcap(log, tmp_path / "cache")[1] is False  # newer than its source: kept
    later = time.time() + 5
    os.utime(src, (later, later))
    assert ensure_mcap(log, tmp_path / "cache")[1] is True
    assert ensure_mcap(LogSource("default", LOG, "mcap"), tmp_path / "cache") == (LOG, False, None)  # as is
    bad = tmp_path / "bad.clf"
    bad.write_text("nothing a converter knows\n")
    with pytest.raises(MapgError):
        ensure_mcap(LogSource("bad", bad, "carmen"), tmp_path / "cache")


def test_map_command_passes_a_config_only_when_given():
    cmd = map_command(Path("a.mcap"), Path("maps/a"))
    assert cmd[:3] == [sys.executable, "-m", "mapg_robot"] and cmd[3:] == ["map", "a.mcap", "--out", "maps/a"]
    assert map_command(Path("a.mcap"), Path("maps/a"), Path("c.yaml"))[-2:] == ["-c", "c.yaml"]


def test_error_sentences():
    out = "\x1b[2Kmapping \x1b[32m━━━\x1b[0m 10/20\r\n\x1b[1;31merror:\x1b[0m log x.mcap has no /scan topic\n"
    assert error_sentence(out, 1) == "log x.mcap has no /scan topic"
    assert error_sentence("internal error: ValueError: boom (set MAPG_DEBUG=1 for the traceback)\n", 3) \
        == "internal error: ValueError: boom (set MAPG_DEBUG=1 for the traceback)"
    box = ("Usage: mapg map [OPTIONS] LOG\n╭─ Error ──────────────╮\n"
           "│ No such option: -x   │\n╰──────────────────────╯\n")
    assert error_sentence(box, 2) == "No such option: -x"
    assert error_sentence("", 1) == "mapg map exited with code 1"
    assert error_sentence("anything", -9) == "mapg map was killed by signal 9"


def fake_map_dir(d: Path) -> Path:
    """A map folder as mapg map writes it, with a square room seen twice, 100 s apart, 0.2 m off."""
    from tests.test_map_quality import room_seen_twice

    d.mkdir(parents=True)
    T, pts, offs, st = room_seen_twice(shift=(0.2, 0.2))
    np.savez_compressed(d / "pose_graph.npz", kf_T_map_base=T, points=pts, points_offsets=offs, kf_stamp_ns=st,
                        meta=np.frombuffer(b"{}", dtype=np.uint8))
    (d / "summary.json").write_text(json.dumps({
        "log_duration_s": 120.0, "wall_s": 4.0, "real_time_factor": 30.0, "frontend": "scan2d", "keyframes": 2,
        "loop_closures_accepted": 1, "loop_closures_rejected": 3, "frontend_stats": {"scans": 600, "frames": 600}}))
    rows = [[s * 1e-9] + list(T[i, :3, 3]) + [0, 0, 0, 1] for i, s in enumerate(st)]
    np.savetxt(d / "trajectory.tum", rows)
    return d


def test_report_of_a_map_folder(tmp_path):
    d = fake_map_dir(tmp_path / "maps" / "room")
    rel = tmp_path / "room.relations"
    rel.write_text(f"{1_700_000_000:.6f} {1_700_000_100:.6f} 2.2 -0.5 0 0 0 0\n")
    row = read_map_dir(d, rel)
    assert (row["scans"], row["keyframes"], row["closures_accepted"], row["closures_rejected"]) == (600, 2, 1, 3)
    assert row["real_time_factor"] == 30.0 and row["log_duration_s"] == 120.0
    assert row["quality"]["mean_m"] == pytest.approx(0.2, abs=0.02) and row["quality"]["reobserved_fraction"] > 0.9
    assert row["relations"]["count_scored"] == 1 and row["relations"]["trans_mean_m"] == pytest.approx(0.2, abs=1e-6)
    json.dumps(row)  # JSON-ready
    row.update(name="room", status="ok")
    failed = {"name": "broken", "status": "failed", "error": "log broken.mcap is not an MCAP file"}
    headers, cells = table_rows([row, failed])
    assert len(cells) == 2 and all(len(c) == len(headers) for c in cells)
    ok = dict(zip(headers, cells[0]))
    assert ok["closures acc/rej"] == "1/3" and ok["scans"] == "600" and ok["x real time"] == "30.0"
    assert float(ok["revisit mean / median / p90 (cm)"].split(" / ")[0]) == pytest.approx(20, abs=2)
    assert ok["relations (m, deg)"].startswith("0.200") and ok["status"] == "ok"
    bad = dict(zip(headers, cells[1]))
    assert bad["log"] == "broken" and bad["status"] == "failed" and bad["keyframes"] == "n/a"
    # without a relations file, or one that cannot be scored: n/a, not a failure
    assert read_map_dir(d)["relations"] is None
    rel.write_text("5 6 0 0 0 0 0 0\n")
    row = read_map_dir(d, rel)
    headers, (cells,) = table_rows([{**row, "name": "r", "status": "ok"}])
    assert "error" in row["relations"] and dict(zip(headers, cells))["relations (m, deg)"] == "n/a"
    with pytest.raises(MapgError, match="summary.json"):
        read_map_dir(tmp_path)


def test_failed_log_is_a_row(tmp_path):
    bad = tmp_path / "broken.mcap"
    bad.write_bytes(b"garbage")
    row = bench_log(LogSource("broken", bad, "mcap"), tmp_path / "cache")
    assert row["status"] == "failed" and row["returncode"] == 1
    assert "not an MCAP file" in row["error"] and "\n" not in row["error"]
    assert Path(row["map_log"]).is_file()


def test_bench_slam_on_the_default_log(tmp_path):
    """The command as a user runs it: a folder with a copy of the default log (+ relations) and a broken
    log; the report has both rows, the good one with numbers, and the exit code is 1."""
    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copyfile(LOG, logs / "default.mcap")
    shutil.copyfile(RELATIONS, logs / "default.relations")
    (logs / "broken.mcap").write_bytes(b"garbage")
    report, pictures = tmp_path / "out" / "bench_slam.json", tmp_path / "pics"
    res = subprocess.run([sys.executable, "-m", "mapg_robot", "bench", "slam", "--logs", str(logs), "--cache",
                          str(tmp_path / "cache"), "--report", str(report), "--pictures", str(pictures)],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "1 of 2 logs failed: broken" in res.stderr
    rows = {r["name"]: r for r in json.loads(report.read_text())["logs"]}
    assert rows["broken"]["status"] == "failed" and "MCAP" in rows["broken"]["error"]
    r = rows["default"]
    assert r["status"] == "ok" and r["keyframes"] > 50 and r["closures_accepted"] > 0 and r["scans"] > 1000
    assert r["command"].endswith("--out " + str(tmp_path / "cache" / "maps" / "default"))  # no -c: none given
    q = r["quality"]
    assert q["reobserved_fraction"] > 0.3 and q["mean_m"] < 0.03  # a 1 cm-ATE map
    assert r["relations"]["count_scored"] > 50 and r["relations"]["trans_mean_m"] < 0.1
    assert (pictures / "default_map.png").is_file()
    assert "default" in res.stdout and "revisit" in res.stdout
