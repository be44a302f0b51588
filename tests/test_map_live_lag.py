"""A live mapping node that cannot keep up stays current: its localisation is never 30 s stale.

`mapg bench motion` on a loaded 2-core machine (load 13-20) found the mapping node up to 37 s of
sensor time behind during the operator's tour (798 scans dropped only once 30 s old): the pose it
publishes, the newest keyframe's correction times the wheel odometry since, then carried that long
a stretch of wheel drift (0.3-0.7 m at command time, the follower "diverged: 0.72 m from the
reference"). With the node's default queue settings the oldest scans go once they are
`lag_warn_s` behind, so a mapper at half the input rate works on fresh data. Fake clock, no sleeps.
"""

from __future__ import annotations

import struct

from mapg_robot.bus.types import SampleInfo
from mapg_robot.nodes.base import QueuedSample
from mapg_robot.nodes.input_queue import IMAGE, LASER, ODOM, TF, InputQueue, cdr_stamp_ns


COST = {LASER: 1.0, IMAGE: 1.0, ODOM: 0.3, TF: 0.0}  # mapper work per message (a scan's ICP vs an /odom sample)


def _sample(topic: str, msgtype: str, stamp_ns: int) -> QueuedSample:
    cdr = b"\x00\x01\x00\x00" + struct.pack("<iI", *divmod(stamp_ns, 10**9))
    return QueuedSample(topic, msgtype, cdr, SampleInfo(topic, None, stamp_ns, cdr))  # received at its stamp


def test_a_mapper_at_half_the_input_rate_stays_within_the_warning_lag_with_the_default_queue():
    from mapg_robot.config.app import load_config

    nc = load_config(None, environ={}).mapping_node
    now = [0.0]
    q = InputQueue(nc.queue_max_messages, int(nc.queue_max_mb * 1e6), nc.queue_max_odom_messages, nc.queue_max_lag_s,
                   odom={"/odom"}, keep={"/tf_static"}, clock=lambda: now[0],  # as nodes/mapping_node.py builds it
                   live_max_lag_s=nc.queue_live_max_lag_s, live_clock_s=nc.queue_live_clock_s)
    streams = [("/scan_left", LASER, 10), ("/scan_right", LASER, 10), ("/odom", ODOM, 30), ("/rgb", IMAGE, 2)]
    q.put(_sample("/tf_static", TF, 1), 0, "/tf_static")
    newest_scan, oldest_fed, budget = 0, {}, 0.0
    for tick in range(1, 60 * 30 + 1):  # 60 s of sensor time at 1/30 s steps, live (sensor time = wall time)
        now[0] = tick / 30.0
        t_ns = int(now[0] * 1e9)
        for topic, msgtype, hz in streams:
            if tick % (30 // hz) == 0:
                q.put(_sample(topic, msgtype, t_ns), 1000, topic)
                newest_scan = t_ns if msgtype == LASER else newest_scan
        budget += 0.5 * sum(hz * COST[m] for _, m, hz in streams) / 30.0  # the mapper does half of what comes in
        while budget > 0.0 and (got := q.get(0.0)) is not None:
            s = got[0]
            budget -= COST[s.msgtype]
            if s.msgtype == LASER:
                oldest_fed[tick] = (newest_scan - cdr_stamp_ns(s.cdr, s.msgtype)) * 1e-9
    late = [lag for tick, lag in oldest_fed.items() if tick > 30 * 10]  # after the first 10 s
    assert late and max(late) <= nc.lag_warn_s + 0.2, max(late)
    assert q.stats.dropped_per_key.get("/tf_static", 0) == 0
    assert nc.queue_live_max_lag_s <= nc.lag_warn_s


def test_a_replay_stamped_far_from_the_wall_clock_keeps_the_long_bound():
    """A log replayed faster than recorded (stamps years before the wall clock) is not live: only
    queue_max_lag_s (30 s) thins it, so `mapg replay --rate 8` still maps every scan on a busy box."""
    now = [0.0]
    q = InputQueue(10_000, None, 100_000, 30.0, odom={"/odom"}, clock=lambda: now[0], live_max_lag_s=2.0)
    for k in range(100):  # 10 s of a 2023 log at 10 Hz, put over 10 s of wall time, never taken
        now[0] = 0.1 * k
        s = _sample("/scan", LASER, 1_700_000_000 * 10**9 + k * 10**8)
        s = QueuedSample(s.topic, s.msgtype, s.cdr, SampleInfo(s.topic, None, 1_800_000_000 * 10**9, s.cdr))
        q.put(s, 100, "/scan")
    assert q.stats.dropped == 0 and len(q) == 100
    live = InputQueue(10_000, None, 100_000, 30.0, odom={"/odom"}, clock=lambda: now[0], live_max_lag_s=2.0)
    for k in range(100):  # the same, received at its stamp (a robot; the fake clock is not epoch): 2 s bound
        now[0] = 0.1 * k
        live.put(_sample("/scan", LASER, 10**9 + k * 10**8), 100, "/scan")
    assert 75 <= live.stats.dropped <= 80
