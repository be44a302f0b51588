"""Sampled messages of the candidate topics -> a LogSensors: `_Collector` (how many samples of each
topic, what each one showed), shared by the log reader (inspect.py) and the bus (live.py), and the
nominal rate of a topic from its header stamps."""

from __future__ import annotations

from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.mapping.autoconfig.sensors import (
    CLOUD,
    COLOUR_ENCODINGS,
    DEPTH_ENCODINGS,
    IMAGE,
    INFO,
    LASER,
    ODOM,
    TF,
    CameraInfoInfo,
    CloudInfo,
    ImageInfo,
    LaserInfo,
    LogSensors,
    OdomInfo,
)

_TIME_FIELDS = ("time", "t", "timestamp", "time_stamp", "offset_time")  # lidar3d's time_field: auto


def _rate(stamps: list[int], count: int | None, duration_s: float | None) -> float | None:
    """Nominal rate (Hz): the median header-stamp period of the samples (robust to gaps), else (too few
    samples, or bursts of near-equal stamps) the log's count over its span."""
    mean = (count - 1) / duration_s if count and count > 1 and duration_s else None
    s = np.asarray(sorted(set(stamps)), dtype=np.int64)
    if s.size >= 5:
        d = np.diff(s)
        median = float(1e9 / np.median(d))
        if mean is None or median < 3.0 * mean:  # else bursts of near-equal stamps (CARMEN odometry)
            return median
    return mean


class _Collector:
    """Turns sampled messages of the candidate topics into a LogSensors (never raises on a bad sample)."""

    LIMITS = {LASER: 20, CLOUD: 5, IMAGE: 3, INFO: 2, ODOM: 5}
    TF_STATIC_LIMIT, TF_LIMIT = 50, 20

    def __init__(self, topics: dict[str, str], counts: dict[str, int] | None = None, scale: float = 1.0):
        self.topics, self.counts = topics, counts or {}
        self.limit: dict[str, int] = {}
        for t, ty in topics.items():
            if ty == TF:
                self.limit[t] = self.TF_STATIC_LIMIT if _is_static_tf(t) else self.TF_LIMIT
            elif ty in self.LIMITS:
                self.limit[t] = max(1, int(round(self.LIMITS[ty] * scale)))
        self.seen: dict[str, int] = {t: 0 for t in self.limit}
        self.data: dict[str, list[Any]] = {t: [] for t in self.limit}
        self.tf_static: dict[str, tuple[str, np.ndarray]] = {}
        self.tf_dynamic: dict[str, str] = {}
        self.bad = 0

    def wants(self, topic: str) -> bool:
        return topic in self.limit and self.seen[topic] < self.limit[topic]

    def done(self, at_least: int | None = None) -> bool:
        """Every topic has its samples (or all the log has of it); `at_least`: this many suffice."""
        return all(self.seen[t] >= min(n if at_least is None else min(n, at_least), self.counts.get(t, n))
                   for t, n in self.limit.items())

    def add(self, topic: str, msg: Any) -> None:
        from mapg_robot.msgs.geometry import ns_from_stamp, transform_to_matrix

        self.seen[topic] += 1
        ty = self.topics[topic]
        try:
            if ty == TF:
                for tf in msg.transforms:
                    if _is_static_tf(topic):
                        self.tf_static[tf.child_frame_id] = (tf.header.frame_id, transform_to_matrix(tf.transform))
                    else:
                        self.tf_dynamic[tf.child_frame_id] = tf.header.frame_id
                return
            stamp = ns_from_stamp(msg.header.stamp)
            if ty == LASER:
                r = np.asarray(msg.ranges, dtype=np.float64)
                ok = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max) & (r > 0)
                self.data[topic].append((stamp, msg.header.frame_id, len(r), float(msg.angle_min), float(msg.angle_max),
                                         float(msg.angle_increment), float(msg.range_min), float(msg.range_max),
                                         int(ok.sum()), float(r[ok].max()) if ok.any() else None))
            elif ty == CLOUD:
                from mapg_robot.msgs.sensors import pointcloud2_to_numpy

                names = [f.name for f in msg.fields]
                xyz = pointcloud2_to_numpy(msg)["xyz"]
                rng = np.linalg.norm(xyz, axis=1)
                rng = rng[rng > 0]
                self.data[topic].append((stamp, msg.header.frame_id, names, int(msg.width) * int(msg.height),
                                         int(rng.size), float(np.percentile(rng, 99)) if rng.size else None,
                                         int(msg.height), int(msg.width)))
            elif ty == IMAGE:
                valid = 0
                if msg.encoding in DEPTH_ENCODINGS:
                    from mapg_robot.msgs.sensors import depth_to_metres

                    valid = int(np.isfinite(depth_to_metres(msg)).sum())
                elif msg.encoding in COLOUR_ENCODINGS:
                    valid = int(msg.width) * int(msg.height)
                self.data[topic].append((stamp, msg.header.frame_id, str(msg.encoding), int(msg.width),
                                         int(msg.height), valid))
            elif ty == INFO:
                self.data[topic].append((stamp, msg.header.frame_id, int(msg.width), int(msg.height)))
            elif ty == ODOM:
                self.data[topic].append((stamp, msg.header.frame_id, msg.child_frame_id))
        except (MapgError, AttributeError, ValueError, TypeError, IndexError):
            self.bad += 1

    def add_cdr(self, topic: str, cdr: bytes, msgtype: str) -> bool:
        """Decode one sampled message and add it; one that does not decode counts as seen and bad (False)."""
        from mapg_robot.msgs.typestore import deserialize

        try:
            msg = deserialize(cdr, msgtype)
        except Exception:  # rosbags raises several types for bad CDR
            self.seen[topic] += 1
            self.bad += 1
            return False
        self.add(topic, msg)
        return True

    def build(self, source: str, duration_s: float | None) -> LogSensors:
        s = LogSensors(source, dict(self.topics), dict(self.counts), duration_s, tf_static=dict(self.tf_static),
                       tf_dynamic=dict(self.tf_dynamic), bad_samples=self.bad, sampled_messages=sum(self.seen.values()))
        for topic, rows in self.data.items():
            if not rows:
                continue
            ty, n = self.topics[topic], self.counts.get(topic)
            rate = _rate([r[0] for r in rows], n, duration_s)
            last = rows[-1]
            if ty == LASER:
                returns = [r[9] for r in rows if r[9] is not None]
                s.lasers.append(LaserInfo(topic, last[1], last[2], last[3], last[4], last[5], last[6], last[7], rate,
                                          len(rows), sum(r[8] > 0 for r in rows), max(returns) if returns else None))
            elif ty == CLOUD:
                p99 = [r[5] for r in rows if r[5] is not None]
                tf_name = next((f for f in _TIME_FIELDS if f in last[2]), None)
                s.clouds.append(CloudInfo(topic, last[1], last[2], tf_name, last[3], rate, len(rows),
                                          sum(r[4] > 0 for r in rows), max(p99) if p99 else None, last[6], last[7]))
            elif ty == IMAGE:
                s.images.append(ImageInfo(topic, last[1], last[2], last[3], last[4], rate, len(rows),
                                          sum(r[5] > 0 for r in rows)))
            elif ty == INFO:
                s.camera_infos.append(CameraInfoInfo(topic, last[1], last[2], last[3]))
            elif ty == ODOM:
                s.odometry.append(OdomInfo(topic, last[1], last[2], rate, len(rows)))
        return s


def _is_static_tf(topic: str) -> bool:
    return topic.rstrip("/").endswith("tf_static")


def _grow(c: _Collector) -> _Collector:
    """The collector with limits for topics learnt while reading (a log without a summary)."""
    fresh = _Collector(c.topics, c.counts)
    for t in fresh.limit:
        if t in c.seen:
            fresh.seen[t], fresh.data[t] = c.seen[t], c.data[t]
    fresh.tf_static, fresh.tf_dynamic, fresh.bad = c.tf_static, c.tf_dynamic, c.bad
    return fresh
