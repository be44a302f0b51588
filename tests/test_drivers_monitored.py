"""drivers/monitored_base.py over loopback Zenoh: the Twist base behind the collision monitor, fed by a
real LaserScan publisher in the left lidar's frame (calibration/ai_worker.yaml). Waits poll with a deadline."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from drivers import registry
from drivers.base import BaseCommand
from drivers.monitored_base import MonitoredBaseDriver, monitored
from mapg_robot.bus import Bus
from mapg_robot.calibration import load_calibration
from mapg_robot.config.bus import BusConfig
from mapg_robot.config.collision import CollisionMonitorConfig, CollisionSourceConfig
from mapg_robot.config.robot import RobotConfig
from mapg_robot.msgs.sensors import laserscan_msg

ROBOT = RobotConfig()
BEAMS = 541
ANGLE_MIN, ANGLE_INC = -0.75 * math.pi, 1.5 * math.pi / (BEAMS - 1)


@pytest.fixture
def rig(loopback_endpoint):
    robot = Bus(BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="robot"))
    us = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="mapg"))
    cfg = CollisionMonitorConfig(enabled=True, sources=[CollisionSourceConfig(name="scan_left", type="scan",
                                                                              topic="/scan_left", timeout_s=0.3)])
    inner = registry.make({"type": "zenoh_base"}, bus=us, base=ROBOT.base)
    driver = monitored(inner, cfg, ROBOT, us, load_calibration(ROBOT.id))
    scans = robot.publisher("/scan_left", "sensor_msgs/msg/LaserScan")
    assert scans.wait_for_subscribers(5.0)
    yield driver, scans
    driver.close()
    us.close()
    robot.close()


def scan(range_m: float, frame: str = "lidar_l_link"):
    return laserscan_msg(np.full(BEAMS, range_m), time.time_ns(), frame, ANGLE_MIN, ANGLE_INC, 0.05, 20.0)


def send_until(driver, scans, msg, pred, timeout_s: float = 10.0):
    """Publish `msg` and send a command every 20 ms until `pred(sent, state)`; (sent, state)."""
    end = time.monotonic() + timeout_s
    while True:
        if msg is not None:
            scans.publish(msg() if callable(msg) else msg)
        sent = driver.send(BaseCommand(0.3, 0.0, 0.0))
        st = driver.collision_state()
        if pred(sent, st):
            return sent, st
        assert time.monotonic() < end, f"no such check within {timeout_s:g} s: {st}"
        time.sleep(0.02)


def test_an_obstacle_ahead_stops_and_open_space_passes(rig):
    driver, scans = rig
    assert isinstance(driver, MonitoredBaseDriver) and driver.topic == "/cmd_vel"  # the real driver's own
    # 0.6 m around the left lidar (base_link -0.11, 0.24): straight ahead of the base at x ~ 0.49 m,
    # 5 cm beyond the footprint -> inside the stop polygon (8 cm along the travel direction)
    sent, st = send_until(driver, scans, lambda: scan(0.6), lambda s, st: st["polygon"] == "stop")
    assert sent == BaseCommand() and st["polygon"] == "stop" and st["source"] == "scan_left"
    assert 0.0 < st["nearest_m"] < 0.08 and st["cmd_in"] == [0.3, 0.0, 0.0] and st["cmd_out"] == [0.0, 0.0, 0.0]
    sent, st = send_until(driver, scans, lambda: scan(8.0), lambda s, st: st["action"] == "pass")
    assert sent.vx > 0.0 and st["sources"]["scan_left"]["points"] == BEAMS
    assert st["counts"]["stop"] >= 1 and st["check_ms"] > 0


def test_a_quiet_lidar_stops_and_an_unknown_frame_is_named(rig):
    driver, scans = rig
    send_until(driver, scans, lambda: scan(8.0), lambda s, st: st["action"] == "pass")
    sent, st = send_until(driver, scans, None, lambda s, st: st["action"] == "stop")  # no more scans
    assert sent == BaseCommand() and st["source"] == "scan_left" and "timeout 0.3 s" in st["reason"]
    sent, st = send_until(driver, scans, lambda: scan(8.0, frame="nowhere_link"),
                          lambda s, st: st["sources"]["scan_left"]["bad"] > 0 and st["action"] == "stop")
    assert "nowhere_link" in st["source_error"]
    checks = st["checks"]
    assert driver.stop() == BaseCommand()  # stop always passes, without a check
    assert driver.collision_state()["checks"] == checks
