"""MCAP -> replay over real Zenoh sessions on loopback -> an rmw_zenoh-conformant subscriber."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import zenoh

from mapg_robot.bus import Attachment, Bus, topic_key
from mapg_robot.config.bus import BusConfig
from mapg_robot.logio.replay import replay
from mapg_robot.msgs.typestore import deserialize

WAIT_S = 10.0


def _wait(pred, timeout_s=WAIT_S):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not pred():
        time.sleep(0.01)
    return pred()


@pytest.fixture
def pair(loopback_endpoint):
    rx = Bus(BusConfig(listen=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="rx"))
    tx = Bus(BusConfig(connect=[loopback_endpoint], multicast_scouting=False, domain_id=30, node_name="tx"))
    yield rx, tx, loopback_endpoint
    tx.close()
    rx.close()


def test_replay_max_every_message_once_in_order(pair, small_log):
    rx, tx, _ = pair
    path, order = small_log
    got, lock = [], threading.Lock()

    def on(key, info):
        with lock:
            got.append((key.topic, key.msgtype, Attachment.from_bytes(info.attachment.to_bytes()), info.cdr))

    rx.subscribe_any("**", on)
    time.sleep(0.3)
    stats = replay(path, tx, rate=None, clock_hz=50.0)
    assert stats.messages == len(order) and stats.truncated is None
    assert _wait(lambda: len([g for g in got if g[0] != "/clock"]) >= len(order))
    time.sleep(0.2)
    data = [g for g in got if g[0] != "/clock"]
    from mapg_robot.logio.reader import read_messages

    assert [(g[0], g[3]) for g in data] == [(m.topic, m.cdr) for m in read_messages(path)]
    assert [g[0] for g in data] == [o[0] for o in order]
    for topic in ("/chatter", "/cmd_vel", "/odom"):
        seqs = [g[2].sequence_number for g in data if g[0] == topic]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    first_chatter = next(g for g in data if g[0] == "/chatter")
    assert deserialize(first_chatter[3], first_chatter[1]).data == "msg 0"
    clocks = [deserialize(g[3], g[1]).clock for g in got if g[0] == "/clock"]
    span_s = (order[-1][1] - order[0][1]) * 1e-9
    assert len(clocks) == pytest.approx(span_s * 50.0, abs=2)
    assert clocks[0].sec * 10**9 + clocks[0].nanosec == order[0][1]


def test_plain_zenoh_subscriber_gets_ros2_cdr(pair, small_log):
    """A subscriber that knows only rmw_zenoh's rules (not our Bus) receives the replay."""
    rx, tx, endpoint = pair
    path, order = small_log
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    key = topic_key(30, "/cmd_vel", "geometry_msgs/msg/Twist")
    assert key.startswith("30/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_")
    samples = []
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(key, lambda s: samples.append(
            (s.payload.to_bytes(), s.attachment.to_bytes() if s.attachment is not None else None)))
        time.sleep(0.3)
        replay(path, tx, rate=None, clock_hz=None)
        n = len([o for o in order if o[0] == "/cmd_vel"])
        assert _wait(lambda: len(samples) >= n)
        sub.undeclare()
    cdr, att = samples[0]
    assert cdr[:4] == b"\x00\x01\x00\x00" and len(cdr) == 52
    assert att is not None and len(att) == 33
    twist = deserialize(cdr, "geometry_msgs/msg/Twist")
    assert twist.linear.x == pytest.approx(0.01)


def test_replay_keeps_recorded_pacing(pair, small_log):
    rx, tx, _ = pair
    path, order = small_log
    span_s = (order[-1][1] - order[0][1]) * 1e-9
    stats = replay(path, tx, rate=4.0, clock_hz=None)
    assert stats.wall_s >= span_s / 4.0 * 0.95
    assert stats.log_span_s == pytest.approx(span_s)


def test_replay_topic_filter_and_loop(pair, small_log):
    rx, tx, _ = pair
    path, order = small_log
    stats = replay(path, tx, rate=None, topics={"/odom"}, loop=False, clock_hz=None)
    assert set(stats.per_topic) == {"/odom"}
    calls = {"n": 0}

    def stop_after_two_loops():
        calls["n"] += 1
        return calls["n"] > 2 * len([o for o in order if o[0] == "/odom"]) + 1

    stats = replay(path, tx, rate=None, topics={"/odom"}, loop=True, clock_hz=None, should_stop=stop_after_two_loops)
    assert stats.loops >= 2


def test_replay_of_truncated_log_salvages(pair, small_log, tmp_path):
    rx, tx, _ = pair
    path, order = small_log
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    stats = replay(cut, tx, rate=None, clock_hz=None)
    assert stats.truncated is not None
    assert 0 < stats.messages == stats.truncated.recovered < len(order)


def test_recorded_clock_is_not_doubled(pair, tmp_path):
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.geometry import stamp_from_ns
    from mapg_robot.msgs.typestore import msg_class
    from tests.conftest import T0_NS

    Clock = msg_class("rosgraph_msgs/msg/Clock")
    path = tmp_path / "clock.mcap"
    with McapLogWriter(path) as w:
        for i in range(50):
            w.write("/clock", "rosgraph_msgs/msg/Clock", Clock(clock=stamp_from_ns(T0_NS + i * 10**7)), T0_NS + i * 10**7)
            w.write("/chatter", "std_msgs/msg/String", msg_class("std_msgs/msg/String")(data="x"), T0_NS + i * 10**7 + 1)
    rx, tx, _ = pair
    synthesized = replay(path, tx, rate=None, clock_hz=200.0)
    assert synthesized.per_topic == {"/chatter": 50} and synthesized.clock_messages == 99
    verbatim = replay(path, tx, rate=None, clock_hz=None)
    assert verbatim.clock_messages == 0 and verbatim.per_topic == {"/clock": 50, "/chatter": 50}


def test_clock_ticks_between_sparse_messages(pair, tmp_path):
    """A 20 Hz clock keeps ticking while the log is silent for a second."""
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.nav import string_msg
    from tests.conftest import T0_NS

    path = tmp_path / "sparse.mcap"
    with McapLogWriter(path) as w:
        w.write("/a", "std_msgs/msg/String", string_msg("first"), T0_NS)
        w.write("/a", "std_msgs/msg/String", string_msg("second"), T0_NS + 10**9)
    rx, tx, _ = pair
    ticks = []
    rx.subscribe("/clock", "rosgraph_msgs/msg/Clock", lambda m, i: ticks.append(time.monotonic()))
    time.sleep(0.3)
    replay(path, tx, rate=2.0, clock_hz=20.0)
    assert _wait(lambda: len(ticks) >= 20)
    gaps = np.diff(ticks)
    assert gaps.max() < 0.2  # 20 Hz of log time at x2 = a tick every 25 ms, never a 0.5 s gap


def test_should_stop_interrupts_a_long_wait(pair, tmp_path):
    from mapg_robot.logio.writer import McapLogWriter
    from mapg_robot.msgs.nav import string_msg
    from tests.conftest import T0_NS

    path = tmp_path / "long.mcap"
    with McapLogWriter(path) as w:
        w.write("/a", "std_msgs/msg/String", string_msg("first"), T0_NS)
        w.write("/a", "std_msgs/msg/String", string_msg("an hour later"), T0_NS + 3600 * 10**9)
    rx, tx, _ = pair
    t_stop = time.monotonic() + 0.3
    stats = replay(path, tx, rate=1.0, clock_hz=None, should_stop=lambda: time.monotonic() > t_stop)
    assert stats.messages == 1 and stats.wall_s < 2.0
