"""The mapping node's bounded input queue (`InputQueue`): Zenoh callbacks in, the worker thread out.

Also the ROS types of the node's inputs and `cdr_stamp_ns`, which reads a sample's header stamp
from its CDR without decoding it (what the queue's lag bound and the node's lag report use).
"""

from __future__ import annotations

import itertools
import struct
import threading
import time
from collections import deque
from typing import Any

from mapg_robot.nodes.base import QueuedSample
from mapg_robot.nodes.work import QueueStats

LASER, CLOUD = "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/PointCloud2"
IMAGE, INFO = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"
ODOM, TF = "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"
DETECTIONS = "vision_msgs/msg/Detection3DArray"
#: types that begin with a std_msgs/Header: their stamp is at a fixed CDR offset
HEADER_FIRST = frozenset({LASER, CLOUD, IMAGE, INFO, ODOM, DETECTIONS})


def cdr_stamp_ns(cdr: bytes, msgtype: str) -> int | None:
    """The header stamp of a CDR sample whose type begins with a std_msgs/Header, without decoding
    it (int32 sec, uint32 nanosec right after the 4-byte encapsulation header); None otherwise."""
    if msgtype not in HEADER_FIRST or len(cdr) < 12:
        return None
    sec, nsec = struct.unpack_from("<iI" if cdr[1] & 1 else ">iI", cdr, 4)  # encapsulation 0x0001: little-endian
    return sec * 1_000_000_000 + nsec


class InputQueue:
    """The mapping node's input queue: Zenoh callbacks (any thread) -> the worker, in arrival order.

    `put` never blocks. One FIFO per topic; topics fall in three classes, bounded apart:
    - sensor streams (all but `odom` and `keep`): at most `max_sensor` samples and `max_bytes` of
      CDR together, and none `max_lag_s` old: that much sensor time behind the newest sample of
      its own topic AND as long waiting here (the two agree live; a log replayed faster than it
      was recorded is not thinned by its compressed sensor time); beyond, the OLDEST are
      dropped (fresh data wins, as with ROS keep-last);
    - `odom` topics: at most `max_odom` samples each, so the odometry between the scans that
      stay is complete;
    - `keep` topics (/tf_static): never dropped.
    Drops are counted per topic (`stats.dropped_per_key`). Header stamps are read from the CDR at
    `put` (`cdr_stamp_ns`); `received()` is the newest per topic, for the node's lag. The worker
    uses it as a WorkQueue (`get`, `keys_active`, `stats`, `last_put_s`).
    """

    def __init__(self, max_sensor: int, max_bytes: int | None = None, max_odom: int = 100_000,
                 max_lag_s: float | None = None, odom: set[str] | frozenset = frozenset(),
                 keep: set[str] | frozenset = frozenset(), clock=time.monotonic):
        if max_sensor < 1 or max_odom < 1:
            raise ValueError("an InputQueue needs room for at least one sample of each class")
        self.max_sensor, self.max_odom = int(max_sensor), int(max_odom)
        self.max_bytes = None if max_bytes is None else int(max_bytes)
        self.max_lag_ns = None if max_lag_s is None else int(max_lag_s * 1e9)
        self.odom, self.keep = frozenset(odom), frozenset(keep)
        self._clock = clock  # time.monotonic, or a test's
        self.stats = QueueStats()
        self._fifo: dict[str, deque[tuple]] = {}  # topic -> (seq, t_put, size, stamp_ns, item)
        self._len = self._sensor_len = self._bytes = self._sensor_bytes = 0
        self._seq = itertools.count()
        self._cond = threading.Condition()
        self._received_ns: dict[str, int] = {}
        self.first_ns: int | None = None  # the first header stamp received (of a sensor or odom topic)
        self.last_put_s = 0.0  # time.monotonic() of the newest put (0 = never)
        self.last_drop_s = 0.0  # ... of the newest drop
        self.last_put_by_key: dict[str, float] = {}

    def __len__(self) -> int:
        return self._len

    @property
    def bytes(self) -> int:
        return self._bytes

    def received(self) -> dict[str, int]:
        """{topic: newest header stamp received (ns)} of the stamped sensor and odom topics."""
        with self._cond:
            return dict(self._received_ns)

    def _sensor(self, key: str) -> bool:
        return key not in self.keep and key not in self.odom

    def put(self, item: Any, size_bytes: int = 0, key: str = "") -> None:
        now, size = self._clock(), int(size_bytes)
        stamp = cdr_stamp_ns(item.cdr, item.msgtype) if isinstance(item, QueuedSample) else None
        sensor = self._sensor(key)
        with self._cond:
            q = self._fifo.setdefault(key, deque())
            q.append((next(self._seq), now, size, stamp, item))
            self._len += 1
            self._bytes += size
            self.stats.pushed += 1
            if stamp and key not in self.keep:
                self._received_ns[key] = max(self._received_ns.get(key, stamp), stamp)
                self.first_ns = stamp if self.first_ns is None else self.first_ns
            if sensor:
                self._sensor_len += 1
                self._sensor_bytes += size
                while q and self.max_lag_ns is not None and self._stale(q[0], stamp, now):
                    self._drop(key, now)  # fell behind its own topic's newest sample, and waited as long
                while self._sensor_len > self.max_sensor or (
                        self.max_bytes is not None and self._sensor_bytes > self.max_bytes and self._sensor_len > 1):
                    self._drop(min((k for k, d in self._fifo.items() if d and self._sensor(k)),
                                   key=lambda k: self._fifo[k][0][0]), now)  # the oldest sensor sample
            elif key in self.odom:
                while len(q) > self.max_odom:
                    self._drop(key, now)
            self.stats.max_depth = max(self.stats.max_depth, self._len)
            self.last_put_s = self.last_put_by_key[key] = now
            self._cond.notify()

    def _stale(self, entry: tuple, newest_ns: int | None, now: float) -> bool:
        old_ns, t_put = entry[3], entry[1]
        return bool(old_ns and newest_ns and old_ns < newest_ns - self.max_lag_ns
                    and (now - t_put) * 1e9 >= self.max_lag_ns)

    def _pop(self, key: str) -> tuple:
        entry = self._fifo[key].popleft()
        self._len -= 1
        self._bytes -= entry[2]
        if self._sensor(key):
            self._sensor_len -= 1
            self._sensor_bytes -= entry[2]
        return entry

    def _drop(self, key: str, now: float) -> None:
        self._pop(key)
        st = self.stats
        st.dropped += 1
        st.dropped_per_key = {**st.dropped_per_key, key: st.dropped_per_key.get(key, 0) + 1}  # copy: status reads it
        self.last_drop_s = now

    def get(self, timeout_s: float) -> tuple[Any, float] | None:
        """(item, seconds it waited) of the oldest waiting sample, or None after `timeout_s`."""
        with self._cond:
            if not self._len and not self._cond.wait_for(lambda: self._len > 0, timeout_s):
                return None
            key = min((k for k, d in self._fifo.items() if d), key=lambda k: self._fifo[k][0][0])
            _, t_put, _, _, item = self._pop(key)
            self.stats.popped += 1
        return item, self._clock() - t_put

    def keys_active(self, within_s: float) -> set[str]:
        """Keys with samples still waiting here or a put within the last `within_s` seconds."""
        now = self._clock()
        with self._cond:
            return {k for k, t in self.last_put_by_key.items() if now - t < within_s or self._fifo.get(k)}
