"""World edits of the running live simulator over the bus (sim/live_edit.py): a dropped box is seen by
the lidars and is solid, a muted topic goes quiet while the others go on. Real loopback Zenoh."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from mapg_robot.bus import Bus
from mapg_robot.config.bus import BusConfig
from mapg_robot.config.robot import RobotConfig
from mapg_robot.config.sim import LiveConfig, SimConfig
from mapg_robot.errors import MapgError
from mapg_robot.sim.live import LiveSim
from mapg_robot.sim.live_edit import edit_key
from tests.conftest import free_port

R = RobotConfig().base.footprint_radius


@pytest.fixture
def live(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim_bus = Bus(BusConfig(listen=[endpoint], multicast_scouting=False, domain_id=44, node_name="sim"))
    bus = Bus(BusConfig(connect=[endpoint], multicast_scouting=False, domain_id=44, node_name="client"))
    cfg = SimConfig(seed=7, live=LiveConfig(gt_dir=str(tmp_path), rgbd=False))
    sim = LiveSim(cfg, RobotConfig(), sim_bus)
    scans: dict[str, list[float]] = {"/scan_left": [], "/scan_right": []}
    lock = threading.Lock()

    def on_scan(topic):
        def cb(msg, _info):
            r = np.asarray(msg.ranges, dtype=float)
            with lock:
                scans[topic].append(float(np.min(r[np.isfinite(r)])) if np.isfinite(r).any() else math.inf)
        return cb

    for topic in scans:
        bus.subscribe(topic, "sensor_msgs/msg/LaserScan", on_scan(topic))
    stop = threading.Event()
    thread = threading.Thread(target=sim.run, kwargs={"should_stop": stop.is_set}, daemon=True)
    thread.start()

    def counts():
        with lock:
            return {k: list(v) for k, v in scans.items()}

    def wait(pred, timeout_s=15.0):
        end = time.monotonic() + timeout_s
        while not pred():
            assert time.monotonic() < end, "timed out"
            time.sleep(0.02)

    try:
        wait(lambda: all(len(v) >= 2 for v in counts().values()))
        yield sim, bus, edit_key(cfg.live), counts, wait
    finally:
        stop.set()
        thread.join(10.0)
        bus.close()
        sim_bus.close()


def test_a_dropped_box_is_seen_and_solid_and_a_muted_topic_goes_quiet(live):
    sim, bus, key, counts, wait = live
    status = lambda: bus.query_json(sim.live.status_key)  # noqa: E731
    x, y, yaw = status()["pose"]
    before = status()["clearance_m"]
    assert before > 0.3 and status()["boxes"] == 0
    d = R + 0.20 + 0.15  # the box's near face 20 cm beyond the footprint, straight ahead
    reply = bus.query_json(key, {"op": "add_box", "center": [x + d * math.cos(yaw), y + d * math.sin(yaw)],
                                 "size": [0.3, 0.6, 0.8], "yaw": yaw}, timeout_s=5.0)
    assert reply["ok"] and reply["boxes"] == 1 and reply["stamp_ns"] > 0
    assert status()["clearance_m"] == pytest.approx(0.20, abs=1e-6) and status()["min_clearance_m"] <= 0.2 + 1e-6
    n = len(counts()["/scan_right"])
    wait(lambda: len(counts()["/scan_right"]) >= n + 3)
    assert min(counts()["/scan_right"][n + 1:]) < R + 0.25  # the right lidar (at y = -0.24) sees its face
    with pytest.raises(MapgError, match="overlap the robot"):
        bus.query_json(key, {"op": "add_box", "center": [x, y], "size": [0.3, 0.3, 0.3]}, timeout_s=5.0)
    with pytest.raises(MapgError, match="publishes no topic"):
        bus.query_json(key, {"op": "mute", "topic": "/nope"}, timeout_s=5.0)

    assert bus.query_json(key, {"op": "mute", "topic": "/scan_left"}, timeout_s=5.0)["muted"] == ["/scan_left"]
    left, right = len(counts()["/scan_left"]), len(counts()["/scan_right"])
    wait(lambda: len(counts()["/scan_right"]) >= right + 5)  # the other lidar goes on ...
    assert len(counts()["/scan_left"]) <= left + 1  # ... this one is quiet (one may have been on its way)
    bus.query_json(key, {"op": "mute", "topic": "/scan_left", "muted": False}, timeout_s=5.0)
    wait(lambda: len(counts()["/scan_left"]) >= left + 3)

    assert bus.query_json(key, {"op": "clear_boxes"}, timeout_s=5.0)["boxes"] == 0
    assert status()["clearance_m"] == pytest.approx(before, abs=1e-6)


def test_a_reset_over_the_bus_puts_the_robot_at_rest_at_the_pose(live):
    sim, bus, key, _counts, wait = live
    status = lambda: bus.query_json(sim.live.status_key)  # noqa: E731
    x, y, yaw = sim.start_pose
    target = [x + 0.3, y, yaw + 0.5]
    reply = bus.query_json(key, {"op": "reset", "pose": target}, timeout_s=5.0)
    assert reply["ok"] and reply["op"] == "reset"
    assert status()["pose"] == pytest.approx(target, abs=1e-9) and status()["speed"] == 0.0
    bus.query_json(key, {"op": "reset"}, timeout_s=5.0)  # no pose: the start pose
    assert status()["pose"] == pytest.approx(list(sim.start_pose), abs=1e-9)
    with pytest.raises(MapgError, match="reset takes a pose"):
        bus.query_json(key, {"op": "reset", "pose": [1.0, 2.0]}, timeout_s=5.0)
    with pytest.raises(MapgError, match="not finite"):
        bus.query_json(key, {"op": "reset", "pose": [math.nan, 0.0, 0.0]}, timeout_s=5.0)
