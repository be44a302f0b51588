"""Relocalisation against a saved map and `mapg map --resume` (issue 3, item 4).

Unit tests: MapMatcher / SessionRelocalizer on ray-cast scans of small synthetic floor plans
with known poses. Integration: map the first 40 s of logs/default.mcap, then resume with the
rest of the log after a simulated reboot (its /odom and /tf odom->base_link moved by a rigid
transform), an incompatible map version, and a log of another apartment.
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.mapping.pose_graph import Keyframe
from mapg_robot.mapping.relocalize import MapMatcher, RelocalizationError, RelocalizeConfig, SessionRelocalizer
from mapg_robot.mapping.types import OdometryStep
from mapg_robot.msgs.geometry import se2_matrix, yaw_of
from tests.conftest import REPO

SPLIT_S = 40.0
T_REBOOT = se2_matrix(3.0, -2.0, 1.2)  # the new odom frame after the "reboot", arbitrary


# ---------------------------------------------------------------------------- synthetic worlds
def _box(x0, y0, x1, y1):
    return [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))]


# An L-shaped flat with a few pieces of furniture: no symmetry.
FLAT = _box(0, 0, 10, 6) + [((6, 0), (6, 3.5)), ((0, 4), (3, 4)), ((4, 4), (6, 4))] + _box(7.5, 4.2, 8.5, 5.2) \
    + _box(1.0, 1.0, 1.8, 1.5) + _box(8.0, 1.0, 9.2, 1.6)
OTHER = _box(0, 0, 7, 9) + [((3, 0), (3, 5)), ((3, 7), (7, 7))] + _box(5, 2, 6, 2.6)
EMPTY_ROOM = _box(0, 0, 8, 4)  # symmetric under a half turn about its center


def _scan(walls, x, y, yaw, noise_m=0.0, seed=0, max_range=10.0) -> np.ndarray:
    """(N, 3) base_link returns of a 360-beam planar lidar at (x, y, yaw) among wall segments."""
    ang = np.deg2rad(np.arange(0.0, 360.0, 1.0))
    d = np.stack([np.cos(ang + yaw), np.sin(ang + yaw)], axis=1)
    best = np.full(len(ang), np.inf)
    for (ax, ay), (bx, by) in walls:
        e = np.array([bx - ax, by - ay])
        w = np.array([ax - x, ay - y])
        den = d[:, 0] * (-e[1]) - d[:, 1] * (-e[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * (-e[1]) - w[1] * (-e[0])) / den
            u = (d[:, 0] * w[1] - d[:, 1] * w[0]) / den
        ok = (np.abs(den) > 1e-9) & (t > 0) & (u >= 0) & (u <= 1)
        best = np.where(ok & (t < best), t, best)
    keep = best <= max_range
    r = best[keep] + np.random.default_rng(seed).normal(0.0, noise_m, keep.sum())
    return np.column_stack([r * np.cos(ang[keep]), r * np.sin(ang[keep]), np.full(keep.sum(), 0.3)])


def _keyframes(walls, poses) -> list[Keyframe]:
    out = []
    for i, (x, y, yaw) in enumerate(poses):
        T = se2_matrix(x, y, yaw)
        out.append(Keyframe(i, i * 10**9, T, T.copy(), _scan(walls, x, y, yaw, 0.005, seed=i)))
    return out


FLAT_PATH = [(1.5, 2.5, 0.0), (3.0, 2.5, 0.2), (4.5, 2.0, 0.0), (5.2, 3.0, 1.5), (5.0, 5.0, 2.5), (2.0, 5.0, 3.1),
             (7.0, 5.5, -0.3), (8.5, 3.0, -1.4), (8.5, 2.5, 3.0)]


def _pose_error(T_est, T_true) -> tuple[float, float]:
    d = np.linalg.inv(T_true) @ T_est
    return float(np.hypot(d[0, 3], d[1, 3])), abs(math.degrees(yaw_of(d)))


def test_match_finds_the_pose_between_saved_keyframes():
    m = MapMatcher(_keyframes(FLAT, FLAT_PATH))
    T_true = se2_matrix(3.7, 1.6, 2.4)  # not a keyframe pose; turned the other way
    a = m.match(_scan(FLAT, 3.7, 1.6, 2.4, 0.01, seed=99))
    assert a.accepted, a.reason
    dt, dyaw = _pose_error(a.best.T_map_base, T_true)
    assert dt < 0.03 and dyaw < 0.5
    assert a.best.in_free < 0.02


def test_an_initial_guess_narrows_the_search():
    m = MapMatcher(_keyframes(FLAT, FLAT_PATH))
    T_true = se2_matrix(8.0, 2.8, -1.0)
    a = m.match(_scan(FLAT, 8.0, 2.8, -1.0, 0.01, seed=5), guess=se2_matrix(7.4, 3.3, -0.8))
    assert a.accepted, a.reason
    assert _pose_error(a.best.T_map_base, T_true)[0] < 0.03
    far = m.match(_scan(FLAT, 8.0, 2.8, -1.0, 0.01, seed=5), guess=se2_matrix(1.5, 2.5, 2.0))  # wrong guess
    assert not far.accepted


def test_a_symmetric_place_is_ambiguous_and_rejected():
    m = MapMatcher(_keyframes(EMPTY_ROOM, [(1.0, 2.0, 0.0), (4.0, 1.5, 0.5), (7.0, 2.0, 3.0)]))
    a = m.match(_scan(EMPTY_ROOM, 4.0, 2.0, 0.3, 0.005, seed=3))  # the center: a half turn looks the same
    assert not a.accepted and a.reason.startswith("ambiguous"), a.reason


def test_a_scan_of_another_place_is_rejected():
    m = MapMatcher(_keyframes(FLAT, FLAT_PATH))
    for k, (x, y, yaw) in enumerate([(1.5, 1.5, 0.0), (5.0, 8.0, 1.0), (4.5, 4.0, -2.0)]):
        a = m.match(_scan(OTHER, x, y, yaw, 0.01, seed=k))
        assert not a.accepted, (x, y, a.reason)


def _steps(walls, poses, T_odom_map) -> list[OdometryStep]:
    """Front-end steps in an odom frame unrelated to the map's (T_odom_map)."""
    return [OdometryStep(i * 10**8, T_odom_map @ se2_matrix(x, y, yaw), _scan(walls, x, y, yaw, 0.01, seed=50 + i))
            for i, (x, y, yaw) in enumerate(poses)]


def test_session_relocalizer_returns_the_buffer_and_t_map_odom():
    T_odom_map = se2_matrix(-4.0, 7.0, 2.0)
    poses = [(6.5, 1.2 + 0.1 * i, 1.6) for i in range(8)]
    reloc = SessionRelocalizer(MapMatcher(_keyframes(FLAT, FLAT_PATH), RelocalizeConfig(probe_every_m=0.3)))
    steps = _steps(FLAT, poses, T_odom_map)
    out = [reloc.push(s) for s in steps]
    k = next(i for i, o in enumerate(out) if o is not None)
    assert all(o is None for o in out[:k]) and [id(s) for s in out[k]] == [id(s) for s in steps[:k + 1]]
    assert all(len(o) == 1 and o[0] is s for o, s in zip(out[k + 1:], steps[k + 1:]))  # then passed through
    dt, dyaw = _pose_error(reloc.T_map_odom, np.linalg.inv(T_odom_map))
    assert dt < 0.03 and dyaw < 0.5


def test_session_relocalizer_gives_up_after_max_attempts():
    reloc = SessionRelocalizer(MapMatcher(_keyframes(FLAT, FLAT_PATH), RelocalizeConfig(max_attempts=2, probe_every_m=0.2)))
    poses = [(1.5 + 0.25 * i, 1.5, 0.0) for i in range(6)]
    with pytest.raises(RelocalizationError, match="in 2 probes"):
        for s in _steps(OTHER, poses, np.eye(4)):
            reloc.push(s)
    assert len(reloc.attempts) == 2 and not reloc.done


def test_saved_objects_fuse_with_new_detections_and_keep_their_ids():
    from mapg_robot.mapping.objects import ObjectFusion
    from mapg_robot.mapping.resume_objects import SavedObjects
    from mapg_robot.msgs.detections import Detection
    from mapg_robot.scenegraph.model import ObjectNode, SceneGraph
    from mapg_robot.scenegraph.refs import ObservationRef

    poses = {0: se2_matrix(0, 0, 0), 1: se2_matrix(1, 0, 0)}
    refs = [ObservationRef(0, (2.0, 1.0, 0.4), stamp_ns=10), ObservationRef(1, (1.0, 1.0, 0.4), stamp_ns=20)]
    saved = SceneGraph(objects={"chair_7": ObjectNode("chair_7", {"chair": 1.0}, [2.0, 1.0, 0.4], [0.5, 0.5, 0.8],
                                                      observations=2, observation_refs=refs)})
    fusion = ObjectFusion()
    so = SavedObjects(saved, fusion, poses)
    assert so.replayed == ["chair_7"] and list(so.rename.values()) == ["chair_7"] and not so.base.objects
    T_map_kf = se2_matrix(3, 0, math.pi)  # a new session's keyframe sees the chair again and a table
    for k, stamp in enumerate((30, 40)):
        fusion.add_detections(stamp, 2, T_map_kf, np.eye(4), [
            Detection([("chair", 0.8)], se2_matrix(1.0 + 0.01 * k, -1.0, 0.0, 0.4), np.array([0.5, 0.5, 0.8])),
            Detection([("table", 0.9)], se2_matrix(1.0, 1.5, 0.0, 0.4), np.array([1.2, 0.8, 0.75]))])
    g = so.scene_graph(fusion, [], None, near_m=1.0)
    assert sorted(g.objects) == ["chair_7", "table_0"]
    chair = g.objects["chair_7"]
    assert chair.observations == 4 and chair.first_seen_ns == 10 and chair.last_seen_ns == 40
    assert np.linalg.norm(chair.center[:2] - [2.0, 1.0]) < 0.02


# ---------------------------------------------------------------------------- mapg map --resume
def _main(*args: str) -> tuple[int, str]:
    """`mapg ARGS` in this process (exit code, stderr): the CLI's own error handling, no start-up cost."""
    import contextlib
    import io
    from unittest import mock

    from mapg_robot.cli.main import main

    err = io.StringIO()
    code = 0
    with mock.patch.object(sys, "argv", ["mapg", *args]), contextlib.redirect_stderr(err):
        try:
            main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    return code, " ".join(err.getvalue().split())


def _digest(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def first_map(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("resume") / "first"
    code, err = _main("map", str(REPO / "logs/default.mcap"), "--end", str(SPLIT_S), "--out", str(out))
    assert code == 0, err
    return out


@pytest.fixture(scope="module")
def rebooted_log(tmp_path_factory) -> Path:
    """logs/default.mcap with /odom and /tf odom->base_link moved by T_REBOOT after SPLIT_S (camera
    images dropped: the 2D front end does not read them)."""
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.geometry import pose_msg, pose_to_matrix, transform_msg, transform_to_matrix
    from mapg_robot.msgs.typestore import deserialize

    path = tmp_path_factory.mktemp("rebooted") / "rebooted.mcap"
    t0 = None
    with McapLogWriter(path) as w:
        for m in read_messages(REPO / "logs/default.mcap"):
            t0 = m.log_time_ns if t0 is None else t0
            if m.topic.startswith("/zed/"):
                continue
            if (m.log_time_ns - t0) * 1e-9 < SPLIT_S or m.topic not in ("/odom", "/tf"):
                w.write_cdr(m.topic, m.msgtype, m.cdr, m.log_time_ns)
                continue
            msg = deserialize(m.cdr, m.msgtype)
            if m.topic == "/odom":
                msg.pose.pose = pose_msg(T_REBOOT @ pose_to_matrix(msg.pose.pose))
            else:
                for tf in msg.transforms:
                    if (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link"):
                        tf.transform = transform_msg(T_REBOOT @ transform_to_matrix(tf.transform))
            w.write(m.topic, m.msgtype, msg, m.log_time_ns)
    return path


def _tum(path: Path) -> np.ndarray:
    from mapg_robot.eval.trajectory import load_tum

    return load_tum(path)


def _gt_poses(stamps_s: np.ndarray) -> np.ndarray:
    """(N, 3) GT x, y, yaw at the stamps (nearest GT sample)."""
    gt = np.array(json.loads((REPO / "logs/default.gt.json").read_text())["trajectory"])
    k = np.abs(gt[:, 0][None, :] - stamps_s[:, None]).argmin(axis=1)
    q = gt[k, 4:8]
    yaw = np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
    return np.column_stack([gt[k, 1], gt[k, 2], yaw])


def _T_world_map(tum: np.ndarray) -> np.ndarray:
    """The SE(2) fit of a map's keyframe positions to GT (2D Kabsch)."""
    g = _gt_poses(tum[:, 0])[:, :2]
    e = tum[:, 1:3]
    ce, cg = e.mean(0), g.mean(0)
    U, _, Vt = np.linalg.svd((e - ce).T @ (g - cg))
    R = (U @ Vt).T
    if np.linalg.det(R) < 0:
        R = (U @ np.diag([1, -1]) @ Vt).T
    T = np.eye(4)
    T[:2, :2], T[:2, 3] = R, cg - R @ ce
    return T


def test_resume_after_a_reboot_relocalises_and_extends_the_map(first_map, rebooted_log, tmp_path):
    from mapg_robot.scenegraph.model import SceneGraph

    out = tmp_path / "first"
    shutil.copytree(first_map, out)  # --out = --resume: replaced atomically
    code, err = _main("map", str(rebooted_log), "--start", str(SPLIT_S), "--resume", str(out), "--out", str(out),
                      "--gt", str(REPO / "logs/default.gt.json"))
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    before = json.loads((first_map / "summary.json").read_text())
    assert s["resumed_from"] == str(out) and s["sessions"] == 2 and s["keyframes_before"] == before["keyframes"]
    # the relocalised pose of the session's first keyframe against GT (map frame fitted on the first map)
    with np.load(out / "pose_graph.npz") as z:
        k0 = s["keyframes_before"]
        T_odom_base, stamp_s = z["kf_T_odom_base"][k0], z["kf_stamp_ns"][k0] * 1e-9
    T_map_base = np.array(s["relocalization"]["T_map_odom"]) @ T_odom_base
    x, y, yaw = _gt_poses(np.array([stamp_s]))[0]
    T_true = np.linalg.inv(_T_world_map(_tum(first_map / "trajectory.tum"))) @ se2_matrix(x, y, yaw)
    dt, dyaw = _pose_error(T_map_base, T_true)
    assert dt < 0.05 and dyaw < 1.0, (dt, dyaw)
    # one consistent trajectory over both sessions
    tum = _tum(out / "trajectory.tum")
    t0 = json.loads((REPO / "logs/default.gt.json").read_text())["trajectory"][0][0]
    assert tum[0, 0] - t0 < 1.0 and tum[-1, 0] - t0 > 80  # both sessions
    assert s["ate_rmse_m"] < 0.05
    with np.load(out / "pose_graph.npz") as z:
        closures = json.loads(bytes(z["meta"]).decode())["loop_closures"]
    across = [c for c in closures if c["accepted"] and c["i"] < k0 <= c["j"]]
    assert len(across) >= 3  # new keyframes closed loops on the saved ones
    # objects: the saved ones kept (and re-observed ones fused), new ones added, none doubled
    old, new = SceneGraph.load(first_map / "scene_graph.json"), SceneGraph.load(out / "scene_graph.json")
    split_ns = int((t0 + SPLIT_S) * 1e9)
    assert set(old.objects) <= set(new.objects)
    refused = [i for i in old.objects if new.objects[i].last_seen_ns > split_ns]
    assert len(refused) >= 5 and all(new.objects[i].observations > old.objects[i].observations for i in refused)
    added = [o for i, o in new.objects.items() if i not in old.objects]
    assert len(added) >= 5 and all(o.first_seen_ns > split_ns for o in added)
    for o in added:  # no new object duplicates a saved one
        for i in old.objects:
            near = np.linalg.norm(o.center[:2] - new.objects[i].center[:2]) < 0.5
            assert not (near and o.label == new.objects[i].label), (o.id, i)
    gt_objects = json.loads((REPO / "logs/default.gt.json").read_text())["objects"]
    assert len(new.objects) <= len(gt_objects)

    # what only the head camera saw stays in the map: the second session has no camera images
    from mapg_robot.mapping.map_store import load_depth_scans
    from mapg_robot.mapping.occupancy import load_map

    first_depth = load_depth_scans(first_map)
    assert first_depth and set(load_depth_scans(out)) == set(first_depth)
    a, b = load_map(first_map / "map.yaml"), load_map(out / "map.yaml")
    occ = np.argwhere(a.grid == 100)
    r, c = b.cells_of((occ[:, ::-1] + 0.5) * a.resolution + np.asarray(a.origin_xy))
    assert np.mean(b.grid[r, c] == 100) > 0.9  # without the saved depth points about half would be lost


@pytest.mark.parametrize("what", ["summary", "scene_graph", "pose_graph", "depth"])
def test_an_incompatible_map_version_is_one_sentence_and_the_map_untouched(first_map, rebooted_log, tmp_path, what,
                                                                          ):
    d = tmp_path / "old"
    shutil.copytree(first_map, d)
    if what == "summary":
        s = json.loads((d / "summary.json").read_text())
        (d / "summary.json").write_text(json.dumps({**s, "format": "mapg-map/0"}))
    elif what == "scene_graph":
        g = json.loads((d / "scene_graph.json").read_text())
        (d / "scene_graph.json").write_text(json.dumps({**g, "schema": "mapg-scene-graph/2"}))
    elif what == "pose_graph":
        (d / "pose_graph.npz").write_bytes(b"not a pose graph")
    else:
        (d / "depth_obstacles.npz").write_bytes(b"truncated")
    digest = _digest(d)
    code, err = _main("map", str(rebooted_log), "--start", str(SPLIT_S), "--resume", str(d), "--out", str(d))
    assert code == 1, err
    assert err.startswith("error:") and "Traceback" not in err
    assert {"summary": "mapg-map/0", "scene_graph": "mapg-scene-graph/2", "pose_graph": "pose_graph.npz",
            "depth": "depth_obstacles.npz"}[what] in err
    assert _digest(d) == digest and sorted(q.name for q in tmp_path.iterdir()) == ["old"]


def test_a_log_of_another_place_fails_to_relocalise_and_leaves_the_map(first_map, tmp_path):
    log = tmp_path / "s5.mcap"
    assert _main("sim", "--seed", "5", "--duration", "5", "--out", str(log))[0] == 0
    d = tmp_path / "old"
    shutil.copytree(first_map, d)
    digest = _digest(d)
    code, err = _main("map", str(log), "--resume", str(d), "--out", str(d))
    assert code == 1, err
    assert f"could not relocalise {log} against {d}" in err and "Traceback" not in err
    assert _digest(d) == digest
