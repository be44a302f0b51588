"""The live mapping node: unit tests of its parts, and the default log replayed into it over real Zenoh.

The integration test runs `mapg replay` in a subprocess (8x the recorded pacing) into a
MappingNode on loopback, listens to everything it publishes with a second session, and checks
the outputs against the log and the simulator's ground truth. On a loaded machine the node may
fall behind at 8x and skip scans / depth frames a newer one supersedes (input_queue.Shedder):
they are counted, and the map still has to meet the same bounds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.mapping.live_snapshot import _moved
from mapg_robot.msgs.geometry import se2_matrix
from mapg_robot.nodes.graph_delta import DeltaError, apply_delta, make_delta
from mapg_robot.nodes.reorder import StampReorder
from mapg_robot.nodes.work import PeriodicTimer, WorkQueue

REPO = Path(__file__).resolve().parent.parent
LOG = REPO / "logs" / "default.mcap"
WAIT_S = 45.0


def _wait(pred, timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not pred():
        time.sleep(0.05)
    return pred()


def _wait_while_progressing(pred, progress, idle_s: float = WAIT_S) -> bool:
    """Like `_wait`, but the deadline moves on while `progress()` changes: a node that is only slow (a
    loaded box) gets the time it needs, one that stopped fails after `idle_s` without progress."""
    last, since = progress(), time.monotonic()
    while not pred():
        now, cur = time.monotonic(), progress()
        if cur != last:
            last, since = cur, now
        elif now - since > idle_s:
            break
        time.sleep(0.05)
    return pred()


# ------------------------------------------------------------------------------------- unit tests
def test_reorder_releases_in_stamp_order_behind_the_slowest_stream():
    r = StampReorder(["/scan", "/odom"], window_s=1.0)
    r.push("/odom", 50, "odom50")
    assert r.pop_ready() == ["odom50"]  # /scan not seen yet: /odom alone sets the watermark
    r.push("/scan", 100, "scan100")
    r.push("/odom", 80, "odom80")
    assert r.pop_ready() == ["odom80"]  # watermark = min(100, 80): scan100 waits for /odom to pass it
    r.push("/detections", 90, "det90")  # unordered streams never hold back, but are sorted in
    r.push("/odom", 120, "odom120")
    assert r.pop_ready() == ["det90", "scan100"]
    assert r.flush() == ["odom120"] and r.late == 0


def test_reorder_stops_waiting_for_a_stream_that_fell_behind_the_window():
    r = StampReorder(["/a", "/b"], window_s=1.0)
    r.push("/b", 10, "b")
    assert r.pop_ready() == ["b"]
    r.push("/a", 2_000_000_000, "a")  # /b is now 2 s behind: dead, /a alone sets the watermark
    assert r.pop_ready() == ["a"]
    r.push("/b", 20, "b-late")  # arrives after a newer sample went out: released, counted
    assert r.pop_ready() == ["b-late"] and r.late == 1


def test_work_queue_drops_oldest_and_counts_per_key():
    q = WorkQueue(max_items=3, max_bytes=100)
    for i in range(5):
        q.put(i, size_bytes=10, key="/scan" if i % 2 else "/odom")
    assert len(q) == 3 and q.stats.dropped == 2 and q.stats.dropped_per_key == {"/odom": 1, "/scan": 1}
    assert [q.get(0.0)[0] for _ in range(3)] == [2, 3, 4] and q.get(0.0) is None
    q.put("big", size_bytes=80)
    q.put("bigger", size_bytes=80)  # over the byte bound: the older one goes
    assert q.get(0.0)[0] == "bigger" and q.bytes == 0


def test_mapping_node_lag_status_and_drops_without_the_bus_flowing(loopback_endpoint):
    """Log samples put straight into the node's queue (as its callbacks do), the worker's steps run
    by hand: lag in sensor time turns the status ERROR, then OK-ish once mapped, WARN when behind."""
    from mapg_robot.bus.types import SampleInfo
    from mapg_robot.calibration import load_calibration
    from mapg_robot.config.app import load_config
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.nodes.base import ERROR, WARN, QueuedSample
    from mapg_robot.nodes.mapping_node import MappingNode

    cfg = load_config(None, environ={})
    cfg.bus = BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=31, node_name="mapping")
    cfg.mapping_node.queue_max_messages = 40
    node = MappingNode(cfg, mapper=Mapper(cfg, load_calibration(cfg.robot.id)))  # a given mapper: no auto-selection
    try:
        log = list(read_messages(LOG, set(node.inputs)))
        t0 = log[0].log_time_ns

        def window(after_s: float, t_end_s: float) -> list:
            return [m for m in log if after_s < (m.log_time_ns - t0) * 1e-9 <= t_end_s]

        def put_until(t_end_s: float, after_s: float = -1.0) -> None:
            for m in window(after_s, t_end_s):  # what the Zenoh callbacks would enqueue
                info = SampleInfo(m.topic, None, time.time_ns(), m.cdr)
                node.queue.put(QueuedSample(m.topic, m.msgtype, m.cdr, info), len(m.cdr), m.topic)

        def run_worker() -> None:
            while (got := node.queue.get(0.0)) is not None:
                node._decode(got[0])
            for sample, msg in node.reorder.flush():
                node._feed(sample, msg)

        put_until(15.0)  # the mapper has not taken anything for 15 s of sensor time
        st = node.status()
        assert st.level == ERROR and "behind" in st.message and st.values["lag_s"] > 10.0, st
        dropped = st.values["dropped_per_topic"]
        assert dropped and "/odom" not in dropped and "/tf_static" not in dropped and set(dropped) <= set(node.inputs)
        n_odom = sum(m.topic == "/odom" for m in window(-1.0, 15.0))
        assert st.values["queue_depth"] == 40 + n_odom + 1  # the newest 40 sensor samples, all /odom, /tf_static
        run_worker()
        st = node.status()
        assert st.values["lag_s"] == 0.0 and st.level != ERROR and node.errors == 0, st
        assert node.per_topic["/odom"] == n_odom and node.per_topic["/tf_static"] == 1  # none of them dropped
        put_until(20.0, after_s=15.0)  # 5 s more waiting: behind, but under lag_error_s
        st = node.status()
        assert st.level == WARN and "behind" in st.message and 2.0 < st.values["lag_s"] < 10.0, st
    finally:
        node.close()


def test_timer_counts_the_ticks_an_overrunning_call_covers():
    stop = threading.Event()
    calls = []

    def slow():
        calls.append(1)
        time.sleep(0.055)  # 2.75 periods of 20 ms
        stop.set()

    timer = PeriodicTimer(50.0, slow, stop, "slow")
    timer.start()
    timer.join(2.0)
    assert calls == [1] and timer.missed >= 2 and timer.errors == 0


def test_moved_uses_translation_and_yaw_tolerances():
    T = se2_matrix(1.0, 2.0, 0.3)
    assert not _moved(T, se2_matrix(1.01, 2.0, 0.3), 0.02, 0.005)
    assert _moved(T, se2_matrix(1.03, 2.0, 0.3), 0.02, 0.005)
    assert _moved(T, se2_matrix(1.0, 2.0, 0.31), 0.02, 0.005)
    assert _moved(None, T, 0.02, 0.005)


def test_planar_pose_in_map_matches_the_matrix_product():
    from mapg_robot.msgs.geometry import matrix_from_xyz_quat, pose_msg, pose_to_matrix
    from mapg_robot.nodes.mapping_topics import planar_pose_in_map

    rng = np.random.default_rng(3)
    for _ in range(20):
        T_map_odom = se2_matrix(*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi), z=rng.uniform(-0.1, 0.1))
        q = rng.normal(size=4)
        T_odom_base = matrix_from_xyz_quat(rng.uniform(-3, 3, 3), q / np.linalg.norm(q))
        got = planar_pose_in_map(T_map_odom, pose_msg(T_odom_base), 7, "map")
        assert got.header.frame_id == "map" and got.header.stamp.nanosec == 7
        np.testing.assert_allclose(pose_to_matrix(got.pose), T_map_odom @ T_odom_base, atol=1e-12)


def _obj(oid: str, x: float) -> dict:
    return {"id": oid, "label": oid.split("_")[0], "center": [x, 0.0, 0.5]}


def test_delta_round_trip_and_gap_detection():
    v1 = {"frame_id": "map", "floor_z": 0.0, "metadata": {}, "rooms": [], "edges": [],
          "objects": [_obj("chair_0", 1.0), _obj("sofa_0", 2.0)]}
    v2 = {**v1, "rooms": [{"id": "room_0", "label": "kitchen", "polygon": [[0, 0], [1, 0], [1, 1]]}],
          "objects": [_obj("chair_0", 1.5), _obj("tv_0", 3.0)]}
    d1, d2 = make_delta(None, v1, 1, 10), make_delta(v1, v2, 2, 20)
    assert make_delta(v2, v2, 3, 30) is None
    assert [o["id"] for o in d2["added"]] == ["tv_0"] and d2["removed"] == ["sofa_0"]
    assert [o["center"] for o in d2["updated"]] == [[1.5, 0.0, 0.5]] and "rooms" in d2 and "edges" not in d2
    empty = {"metadata": {"version": 0}, "objects": []}
    got = apply_delta(apply_delta(empty, d1), d2)
    assert {o["id"]: o for o in got["objects"]} == {o["id"]: o for o in v2["objects"]}
    assert got["rooms"] == v2["rooms"] and got["metadata"]["version"] == 2
    assert apply_delta(got, d1) == got  # already contained
    with pytest.raises(DeltaError, match="query the whole graph"):
        apply_delta(empty, d2)


# ------------------------------------------------------------------------------------- integration
class Inbox:
    def __init__(self):
        self.items, self.lock = [], threading.Lock()

    def __call__(self, msg, info):
        with self.lock:
            self.items.append(msg)

    def copy(self) -> list:
        with self.lock:
            return list(self.items)


@pytest.fixture
def node_and_probe(loopback_endpoint):
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.config.bus import BusConfig
    from mapg_robot.nodes.mapping_node import MappingNode

    cfg = load_config(None, environ={})
    cfg.bus = BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="mapping")
    node = MappingNode(cfg)
    probe = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="probe"))
    switch = sys.getswitchinterval()
    yield node, probe, loopback_endpoint
    node.close()
    probe.close()
    sys.setswitchinterval(switch)  # Node.start lowers it process-wide


def test_default_log_replayed_into_the_node(node_and_probe):
    from mapg_robot.logio.reader import summary_counts
    from mapg_robot.msgs.geometry import ns_from_stamp
    from mapg_robot.msgs.nav import occupancy_grid_to_numpy
    from mapg_robot.msgs.typestore import deserialize
    from mapg_robot.nodes.base import DIAGNOSTIC_ARRAY

    node, probe, endpoint = node_and_probe
    boxes = {k: Inbox() for k in ("map", "tf", "pose", "updates", "status")}
    probe.subscribe("/map", "nav_msgs/msg/OccupancyGrid", boxes["map"])
    probe.subscribe("/tf", "tf2_msgs/msg/TFMessage", boxes["tf"])
    probe.subscribe("/mapg/pose", "geometry_msgs/msg/PoseStamped", boxes["pose"])
    probe.subscribe("/mapg/scene_graph/updates", "std_msgs/msg/String", boxes["updates"])
    probe.subscribe("/mapg/mapping/status", DIAGNOSTIC_ARRAY, boxes["status"])
    assert json.loads(probe.query("mapg/scene_graph", timeout_s=5))["metadata"]["version"] == 0  # before any data
    # the first delta must not go out before the probe listens (a real client re-queries on a gap;
    # here every delta from version 0 is applied, so the route must be up: a match that holds 0.5 s)
    assert node.updates_pub.wait_for_subscribers(5.0, settle_s=0.5)
    from mapg_robot.bus.keys import GRAPH_DELTA_QOS, HISTORY_KEEP_ALL

    # deltas block on a congested link instead of being dropped, and the publisher caches the last ones
    assert node.updates_pub.qos == GRAPH_DELTA_QOS and GRAPH_DELTA_QOS.history == HISTORY_KEEP_ALL
    assert node.map_pub.qos.transient_local
    node.start()

    env = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([endpoint]), "MAPG_BUS__LISTEN": "[]",
           "MAPG_BUS__DOMAIN_ID": "30", "MAPG_BUS__MULTICAST_SCOUTING": "false"}
    done = subprocess.run([sys.executable, "-m", "mapg_robot", "replay", str(LOG), "--rate", "8", "--no-clock",
                           "--wait", "0.5"], env=env, cwd=REPO, capture_output=True, text=True, timeout=90)
    assert done.returncode == 0, done.stderr[-2000:]
    counts = summary_counts(LOG)
    expected = sum(n for t, n in counts.items() if t in node.inputs)
    seen = lambda: node.processed + node.errors + node.shedder.skipped  # noqa: E731
    assert _wait_while_progressing(lambda: seen() >= expected, seen), \
        f"{node.processed} of {expected} processed, {node.shedder.skipped} skipped"
    # the last snapshot (with fresh rooms) can take long on a busy box: wait while snapshots keep coming
    assert _wait_while_progressing(lambda: node.settled, lambda: len(node.snapshot_s))
    skipped = node.shedder.skipped_per_topic  # superseded samples skipped while the node was behind (a loaded box)

    # every message went into the map or was superseded by a newer one of its stream: nothing dropped,
    # nothing undecodable, all in stamp order; /odom, detections and images are never skipped
    st = node.status()
    print("node status at the end:", st.values)
    assert node.processed + node.shedder.skipped == expected and node.queue.stats.dropped == 0 and node.errors == 0, st
    assert set(skipped) <= set(node.shedder.groups), skipped
    assert {t: node.per_topic.get(t, 0) + skipped.get(t, 0) for t in node.inputs if t in counts} == \
        {t: counts[t] for t in node.inputs if t in counts}  # /joint_states: not in this log

    # /map: a 5 cm grid of the ~15 x 12 m flat with free floor and walls
    grid, res, origin = occupancy_grid_to_numpy(boxes["map"].copy()[-1])
    assert res == pytest.approx(0.05)
    h_m, w_m = grid.shape[0] * res, grid.shape[1] * res
    assert 8.0 < w_m < 30.0 and 8.0 < h_m < 30.0, (w_m, h_m)
    assert (grid == 0).sum() * res**2 > 40.0 and (grid == 100).sum() * res**2 > 2.0

    # map -> odom on /tf, stamped with /odom stamps (the replay's own /tf carries odom -> base_link)
    ours = [t for m in boxes["tf"].copy() for t in m.transforms if t.child_frame_id == "odom"]
    assert len(ours) >= 10 and all(t.header.frame_id == "map" for t in ours)
    t_first, t_last = 1_700_000_000 * 10**9, 1_700_000_000 * 10**9 + int(84.81e9)
    assert all(t_first <= ns_from_stamp(t.header.stamp) <= t_last for t in ours)

    # /mapg/pose at the odom rate, and where the simulator says the robot was
    # (from the first keyframe on: the callback publishes one per /odom with the newest map -> odom)
    from mapg_robot.logio.reader import read_messages

    odom_ns = [ns_from_stamp(deserialize(m.cdr, m.msgtype).header.stamp) for m in read_messages(LOG, {"/odom"})]
    poses = boxes["pose"].copy()
    pose_ns = [ns_from_stamp(p.header.stamp) for p in poses]
    assert pose_ns == sorted(set(pose_ns)) and all(p.header.frame_id == "map" for p in poses)
    # one per /odom, none invented; poses are a latest-wins stream (DEFAULT_QOS: Zenoh drops under congestion,
    # as a loaded CI box showed once: 1 of ~2,300), so a rare gap is allowed, not a missing stretch
    expected = [t for t in odom_ns if t >= pose_ns[0]]
    assert set(pose_ns) <= set(expected) and len(pose_ns) >= 0.99 * len(expected), (len(pose_ns), len(expected))
    from mapg_robot.eval.trajectory import trajectory_errors

    est = np.array([[t * 1e-9, p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.x,
                     p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w] for t, p in zip(pose_ns, poses)])
    gt = np.asarray(json.loads(LOG.with_suffix(".gt.json").read_text())["trajectory"], dtype=float)
    # Causal poses: each uses the map -> odom of the newest keyframe the mapping thread had at that
    # moment, which lags seconds behind at 8x on a loaded machine (the optimised keyframes reach 1 cm).
    err = trajectory_errors(est[::10], gt, max_dt_s=0.011)  # map frame != sim world: evo aligns (SE(3))
    print(f"live pose ATE {err.ate_rmse_m:.3f} m (max {err.ate_max_m:.3f} m) over {err.matched_poses} poses")
    assert err.ate_rmse_m < 0.2, err
    kf_err = trajectory_errors(node.mapper.trajectory_tum(), gt, max_dt_s=0.05)  # the map itself: issue 3's 3 cm
    assert kf_err.ate_rmse_m < 0.03, kf_err

    # the queryable's graph, and the same object ids rebuilt from the deltas alone
    graph = json.loads(probe.query("mapg/scene_graph", timeout_s=5))
    assert graph["schema"] == "mapg-scene-graph/1" and len(graph["objects"]) >= 30 and len(graph["rooms"]) == 6
    doc = {"metadata": {"version": 0}, "objects": []}
    _wait(lambda: len(boxes["updates"].copy()) >= graph["metadata"]["version"], 5.0)
    for m in boxes["updates"].copy():
        doc = apply_delta(doc, json.loads(m.data))
    assert doc["metadata"]["version"] == graph["metadata"]["version"]
    assert sorted(o["id"] for o in doc["objects"]) == sorted(o["id"] for o in graph["objects"])
    assert doc["rooms"] == graph["rooms"] and doc["edges"] == graph["edges"]

    # status: a DiagnosticArray naming the node, with the counters
    diag = boxes["status"].copy()[-1].status[0]
    values = {kv.key: kv.value for kv in diag.values}
    assert diag.name == "mapg/mapping" and int(values["processed"]) > 0 and values["dropped"] == "0"
