"""Replay an MCAP log onto the Zenoh bus at the recorded pacing: the hardware stand-in."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mapg_robot.bus.keys import HISTORY_KEEP_ALL, QosProfile
from mapg_robot.errors import TruncatedLogError
from mapg_robot.logio.reader import log_topics, read_messages
from mapg_robot.msgs.geometry import stamp_from_ns
from mapg_robot.msgs.typestore import msg_class

# Reliable keep-all: rmw_zenoh then blocks instead of dropping under congestion, so a
# replay at --max loses nothing.
LOSSLESS = QosProfile(history=HISTORY_KEEP_ALL)
CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


@dataclass
class ReplayStats:
    messages: int = 0
    bytes: int = 0
    wall_s: float = 0.0
    log_span_s: float = 0.0
    clock_messages: int = 0
    loops: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    truncated: TruncatedLogError | None = None

    @property
    def messages_per_s(self) -> float:
        return self.messages / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def mb_per_s(self) -> float:
        return self.bytes / 1e6 / self.wall_s if self.wall_s > 0 else 0.0


def replay(
    path: str | Path,
    bus,
    rate: float | None = 1.0,
    loop: bool = False,
    topics: set[str] | None = None,
    clock_hz: float | None = 100.0,
    progress: Callable[[int, int], None] | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> ReplayStats:
    """Publish every message of `path` on `bus` (a mapg_robot.bus.Bus).

    `rate` scales the recorded pacing (2.0 = twice as fast); None replays as fast as
    possible. `/clock` (rosgraph_msgs/Clock) carries the log time at `clock_hz` (None: off).
    A log that recorded its own /clock is replayed with that instead of a synthesized one.
    `progress(messages_sent, bytes_sent)` is called after each message. A damaged log is
    replayed as far as it can be salvaged; then `stats.truncated` holds the error.
    """
    stats = ReplayStats()
    publishers: dict[tuple[str, str], object] = {}
    if clock_hz and CLOCK_TOPIC in (log_topics(path) or set()):
        clock_hz = None  # the log carries its own /clock
    clock_pub = bus.publisher(CLOCK_TOPIC, CLOCK_TYPE) if clock_hz else None
    Clock = msg_class(CLOCK_TYPE)
    clock_period_ns = int(1e9 / clock_hz) if clock_hz else 0
    t_wall0 = time.perf_counter()
    while True:
        log_t0: int | None = None
        next_clock_ns = 0
        last_ns = 0
        loop_wall0 = time.perf_counter()
        try:
            for m in read_messages(path, topics):
                if should_stop():
                    return _finish(stats, t_wall0)
                if log_t0 is None:
                    log_t0 = m.log_time_ns
                    next_clock_ns = log_t0
                if rate is not None:
                    due = loop_wall0 + (m.log_time_ns - log_t0) * 1e-9 / rate
                    delay = due - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                while clock_pub is not None and next_clock_ns <= m.log_time_ns:
                    clock_pub.publish(Clock(clock=stamp_from_ns(next_clock_ns)))
                    stats.clock_messages += 1
                    next_clock_ns += clock_period_ns
                key = (m.topic, m.msgtype)
                pub = publishers.get(key)
                if pub is None:
                    pub = publishers[key] = bus.publisher(m.topic, m.msgtype, qos=LOSSLESS)
                pub.publish_cdr(m.cdr)  # source timestamp = now, as a live publisher's
                stats.messages += 1
                stats.bytes += len(m.cdr)
                stats.per_topic[m.topic] = stats.per_topic.get(m.topic, 0) + 1
                last_ns = m.log_time_ns
                if progress is not None:
                    progress(stats.messages, stats.bytes)
        except TruncatedLogError as exc:
            stats.truncated = exc
            loop = False
        if log_t0 is not None:
            stats.log_span_s += (last_ns - log_t0) * 1e-9
        stats.loops += 1
        if not loop or should_stop() or log_t0 is None:
            break
    return _finish(stats, t_wall0)


def _finish(stats: ReplayStats, t_wall0: float) -> ReplayStats:
    stats.wall_s = time.perf_counter() - t_wall0
    return stats
