"""`mapg map` end to end on a short simulated log: outputs, load-back, atomicity under kill -9, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from mapg_robot.mapping.map_store import open_map_dir
from mapg_robot.mapping.occupancy import load_map
from mapg_robot.scenegraph.model import SceneGraph
from tests.conftest import REPO

MAPG = [sys.executable, "-m", "mapg_robot"]


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("maplog")
    log = d / "s5.mcap"
    subprocess.run([*MAPG, "sim", "--seed", "5", "--duration", "12", "--out", str(log)], check=True,
                   capture_output=True, cwd=REPO, timeout=300)
    return log


def _map(log, out, **kw):
    return subprocess.run([*MAPG, "map", str(log), "--out", str(out)], capture_output=True, text=True, cwd=REPO,
                          timeout=300, **kw)


def test_map_writes_every_output_and_loads_back(short_log, tmp_path):
    out = tmp_path / "maps" / "s5"
    p = _map(short_log, out)
    assert p.returncode == 0, p.stderr
    d = open_map_dir(out)
    for name in ("trajectory.tum", "pose_graph.npz", "map.pgm", "map.yaml", "scene_graph.json",
                 "config.resolved.yaml", "map.png", "summary.json"):
        assert (d / name).stat().st_size > 0, name
    summary = json.loads((d / "summary.json").read_text())
    assert summary["format"] == "mapg-map/1" and summary["keyframes"] > 5
    assert summary["ate_rmse_m"] < 0.05  # the log's GT sidecar is found next to it
    graph = SceneGraph.load(d / "scene_graph.json")
    assert len(graph.objects) >= 5 and graph.occupancy.pgm == "map.pgm"
    view = load_map(d / "map.yaml")
    assert view.grid.shape[0] > 20 and (view.grid == 0).sum() > 1000 and (view.grid == 100).sum() > 100
    # trajectory.tum: a pose at every scan's header stamp (two lidars at 10 Hz for 12 s); keyframes.tum: the keyframes
    import numpy as np

    from mapg_robot.logio.reader import read_messages
    from mapg_robot.msgs.typestore import deserialize

    traj, kfs = np.loadtxt(d / "trajectory.tum"), np.loadtxt(d / "keyframes.tum")
    assert len(kfs) == summary["keyframes"] and len(traj) >= 200 and len(traj) > 4 * len(kfs)
    assert np.all(np.diff(traj[:, 0]) > 0) and 0.04 < np.median(np.diff(traj[:, 0])) < 0.06
    scans = [deserialize(m.cdr, m.msgtype).header.stamp for m in read_messages(short_log, {"/scan_left", "/scan_right"})]
    stamps = {round(s.sec + s.nanosec * 1e-9, 6) for s in scans}
    assert {round(t, 6) for t in traj[:, 0]} <= stamps and len(traj) > 0.95 * len(stamps)
    # ... so the simulator's Freiburg relations (NAME.relations) are all scorable, to about a centimetre
    from mapg_robot.eval.relations import load_relations, relations_error

    r = relations_error(traj, load_relations(short_log.with_suffix(".relations")))
    assert r.count_scored == r.count_total >= 8 and r.trans_mean_m < 0.03 and r.rot_mean_deg < 1.5


def test_kill_at_any_moment_never_leaves_a_corrupt_map(short_log, tmp_path):
    out = tmp_path / "maps" / "k"
    assert _map(short_log, out).returncode == 0
    before = (out / "summary.json").read_text()
    for delay in (0.5, 1.5, 3.0, 4.5, 6.0):
        proc = subprocess.Popen([*MAPG, "map", str(short_log), "--out", str(out)], cwd=REPO,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        d = open_map_dir(out)  # recovers a half-swapped folder
        summary = json.loads((d / "summary.json").read_text())
        assert summary["format"] == "mapg-map/1"
        SceneGraph.load(d / "scene_graph.json")
        load_map(d / "map.yaml")
        assert summary["source"] == json.loads(before)["source"]
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".k.partial") and
                os.path.exists(f"/proc/{p.name.rsplit('-', 1)[-1]}")]


def test_log_without_scans_is_one_sentence(tmp_path, small_log):
    path, _ = small_log
    p = _map(path, tmp_path / "m")
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert "no keyframes" in p.stderr or "no usable scans" in p.stderr
    assert not (tmp_path / "m").exists()


def test_map_with_the_3d_lidar_front_end(tmp_path):
    log = tmp_path / "full.mcap"
    subprocess.run([*MAPG, "sim", "--seed", "7", "--profile", "full", "--duration", "6", "--out", str(log)],
                   check=True, capture_output=True, cwd=REPO, timeout=300)
    out = tmp_path / "maps" / "full"
    p = subprocess.run([*MAPG, "map", str(log), "--out", str(out), "--frontend", "lidar3d"], capture_output=True,
                       text=True, cwd=REPO, timeout=300)
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frontend"] == "lidar3d" and summary["keyframes"] >= 3
    assert summary["ate_rmse_m"] < 0.10


def test_the_next_map_cleans_what_dead_writers_left_and_never_a_live_ones(short_log, tmp_path):
    from mapg_robot.mapping.map_store import clean_stale

    out = tmp_path / "maps" / "c"
    dead = subprocess.Popen(["true"])
    dead.wait()  # a pid no process has now
    left = [out.parent / f".c.partial-{dead.pid}", out.parent / f".c.old-{dead.pid}"]
    live = out.parent / f".c.partial-{os.getpid()}"  # this process is running: a writer at work
    for d in [*left, live]:
        d.mkdir(parents=True)
        (d / "summary.json").write_text("{}")
    assert clean_stale(out) == [left[0]]  # no map yet: the .old folder is what open_map_dir would restore
    assert left[1].exists() and live.exists()
    left[0].mkdir()  # killed once more
    p = _map(short_log, out)
    assert p.returncode == 0, p.stderr
    assert f"note: removed {left[0]}" in p.stderr and not left[0].exists()
    assert clean_stale(out) == [left[1]]  # the map is back: the dead writer's .old folder goes too
    assert live.exists()
