"""A passive tap on the bus: counts and decodes every ROS topic of a domain.

It is what `mapg demo` and `mapg monitor` show, and it doubles as a conformance check:
each sample is decoded from CDR by the type named in its rmw_zenoh key and its
attachment is parsed, exactly as a ROS 2 rmw_zenoh subscriber would.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from mapg_robot.msgs.typestore import deserialize


@dataclass
class TopicTally:
    topic: str
    msgtype: str
    count: int = 0
    bytes: int = 0
    decode_errors: int = 0
    bad_attachments: int = 0
    out_of_order: int = 0
    last_seq: int = -1
    first_wall: float = 0.0
    last_wall: float = 0.0

    @property
    def rate_hz(self) -> float:
        span = self.last_wall - self.first_wall
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass
class BusMonitor:
    """Subscribe with `attach(bus)`; read `tallies` (topic -> TopicTally) at any time."""

    decode: bool = True
    tallies: dict[str, TopicTally] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def attach(self, bus, topic_pattern: str = "**"):
        return bus.subscribe_any(topic_pattern, self._on_sample)

    def _on_sample(self, key, info) -> None:
        now = time.monotonic()
        ok = True
        if self.decode:
            try:
                deserialize(info.cdr, key.msgtype)
            except Exception:  # any decoder failure counts against the topic
                ok = False
        with self._lock:
            t = self.tallies.get(key.topic)
            if t is None:
                t = self.tallies[key.topic] = TopicTally(key.topic, key.msgtype, first_wall=now)
            t.count += 1
            t.bytes += len(info.cdr)
            t.last_wall = now
            if not ok:
                t.decode_errors += 1
            if info.attachment is None:
                t.bad_attachments += 1
            else:
                if info.attachment.sequence_number <= t.last_seq:
                    t.out_of_order += 1
                t.last_seq = info.attachment.sequence_number

    @property
    def total(self) -> int:
        with self._lock:
            return sum(t.count for t in self.tallies.values())

    def snapshot(self) -> list[TopicTally]:
        with self._lock:
            return [TopicTally(**{k: getattr(t, k) for k in t.__dataclass_fields__}) for t in
                    sorted(self.tallies.values(), key=lambda t: t.topic)]
