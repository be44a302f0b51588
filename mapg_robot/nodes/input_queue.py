"""The mapping node's bounded input queue (`InputQueue`): Zenoh callbacks in, the worker thread out.

Also the ROS types of the node's inputs, `cdr_stamp_ns`, which reads a sample's header stamp
from its CDR without decoding it (what the queue's lag bound and the node's lag report use), and
`Shedder`, which skips superseded samples while the worker is behind.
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

    def newest_waiting_ns(self, key: str) -> int | None:
        """Header stamp of the newest sample of `key` still waiting here (None: none waits)."""
        with self._cond:
            q = self._fifo.get(key)
            return q[-1][3] if q else None

    def oldest_wait_s(self) -> float:
        """How long the oldest waiting sample has waited (s of wall time; 0 when none waits)."""
        with self._cond:
            heads = [d[0][1] for d in self._fifo.values() if d]
            return self._clock() - min(heads) if heads else 0.0

    def keys_active(self, within_s: float) -> set[str]:
        """Keys with samples still waiting here or a put within the last `within_s` seconds."""
        now = self._clock()
        with self._cond:
            return {k for k, t in self.last_put_by_key.items() if now - t < within_s or self._fifo.get(k)}


class Shedder:
    """Load shedding while the mapping thread is behind: skip samples a newer one supersedes.

    A sample popped after waiting more than `behind_s` (wall time, receipt -> worker) means the
    worker is behind. Then a sample of a superseding topic (the scans, a cloud, the depth image,
    CameraInfo: streams where the newest sample is what counts) is skipped, undecoded, when
    - every topic of its group already has a newer sample waiting (`after_ns` later: the scans of
      several lidars are one group, so left and right go as a pair and the front end still pairs);
    - the robot moved less than `min_motion` (m, rad; half a keyframe step) since the last sample
      of its topic that was mapped, by the wheel odometry `motion(from_ns, to_ns)` -> (m, rad) or
      None (unknown: kept), and that sample is less than `max_gap_ns` old.
    So a standing robot maps only its newest scan, a driving one still gets about two scans per
    keyframe (every keyframe is made, the map covers the whole path), and no stream goes unmapped
    for longer than `max_gap_ns`. /odom, /tf_static, detections and RGB images are never skipped
    (the wheel odometry between the scans stays complete, and every detection is fused); without
    `motion` nothing is. When the worker keeps up nothing is skipped: the map is the same as
    offline. Skips are counted per topic.
    """

    def __init__(self, behind_s: float, groups: dict[str, tuple[str, ...]], after_ns: int = 0,
                 motion=None, min_motion: tuple[float, float] = (0.25, 0.17), max_gap_ns: int | None = None):
        self.behind_s = float(behind_s)
        self.groups = dict(groups)  # superseding topic -> the topics skipped together with it
        self.after_ns = int(after_ns)
        self.motion = motion
        self.min_motion = (float(min_motion[0]), float(min_motion[1]))
        self.max_gap_ns = int(self.behind_s * 1e9) if max_gap_ns is None else int(max_gap_ns)
        self._kept: dict[str, int] = {}  # topic -> header stamp of its newest sample that was not skipped
        self.skipped = 0
        self.skipped_per_topic: dict[str, int] = {}

    def behind(self, wait_s: float) -> bool:
        return wait_s > self.behind_s

    def skip(self, topic: str, cdr: bytes, msgtype: str, wait_s: float, queue: InputQueue) -> bool:
        """Whether to skip this popped sample (and count it); called for every sample the worker pops."""
        group = self.groups.get(topic)
        if group is None:
            return False
        stamp = cdr_stamp_ns(cdr, msgtype)
        if stamp is None:
            return False
        if self._superseded(topic, group, stamp, wait_s, queue):
            self.skipped += 1
            self.skipped_per_topic = {**self.skipped_per_topic, topic: self.skipped_per_topic.get(topic, 0) + 1}
            return True
        self._kept[topic] = stamp
        return False

    def _superseded(self, topic: str, group: tuple[str, ...], stamp: int, wait_s: float, queue: InputQueue) -> bool:
        last = self._kept.get(topic)
        if not self.behind(wait_s) or self.motion is None or last is None or not 0 <= stamp - last < self.max_gap_ns:
            return False
        for t in group:
            newest = queue.newest_waiting_ns(t)
            if newest is None or newest <= stamp + self.after_ns:
                return False
        moved = self.motion(last, stamp)
        return moved is not None and moved[0] < self.min_motion[0] and moved[1] < self.min_motion[1]


class CpuShare:
    """Periodic work that yields to the input while the worker is behind (snapshots, rooms).

    After a run of task `name` that cost c CPU seconds, the next is `due` once the feeding has
    spent c (1 - share) / share CPU seconds since: the task then takes at most `share` of the CPU
    the two use together, however little the machine gives the process (a CPU budget, not a wall
    period, so it adapts to the load and to the task's own cost as the map grows).
    """

    def __init__(self, share: float):
        if not 0.0 < share < 1.0:
            raise ValueError("a CPU share must lie strictly between 0 and 1")
        self.share = float(share)
        self._last: dict[str, tuple[float, float]] = {}  # name -> (cost of its last run, feed CPU then)

    def due(self, name: str, feed_cpu_s: float) -> bool:
        last = self._last.get(name)
        return last is None or feed_cpu_s - last[1] >= last[0] * (1.0 - self.share) / self.share

    def spent(self, name: str, cost_s: float, feed_cpu_s: float) -> None:
        self._last[name] = (float(cost_s), float(feed_cpu_s))


def superseding_groups(cfg, mapper, inputs: dict[str, str]) -> dict[str, tuple[str, ...]]:
    """Shedder groups of the mapping node's inputs: topic -> the topics skipped with it. The scans of
    the 2D front end are one group (paired by stamp), the RGB-D front end's images one, a 3D cloud,
    the depth obstacle layer's image and CameraInfo each their own; other inputs are never skipped."""
    kind, fe = cfg.mapping.odom.frontend, mapper.frontend
    groups: dict[str, tuple[str, ...]] = {}
    if kind == "scan2d":
        groups.update({t: tuple(fe.topics) for t in fe.topics})
    elif kind == "lidar3d":
        groups[fe.topic] = (fe.topic,)
    else:
        images = tuple(t for t, k in fe.kinds.items() if k != "info")
        groups.update({t: images for t in images})
    cam = cfg.robot.camera
    if cam is not None and kind != "rgbd" and cam.depth_topic in inputs:
        groups[cam.depth_topic] = (cam.depth_topic,)
    groups.update({t: (t,) for t, m in inputs.items() if m == INFO})
    return {t: g for t, g in groups.items() if t in inputs and all(x in inputs for x in g)}
