"""Drivers: safety clamping (known answers) and the Twist base + replay source over loopback Zenoh."""

from __future__ import annotations

import math
import time

import pytest

from drivers import registry
from drivers.base import BaseCommand
from drivers.safety import clamp_command
from mapg_robot.bus import Bus
from mapg_robot.config.bus import BusConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.errors import ConfigError
from mapg_robot.msgs.nav import twist_to_array

SWERVE = BaseConfig()  # AI Worker: 1.5 m/s, 0.5 m/s^2; 1.7 rad/s, 1.5 rad/s^2
DIFF = BaseConfig(kind="diff")


def test_velocity_clamp_keeps_direction():
    c = clamp_command(BaseCommand(3.0, 4.0, 5.0), BaseCommand(), 100.0, SWERVE)
    assert math.hypot(c.vx, c.vy) == pytest.approx(1.5)
    assert c.vx / c.vy == pytest.approx(0.75)
    assert c.wz == pytest.approx(1.7)


def test_acceleration_clamp():
    c = clamp_command(BaseCommand(1.0, 0.0, 1.0), BaseCommand(), 0.02, SWERVE)
    assert c.vx == pytest.approx(0.5 * 0.02) and c.wz == pytest.approx(1.5 * 0.02)


def test_stop_wins_at_once_and_nan_is_zero():
    assert clamp_command(BaseCommand(0, 0, 0), BaseCommand(1.5, 0, 1.0), 0.02, SWERVE) == BaseCommand()
    c = clamp_command(BaseCommand(float("nan"), 0.2, float("inf")), BaseCommand(), 1.0, SWERVE)
    assert c == BaseCommand(0.0, 0.2, 0.0)


@pytest.mark.parametrize("dt", [0.0, -1.0, float("nan")])
def test_no_time_no_change(dt):
    prev = BaseCommand(0.3, 0.0, 0.1)
    assert clamp_command(BaseCommand(1.5, 0.0, 1.0), prev, dt, SWERVE) == prev


def test_diff_drive_has_no_lateral_velocity():
    assert clamp_command(BaseCommand(0.5, 0.5, 0.0), BaseCommand(), 10.0, DIFF) == BaseCommand(0.5, 0.0, 0.0)


def test_registry_rejects_unknown_and_invalid():
    with pytest.raises(ConfigError, match="unknown device type 'warp_drive'"):
        registry.parse({"type": "warp_drive"})
    with pytest.raises(ConfigError, match="'rate'"):
        registry.parse({"type": "mcap_replay", "path": "x.mcap", "rate": -1})


@pytest.fixture
def pair(loopback_endpoint):
    rx = Bus(BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="robot"))
    tx = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="mapg"))
    yield rx, tx
    tx.close()
    rx.close()


def _wait(pred, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not pred():
        time.sleep(0.01)
    return pred()


def test_zenoh_base_sends_clamped_twist_and_zero_on_close(pair):
    robot, us = pair
    got = []  # list.append is atomic; callbacks run on a Zenoh thread
    robot.subscribe("/cmd_vel", "geometry_msgs/msg/Twist", lambda m, i: got.append(twist_to_array(m)))
    base = registry.make({"type": "zenoh_base"}, bus=us, base=SWERVE)
    assert base._pub.wait_for_subscribers(5.0)
    first = base.send(BaseCommand(5.0, 0.0, 0.0), t_s=100.0)
    assert first.vx == pytest.approx(0.5 * 0.02)  # ramps from zero over one control period
    again = base.send(BaseCommand(5.0, 0.0, 0.0), t_s=100.0)
    assert again == first  # same stamp: no time, no change
    v = first.vx
    for k in range(1, 200):
        v = base.send(BaseCommand(5.0, 0.0, 0.0), t_s=100.0 + 0.02 * k).vx
    assert v == pytest.approx(1.5)  # reached the velocity limit, never beyond
    late = base.send(BaseCommand(5.0, 0.0, 0.0), t_s=200.0)  # after the base's own timeout
    assert late.vx == pytest.approx(0.5 * 0.02)
    assert base.stop() == BaseCommand()
    base.close()
    assert _wait(lambda: len(got) >= 203)
    assert got[0][0] == pytest.approx(first.vx)
    assert max(g[0] for g in got) <= 1.5 + 1e-12
    assert list(got[-1]) == [0.0, 0.0, 0.0]


def test_mcap_replay_source_publishes_the_log(pair, small_log):
    robot, us = pair
    path, order = small_log
    seen = []
    robot.subscribe("/odom", "nav_msgs/msg/Odometry", lambda m, i: seen.append(m.header.stamp))
    time.sleep(0.3)
    src = registry.make({"type": "mcap_replay", "path": str(path), "rate": None, "clock_hz": None}, bus=us)
    src.start()
    assert src.wait(10.0) and src.error is None
    n = len([o for o in order if o[0] == "/odom"])
    assert _wait(lambda: len(seen) >= n)
    assert src.stats.per_topic["/odom"] == n
