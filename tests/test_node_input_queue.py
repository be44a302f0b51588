"""The mapping node's input queue (nodes/input_queue.py): header stamps read from the CDR, the bounded
queue that drops the oldest sensor samples (never /odom or /tf_static), the shedder that skips
superseded scan pairs while the node is behind, and the CPU share of background tasks. Fake clocks,
no bus, no sleeps.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from mapg_robot.nodes.input_queue import cdr_stamp_ns

REPO = Path(__file__).resolve().parent.parent
LOG = REPO / "logs" / "default.mcap"


def _raw(topic: str, msgtype: str, stamp_ns: int, size: int = 0):
    """A QueuedSample whose CDR holds only what the queue reads: encapsulation + header stamp."""
    import struct

    from mapg_robot.bus.types import SampleInfo
    from mapg_robot.nodes.base import QueuedSample

    cdr = b"\x00\x01\x00\x00" + struct.pack("<iI", *divmod(stamp_ns, 10**9)) + bytes(max(0, size - 12))
    return QueuedSample(topic, msgtype, cdr, SampleInfo(topic, None, time.time_ns(), cdr))


def _drain(q) -> list[tuple[str, int]]:
    from mapg_robot.nodes.input_queue import cdr_stamp_ns

    out = []
    while (got := q.get(0.0)) is not None:
        out.append((got[0].topic, cdr_stamp_ns(got[0].cdr, got[0].msgtype)))
    return out


def test_cdr_stamp_ns_reads_the_header_without_decoding():
    from mapg_robot.logio.reader import read_messages
    from mapg_robot.msgs.typestore import deserialize
    from mapg_robot.nodes.input_queue import cdr_stamp_ns
    from mapg_robot.nodes.mapping_topics import header_stamp_ns

    seen = {}
    for m in read_messages(LOG):
        seen.setdefault(m.topic, m)
    for m in seen.values():
        got = cdr_stamp_ns(m.cdr, m.msgtype)
        assert got == (None if m.msgtype.startswith(("tf2_msgs", "rosgraph")) else header_stamp_ns(deserialize(m.cdr, m.msgtype)))
    assert {m.msgtype for m in seen.values() if cdr_stamp_ns(m.cdr, m.msgtype)} >= {
        "sensor_msgs/msg/LaserScan", "nav_msgs/msg/Odometry", "sensor_msgs/msg/Image", "vision_msgs/msg/Detection3DArray"}


def test_input_queue_drops_the_oldest_scans_never_tf_static_and_keeps_the_odometry():
    from mapg_robot.nodes.input_queue import LASER, ODOM, TF, InputQueue

    ms = 10**6
    q = InputQueue(max_sensor=4, odom={"/odom"}, keep={"/tf_static"})
    q.put(_raw("/tf_static", TF, 0), key="/tf_static")
    for i in range(10):  # the mapper is stuck: 10 scans and 10 odometry samples arrive
        q.put(_raw("/scan", LASER, 100 * ms * i), key="/scan")
        q.put(_raw("/odom", ODOM, 100 * ms * i + 50 * ms), key="/odom")
    assert q.stats.dropped == 6 and q.stats.dropped_per_key == {"/scan": 6} and len(q) == 15
    assert q.received() == {"/scan": 900 * ms, "/odom": 950 * ms}
    expected = ([("/tf_static", None)] + [("/odom", 100 * ms * i + 50 * ms) for i in range(6)]
                + [x for i in range(6, 10) for x in (("/scan", 100 * ms * i), ("/odom", 100 * ms * i + 50 * ms))])
    assert _drain(q) == expected  # arrival order across the classes; the four newest scans
    assert q.stats.popped == 15 and q.bytes == 0 and q.keys_active(0.0) == set()

    q = InputQueue(max_sensor=100, max_odom=3, odom={"/odom"})  # /odom bounded on its own
    for i in range(5):
        q.put(_raw("/odom", ODOM, i), key="/odom")
        q.put(_raw("/scan", LASER, i), key="/scan")
    assert q.stats.dropped_per_key == {"/odom": 2} and [s for t, s in _drain(q) if t == "/odom"] == [2, 3, 4]

    q = InputQueue(max_sensor=100, max_bytes=100)  # and by bytes (camera images are big)
    for i in range(5):
        q.put(_raw("/image", "sensor_msgs/msg/Image", i, size=30), size_bytes=30, key="/image")
    assert len(q) == 3 and q.bytes == 90 and q.stats.dropped_per_key == {"/image": 2}


def test_shedder_skips_superseded_scan_pairs_only_while_behind_and_nearly_still():
    """Behind (popped after waiting > behind_s): a left/right scan pair goes when both lidars have a newer
    scan waiting and the wheels moved less than half a keyframe step since the last mapped pair; the
    first and the newest pair, /odom and detections always reach the mapper. Keeping up, or driving
    fast: nothing is skipped. A fake clock and fake wheels: no sleeps."""
    from mapg_robot.nodes.input_queue import DETECTIONS, LASER, ODOM, InputQueue, Shedder

    ms, now = 10**6, [0.0]
    pair = ("/scan_left", "/scan_right")
    every = [x for i in range(5) for x in (("/scan_left", 100 * i), ("/scan_right", 100 * i + 3))]
    for wait_s, speed, skipped in ((0.5, 0.0, 0), (2.0, 0.0, 6), (2.0, 0.1, 4), (2.0, 3.0, 0)):  # speed m/s
        q = InputQueue(max_sensor=10_000, odom={"/odom"}, clock=lambda: now[0])
        motion = lambda a, b: (speed * (b - a) * 1e-9, 0.0)  # noqa: E731
        shed = Shedder(1.0, {t: pair for t in pair}, after_ns=20 * ms, motion=motion, min_motion=(0.025, 0.1))
        now[0] = 0.0
        for i in range(5):  # five pairs at 10 Hz (the right one 3 ms later), /odom and a detection between
            q.put(_raw("/scan_left", LASER, 100 * ms * i), key="/scan_left")
            q.put(_raw("/scan_right", LASER, 100 * ms * i + 3 * ms), key="/scan_right")
            q.put(_raw("/odom", ODOM, 100 * ms * i + 50 * ms), key="/odom")
            q.put(_raw("/det", DETECTIONS, 100 * ms * i + 60 * ms), key="/det")
        now[0] = wait_s
        kept = []
        while (got := q.get(0.0)) is not None:
            s, waited = got
            if not shed.skip(s.topic, s.cdr, s.msgtype, waited, q):
                kept.append((s.topic, cdr_stamp_ns(s.cdr, s.msgtype) // ms))
        assert shed.skipped == skipped and sum(shed.skipped_per_topic.values()) == skipped, (wait_s, speed)
        assert [t for t, _ in kept].count("/odom") == 5 and [t for t, _ in kept].count("/det") == 5
        scans = [x for x in kept if x[0].startswith("/scan")]
        if speed == 0.0 and skipped:  # standing: the first pair and the newest
            assert scans == every[:2] + every[-2:]
        elif speed == 0.1:  # 1 cm per scan, half a keyframe step 2.5 cm: every third pair
            assert scans == every[:2] + every[6:8] + every[-2:]
        else:
            assert scans == every
    shed = Shedder(1.0, {t: pair for t in pair})  # without wheel odometry: nothing is ever skipped
    q = InputQueue(max_sensor=100, clock=lambda: 0.0)
    for i in range(3):
        q.put(_raw("/scan_left", LASER, 100 * ms * i), key="/scan_left")
        q.put(_raw("/scan_right", LASER, 100 * ms * i), key="/scan_right")
    now[0] = 5.0
    assert not any(shed.skip(s.topic, s.cdr, s.msgtype, 5.0, q) for s, _ in iter(lambda: q.get(0.0), None))


def test_cpu_share_spaces_a_task_by_the_feeding_cpu_it_must_leave():
    from mapg_robot.nodes.input_queue import CpuShare

    b = CpuShare(0.25)
    assert b.due("snapshot", 0.0)  # never ran
    b.spent("snapshot", 0.1, 1.0)  # a 0.1 s snapshot: at most a quarter, so 0.3 s of feeding first
    assert not b.due("snapshot", 1.29) and b.due("snapshot", 1.3) and b.due("rooms", 1.0)
    with pytest.raises(ValueError):
        CpuShare(1.0)


@pytest.mark.parametrize("rate", [1.0, 8.0])
def test_input_queue_drops_scans_max_lag_old_in_sensor_and_wall_time(rate):
    """Live (rate 1) a sample max_lag_s behind its topic's newest has waited as long and goes; a
    log replayed 8x faster is not thinned by its compressed sensor time. A fake clock: no sleeps."""
    from mapg_robot.nodes.input_queue import IMAGE, LASER, InputQueue

    now = [0.0]
    q = InputQueue(max_sensor=10_000, max_lag_s=1.0, clock=lambda: now[0])
    t0, offset = 1_700_000_000 * 10**9, 1000 * 10**9  # the camera's clock is 1000 s off: staleness is per topic
    for i in range(51):  # 5 s of sensor time at 10 Hz; nothing is taken out
        now[0] = i * 0.1 / rate
        q.put(_raw("/scan", LASER, t0 + i * 10**8), key="/scan")
        q.put(_raw("/cam", IMAGE, t0 + offset + i * 10**8), key="/cam")
    got = _drain(q)
    if rate == 1.0:
        assert [s - t0 for t, s in got if t == "/scan"] == [i * 10**8 for i in range(40, 51)]  # the last second
        assert len([t for t, _ in got if t == "/cam"]) == 11
        assert q.stats.dropped_per_key == {"/scan": 40, "/cam": 40}
    else:  # waited at most 0.625 s of wall time: none dropped
        assert len(got) == 102 and q.stats.dropped == 0
