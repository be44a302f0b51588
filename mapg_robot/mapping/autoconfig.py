"""Self-configuration: the mapping front end and its topics chosen from what a log (or the bus) holds.

    sensors = inspect_log("cache/logs/intel.mcap")   # the summary + the first few messages per sensor topic
    choice = choose_sensors(sensors, cfg, calibration=calib)   # pure: which front end, which topics, why
    cfg, calib = choice.config, choice.calibration(calib)
    choice.summary    # one line: what was chosen and why
    choice.notes      # sentences: what is missing or assumed
    choice.as_dict()  # what `mapg map` writes into summary.json as "autoconfig"

`inspect_log` reads the MCAP summary (channels, schemas, counts, time span) and then only the first
`max_samples` messages of each candidate topic (LaserScan, PointCloud2, Image, CameraInfo, Odometry,
TFMessage), stopping as soon as each has them or `window_s` of log time has gone by. `inspect_bus`
builds the same `LogSensors` from the publishers the bus advertises (rmw_zenoh liveliness tokens)
and the first samples of each candidate topic, within a bounded wait; `configure_live` is what the
live mapping node calls once at start-up.

Rules of `choose_sensors`:
1. The configured front end's inputs (`mapping.odom.scan2d.topics` or `robot.lidars_2d`,
   `robot.lidar_3d.topic`, `robot.camera`) are all in the log: the config is kept as it is, so the
   AI Worker default log and every explicit preset map exactly as without self-configuration.
2. Otherwise the log decides, in this order: 2D LaserScan topics -> `scan2d` (every scan whose frame
   reaches the base frame through /tf_static or the calibration, merged like the AI Worker's two;
   `rate_hz` measured from the header stamps, the pairing tolerance follows it), else PointCloud2
   -> `lidar3d` (the cloud with most points), else a depth Image with a CameraInfo -> `rgbd`.
   Sensors whose samples hold no finite return are used only when nothing else has one (a note).
3. Wheel odometry: the configured topic (`robot.topics.odom`), else the Odometry topic in the log
   (the one whose child frame is the base frame first); none -> a note, the front end then
   registers without a motion prior.
4. Data-implied defaults for the chosen lasers: KISS-ICP's `max_range` and the grid's
   `max_range_m` stay below the lasers' `range_max` (beams at range_max are no-returns, they clear
   space but are not points), capped by the configured values (20 m indoors). Pose-graph and
   loop-closure settings are never touched.
5. A laser frame that reaches no base frame: the calibration's mount is used when it has one;
   otherwise the scan is taken as mounted at the base frame (identity) and a note says so. That is
   exact when the base frame is the laser's own (a log without odometry, CARMEN-style robots with
   the laser at the centre) and a lever-arm error of the mount's offset otherwise, which the
   registration-vs-wheel gates bound; refusing would leave such logs unmappable. With several
   unmounted lasers only one is used (two identity mounts would overlay two views). A depth
   camera without a mount is refused (an optical frame, z forward, is never the base frame).
6. No usable range sensor -> MapgError "topics: /odom (Odometry), /imu (Imu): no range sensor".

Explicit values win. A value counts as set by the user when pydantic recorded it as set along its
whole path (`model_fields_set` of every model from the root down: what the YAML file and the MAPG_*
variables gave `AppConfig.model_validate`), plus what the caller names in `explicit` (`mapg map
--frontend`). Defaults of nested models built with arguments in code (e.g. the 3D lidar's own
KissIcpConfig) are not user values, because their parent field is not in its model's fields set.
User values are never overridden: when the configured front end's topics were set by the user
and are missing, the choice stops with one sentence instead of guessing; a front end the user
named (`--frontend`, `mapping.odom.frontend`) is the only kind considered, its topics filled in.
The chosen config is a new, fully resolved AppConfig (defaults <- YAML <- env <- the choice); the
caller's object is not modified.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.errors import ConfigError, LogError, MapgError

log = logging.getLogger(__name__)

LASER, CLOUD = "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/PointCloud2"
IMAGE, INFO = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"
ODOM, TF = "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"
RANGE_TYPES = (LASER, CLOUD, IMAGE)
DEPTH_ENCODINGS = ("16UC1", "32FC1")  # robot.camera.depth_encoding
COLOUR_ENCODINGS = ("rgb8", "bgr8")
_TIME_FIELDS = ("time", "t", "timestamp", "time_stamp", "offset_time")  # lidar3d's time_field: auto
NO_RETURN_FRACTION = 0.99  # returns at or beyond this share of range_max are no-returns
MAX_LISTED_TOPICS = 12


# ------------------------------------------------------------------------------------ what a log holds
@dataclass
class LaserInfo:
    topic: str
    frame_id: str
    beams: int
    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    rate_hz: float | None
    samples: int
    valid_samples: int  # samples with at least one finite return inside [range_min, range_max]
    max_return_m: float | None = None

    @property
    def fov_deg(self) -> float:
        return math.degrees(abs(self.angle_increment) * self.beams)


@dataclass
class CloudInfo:
    topic: str
    frame_id: str
    fields: list[str]
    time_field: str | None
    points: int
    rate_hz: float | None
    samples: int
    valid_samples: int
    range_p99_m: float | None = None
    height: int = 1
    width: int = 0


@dataclass
class ImageInfo:
    topic: str
    frame_id: str
    encoding: str
    width: int
    height: int
    rate_hz: float | None
    samples: int
    valid_samples: int

    @property
    def is_depth(self) -> bool:
        return self.encoding in DEPTH_ENCODINGS


@dataclass
class CameraInfoInfo:
    topic: str
    frame_id: str
    width: int
    height: int


@dataclass
class OdomInfo:
    topic: str
    frame_id: str
    child_frame_id: str
    rate_hz: float | None
    samples: int


@dataclass
class LogSensors:
    """The sensors of a log (or of the bus): every topic with its type, and what samples showed."""

    source: str
    topics: dict[str, str] = field(default_factory=dict)  # topic -> ROS type, in the log's channel order
    counts: dict[str, int] = field(default_factory=dict)
    duration_s: float | None = None
    lasers: list[LaserInfo] = field(default_factory=list)
    clouds: list[CloudInfo] = field(default_factory=list)
    images: list[ImageInfo] = field(default_factory=list)
    camera_infos: list[CameraInfoInfo] = field(default_factory=list)
    odometry: list[OdomInfo] = field(default_factory=list)
    tf_static: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)  # child -> (parent, T_parent_child)
    tf_dynamic: dict[str, str] = field(default_factory=dict)  # child -> parent (/tf)
    bad_samples: int = 0  # sampled messages that did not decode into what their type promises
    sampled_messages: int = 0

    def mount(self, frame: str, base: str) -> tuple[str, np.ndarray | None]:
        """How `frame` reaches `base`: ("base", I), ("tf_static", T_base_frame), ("tf", None) through a
        moving /tf link, or ("none", None)."""
        if frame == base:
            return "base", np.eye(4)
        T, f, seen = np.eye(4), frame, set()
        while f != base and f in self.tf_static and f not in seen:
            seen.add(f)
            parent, T_pc = self.tf_static[f]
            T, f = T_pc @ T, parent
        if f == base:
            return "tf_static", T
        f, seen = frame, set()
        while f != base and f not in seen and (f in self.tf_static or f in self.tf_dynamic):
            seen.add(f)
            f = self.tf_static[f][0] if f in self.tf_static else self.tf_dynamic[f]
        return ("tf", None) if f == base else ("none", None)

    def frames(self) -> set[str]:
        out = set(self.tf_static) | set(self.tf_dynamic)
        out |= {p for p, _ in self.tf_static.values()} | set(self.tf_dynamic.values())
        return out

    def of_type(self, msgtype: str) -> list[str]:
        return [t for t, ty in self.topics.items() if ty == msgtype]

    def describe_topics(self) -> str:
        """'/odom (Odometry), /imu (Imu)' in the log's order (the first MAX_LISTED_TOPICS)."""
        items = [f"{t} ({ty.rsplit('/', 1)[-1]})" for t, ty in self.topics.items()]
        if len(items) > MAX_LISTED_TOPICS:
            items = items[:MAX_LISTED_TOPICS] + [f"{len(items) - MAX_LISTED_TOPICS} more"]
        return ", ".join(items) if items else "none"

    def as_dict(self) -> dict[str, Any]:
        """A compact JSON-able listing (for summary.json)."""
        def rnd(v):
            return None if v is None else round(float(v), 3)

        return {
            "source": self.source,
            "topics": dict(self.topics),
            "lasers": [{"topic": l.topic, "frame_id": l.frame_id, "beams": l.beams, "fov_deg": rnd(l.fov_deg),
                        "range_min": rnd(l.range_min), "range_max": rnd(l.range_max), "rate_hz": rnd(l.rate_hz),
                        "samples": l.samples, "valid_samples": l.valid_samples} for l in self.lasers],
            "clouds": [{"topic": c.topic, "frame_id": c.frame_id, "fields": c.fields, "time_field": c.time_field,
                        "points": c.points, "rate_hz": rnd(c.rate_hz), "samples": c.samples,
                        "valid_samples": c.valid_samples} for c in self.clouds],
            "images": [{"topic": i.topic, "frame_id": i.frame_id, "encoding": i.encoding, "width": i.width,
                        "height": i.height, "rate_hz": rnd(i.rate_hz)} for i in self.images],
            "camera_infos": [{"topic": c.topic, "frame_id": c.frame_id} for c in self.camera_infos],
            "odometry": [{"topic": o.topic, "frame_id": o.frame_id, "child_frame_id": o.child_frame_id,
                          "rate_hz": rnd(o.rate_hz)} for o in self.odometry],
            "tf_static": {c: p for c, (p, _) in sorted(self.tf_static.items())},
            "tf": dict(sorted(self.tf_dynamic.items())),
        }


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


def _log_summary(path: Path) -> tuple[dict[str, str], dict[str, int], float | None] | None:
    """(topic -> type in channel order, counts, duration) from the MCAP summary; None without one."""
    from mcap.reader import make_reader

    from mapg_robot.msgs.typestore import normalize_type

    try:
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception:  # no footer / summary: the caller reads the stream instead
        return None
    if summary is None:
        return None
    topics: dict[str, str] = {}
    for cid in sorted(summary.channels):
        ch = summary.channels[cid]
        schema = summary.schemas.get(ch.schema_id)
        topics.setdefault(ch.topic, normalize_type(schema.name) if schema is not None else "unknown")
    counts: dict[str, int] = {}
    duration = None
    st = summary.statistics
    if st is not None:
        for cid, n in st.channel_message_counts.items():
            ch = summary.channels.get(cid)
            if ch is not None:
                counts[ch.topic] = counts.get(ch.topic, 0) + n
        if st.message_end_time > st.message_start_time:
            duration = (st.message_end_time - st.message_start_time) * 1e-9
    return topics, counts, duration


def inspect_log(path: str | Path, max_samples: int = 20, window_s: float = 30.0) -> LogSensors:
    """The sensors of an MCAP log: its summary plus at most `max_samples` messages of each candidate
    topic (fewer for clouds and images), read from the start until each has them, or `window_s` of
    log time has passed with at least 5 of each, or 10 x `window_s` (a sensor that starts late).
    LogError for a file that is not a readable MCAP log."""
    from mapg_robot.errors import MessageTypeError, TruncatedLogError
    from mapg_robot.logio.reader import check_mcap_file, read_messages
    from mapg_robot.msgs.typestore import deserialize

    p = Path(path)
    check_mcap_file(p)
    head = _log_summary(p)
    topics, counts, duration = head if head is not None else ({}, {}, None)
    collector = _Collector(topics, counts, scale=max_samples / 20.0)
    wanted = set(collector.limit) if head is not None else None
    if wanted is not None and not wanted:
        return collector.build(str(p), duration)
    t0 = None
    try:
        with contextlib.closing(read_messages(p, wanted)) as messages:
            for m in messages:
                t0 = m.log_time_ns if t0 is None else t0
                if head is None and m.topic not in collector.topics:  # no summary: learn the topics as they come
                    collector.topics[m.topic] = m.msgtype
                    collector = _grow(collector)
                if collector.wants(m.topic):
                    try:
                        msg = deserialize(m.cdr, m.msgtype)
                    except Exception:  # rosbags raises several types for bad CDR
                        collector.seen[m.topic] += 1
                        collector.bad += 1
                        continue
                    collector.add(m.topic, msg)
                # without a summary an unseen topic may still come: only the window ends the read
                if head is not None and collector.done():
                    break
                age = m.log_time_ns - t0
                if age > window_s * 1e9 and (head is None or collector.done(at_least=5)) or age > 10 * window_s * 1e9:
                    break
    except (TruncatedLogError, MessageTypeError):
        pass  # what was read decides; the mapping run itself reports the damage
    return collector.build(str(p), duration)


def _grow(c: _Collector) -> _Collector:
    """The collector with limits for topics learnt while reading (a log without a summary)."""
    fresh = _Collector(c.topics, c.counts)
    for t in fresh.limit:
        if t in c.seen:
            fresh.seen[t], fresh.data[t] = c.seen[t], c.data[t]
    fresh.tf_static, fresh.tf_dynamic, fresh.bad = c.tf_static, c.tf_dynamic, c.bad
    return fresh


# ------------------------------------------------------------------------------------ what the user set
def explicit_paths(cfg: Any) -> set[str]:
    """Dotted paths of the values set by the user: in `model_fields_set` of every model along the path
    (what YAML and MAPG_* gave model_validate); a set sub-model also counts as a path of its own."""
    from pydantic import BaseModel

    out: set[str] = set()

    def walk(model: BaseModel, prefix: str) -> None:
        for name in model.model_fields_set:
            path = prefix + name
            out.add(path)
            value = getattr(model, name)
            if isinstance(value, BaseModel):
                walk(value, path + ".")

    walk(cfg, "")
    return out


def _is_set(explicit: set[str], path: str) -> bool:
    return any(p == path or p.startswith(path + ".") for p in explicit)


def configured_inputs(cfg: Any) -> list[tuple[str, str]]:
    """(topic, type) the configured front end reads (odometry and TF excluded)."""
    from mapg_robot.config.robot import CameraConfig, Lidar3DConfig

    kind = cfg.mapping.odom.frontend
    if kind == "scan2d":
        return [(t, LASER) for t in (cfg.mapping.odom.scan2d.topics or [l.topic for l in cfg.robot.lidars_2d])]
    if kind == "lidar3d":
        return [((cfg.robot.lidar_3d or Lidar3DConfig()).topic, CLOUD)]
    cam = cfg.robot.camera or CameraConfig()
    out = [(cam.depth_topic, IMAGE), (cam.info_topic, INFO)]
    if cfg.mapping.sensors.rgbd.use_color:
        out.append((cam.rgb_topic, IMAGE))
    return out


def _topic_key(cfg: Any, kind: str) -> str:
    """The config key holding `kind`'s input topics."""
    if kind == "scan2d":
        return "mapping.odom.scan2d.topics" if cfg.mapping.odom.scan2d.topics else "robot.lidars_2d"
    return "robot.lidar_3d" if kind == "lidar3d" else "robot.camera"


# ------------------------------------------------------------------------------------ the choice
@dataclass
class SensorChoice:
    """What `choose_sensors` decided. `config` is a new AppConfig (the caller's when `kept`)."""

    kept: bool
    frontend: str
    topics: list[str]
    odometry: str | None
    config: Any
    overrides: dict[str, Any]
    summary: str
    notes: list[str] = field(default_factory=list)
    assumed_mounts: dict[str, str] = field(default_factory=dict)  # sensor frame -> base frame, identity
    heard_mounts: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)  # live: /tf_static heard early
    sensors: LogSensors | None = None

    def calibration(self, calibration: Any) -> Any:
        """`calibration` with the assumed identity mounts (and, live, the /tf_static heard while
        choosing) added where it has no frame of that name; the same object when nothing is added."""
        if not self.assumed_mounts and not self.heard_mounts:
            return calibration
        from scipy.spatial.transform import Rotation

        from mapg_robot.calibration import Calibration, Extrinsic

        frames = dict(calibration.frames) if calibration is not None else {}
        for child, (parent, T) in self.heard_mounts.items():
            if child not in frames:
                rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz", degrees=True)
                frames[child] = Extrinsic(parent=parent, xyz=tuple(float(v) for v in T[:3, 3]),
                                          rpy_deg=tuple(float(v) for v in rpy))
        for child, parent in self.assumed_mounts.items():
            frames.setdefault(child, Extrinsic(parent=parent))
        robot_id = calibration.robot_id if calibration is not None else self.config.robot.id
        return Calibration(robot_id=robot_id, frames=frames)

    def as_dict(self) -> dict[str, Any]:
        """JSON-able record for summary.json."""
        return {"enabled": True, "kept_config": self.kept, "frontend": self.frontend, "topics": list(self.topics),
                "odometry": self.odometry, "summary": self.summary, "notes": list(self.notes),
                "overrides": _jsonable(self.overrides), "assumed_mounts": dict(self.assumed_mounts),
                "sensors": self.sensors.as_dict() if self.sensors is not None else None}


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def _put(tree: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    for k in keys[:-1]:
        tree = tree.setdefault(k, {})
    tree[keys[-1]] = value


def _hz(v: float | None) -> str:
    return f"{v:.1f} Hz" if v else "rate unknown"


@dataclass
class _Plan:
    kind: str
    topics: list[str]
    text: str
    valid: bool
    overrides: dict[str, Any]
    notes: list[str]
    assumed: dict[str, str]


class _Chooser:
    def __init__(self, sensors: LogSensors, cfg: Any, explicit: set[str], calibration: Any):
        self.s, self.cfg, self.explicit, self.calibration = sensors, cfg, explicit, calibration
        self.notes: list[str] = []
        self.unmounted: str | None = None  # why a depth camera could not be used

    def is_set(self, path: str) -> bool:
        return _is_set(self.explicit, path)

    def mount(self, frame: str, base: str) -> str:
        """'base' | 'tf_static' | 'calibration' | 'tf' (moving link only) | 'none'."""
        how, _ = self.s.mount(frame, base)
        if how in ("base", "tf_static"):
            return how
        if self.calibration is not None:
            try:
                self.calibration.T(base, frame)
                return "calibration"
            except MapgError:
                pass
        return how

    def T_base(self, frame: str, base: str) -> np.ndarray | None:
        """T_base_frame from /tf_static or the calibration; None when neither has it."""
        _, T = self.s.mount(frame, base)
        if T is None and self.calibration is not None:
            try:
                T = self.calibration.T(base, frame)
            except MapgError:
                return None
        return T

    @staticmethod
    def via(how: str) -> str:
        return {"base": "the base frame itself", "tf_static": "via /tf_static", "calibration": "via the calibration",
                "assumed": "mounted at the base (assumed)"}.get(how, how)

    # -- shared parts ------------------------------------------------------------------------------
    def base_frame(self, apply: bool, overrides: dict) -> str:
        base = self.cfg.robot.frames.base
        frames = self.s.frames()
        if not apply or not frames or base in frames or self.is_set("robot.frames.base"):
            return base
        children = [o.child_frame_id for o in self.s.odometry if o.child_frame_id in frames]
        if children:
            _put(overrides, "robot.frames.base", children[0])
            self.notes.append(f"the log's frames have no '{base}': the base frame is '{children[0]}', the child "
                              f"frame of its odometry")
            return children[0]
        return base

    def odometry(self, apply: bool, base: str, overrides: dict) -> str | None:
        configured = self.cfg.mapping.odom.scan2d.odom_topic or self.cfg.robot.topics.odom
        present = self.s.of_type(ODOM)
        if configured in present:
            return configured
        explicit = self.is_set("robot.topics.odom") or self.is_set("mapping.odom.scan2d.odom_topic")
        if present and apply and not explicit:
            by_child = [o.topic for o in self.s.odometry if o.child_frame_id == base]
            pick = by_child[0] if by_child else present[0]
            _put(overrides, "robot.topics.odom", pick)
            if self.cfg.mapping.odom.scan2d.odom_topic is not None:
                _put(overrides, "mapping.odom.scan2d.odom_topic", None)
            if len(present) > 1:
                self.notes.append(f"several odometry topics ({', '.join(present)}): {pick} is used")
            return pick
        if present:
            why = "set in the config" if explicit else "kept with the configured front end"
            self.notes.append(f"the configured odometry {configured} ({why}) is not in the log, which has "
                              f"{', '.join(present)}: no wheel odometry is used")
        else:
            self.notes.append(f"no wheel odometry (nav_msgs/Odometry) in the log ({configured} is absent): the front "
                              "end registers without a motion prior or wheel deskew")
        return None

    # -- per front end ----------------------------------------------------------------------------
    def _mounted(self, items: list, base: str, label: str) -> tuple[list[tuple[Any, str]], dict[str, str], list[str]]:
        """Pick the sensors whose frame reaches the base: (item, how) pairs, assumed mounts, notes."""
        notes: list[str] = []
        rated = [(x, self.mount(x.frame_id, base)) for x in items]
        good = [(x, how) for x, how in rated if how in ("base", "tf_static", "calibration")]
        for x, how in rated:
            if how == "tf" and good:
                notes.append(f"{x.topic} is not used: its frame '{x.frame_id}' reaches '{base}' only through /tf "
                             "(a moving mount)")
            elif how == "none" and good:
                notes.append(f"{x.topic} is not used: its frame '{x.frame_id}' reaches '{base}' neither through "
                             f"/tf_static nor the calibration of '{self.cfg.robot.id}'")
        if good:
            return good, {}, notes
        pick = max(items, key=lambda x: (x.valid_samples > 0, getattr(x, "beams", 0) or getattr(x, "points", 0),
                                         x.rate_hz or 0.0))
        how = dict((x.topic, h) for x, h in rated)[pick.topic]
        where = "only through /tf (a moving mount)" if how == "tf" else \
            f"neither through /tf_static nor the calibration of '{self.cfg.robot.id}'"
        notes.append(f"the frame '{pick.frame_id}' of {pick.topic} reaches '{base}' {where}: the {label} is used as "
                     f"if mounted at '{base}' (identity); add its mount to calibration/{self.cfg.robot.id}.yaml or "
                     "the log's /tf_static if it is not")
        others = [x.topic for x in items if x is not pick]
        if others:
            notes.append(f"{', '.join(others)} not used: only one unmounted {label} can share the base frame")
        return [(pick, "assumed")], {pick.frame_id: base}, notes

    def plan_scan2d(self, base: str) -> _Plan | None:
        if not self.s.lasers:
            return None
        chosen, assumed, notes = self._mounted(self.s.lasers, base, "scan")
        if len(chosen) > 1:  # a scan already in the base frame beside mounted lasers is their merge (AI Worker /scan)
            merged = [l for l, how in chosen if how == "base"]
            if merged and len(merged) < len(chosen):
                chosen = [(l, how) for l, how in chosen if how != "base"]
                notes.append(f"{', '.join(l.topic for l in merged)} in '{base}' is taken as the merge of the other "
                             "scans and not used")
        valid = [(l, how) for l, how in chosen if l.valid_samples]
        for l, _ in chosen:
            if not l.valid_samples:
                notes.append(f"the first {l.samples} scans on {l.topic} hold no finite return in "
                             f"[{l.range_min:g}, {l.range_max:g}] m (all inf/NaN)"
                             + ("; not used" if valid else ""))
        chosen = valid or chosen
        lasers = [l for l, _ in chosen]
        o: dict[str, Any] = {}
        _put(o, "mapping.odom.frontend", "scan2d")
        _put(o, "mapping.odom.scan2d.topics", [l.topic for l in lasers])
        rates = [l.rate_hz for l in lasers if l.rate_hz]
        if rates and not self.is_set("mapping.odom.scan2d.rate_hz"):
            _put(o, "mapping.odom.scan2d.rate_hz", round(min(100.0, min(rates)), 3))
        if not self.is_set("robot.lidars_2d"):
            specs = [self._lidar_spec(l) for l in lasers]
            if all(s is not None for s in specs):
                _put(o, "robot.lidars_2d", specs)
        self._ranges(lasers, base, o, notes)
        texts = [f"{l.topic} ({l.beams} beams, {l.fov_deg:.0f}°, {_hz(l.rate_hz)}, frame {l.frame_id} "
                 f"{self.via(how)})" for l, how in chosen]
        return _Plan("scan2d", [l.topic for l in lasers], ", ".join(texts), bool(valid), o, notes, assumed)

    def _lidar_spec(self, l: LaserInfo) -> dict[str, Any] | None:
        from pydantic import ValidationError

        from mapg_robot.config.robot import Lidar2DConfig

        spec = {"topic": l.topic, "frame_id": l.frame_id, "fov_deg": round(min(360.0, l.fov_deg), 3), "beams": l.beams,
                "range_min": max(0.0, l.range_min), "range_max": l.range_max}
        if l.rate_hz:
            spec["rate_hz"] = round(min(100.0, l.rate_hz), 3)
        try:
            Lidar2DConfig.model_validate(spec)
        except ValidationError:
            return None
        return spec

    def _ranges(self, lasers: list[LaserInfo], base: str, o: dict, notes: list[str]) -> None:
        """KISS-ICP max_range and the grid's max_range_m below the lasers' range_max (no-returns), capped
        by the configured values."""
        usable = [l for l in lasers if math.isfinite(l.range_max) and l.range_max > 0]
        if not usable:
            return
        kiss = self.cfg.mapping.odom.kiss
        offsets = []
        for l in usable:
            T = self.T_base(l.frame_id, base)
            offsets.append(float(np.hypot(T[0, 3], T[1, 3])) if T is not None else 0.0)
        gate = min(NO_RETURN_FRACTION * l.range_max - d for l, d in zip(usable, offsets))
        if not self.is_set("mapping.odom.kiss.max_range"):
            new = round(min(kiss.max_range, gate), 2)
            if new < kiss.max_range and new > kiss.min_range + 0.5:
                _put(o, "mapping.odom.kiss.max_range", new)
                notes.append(f"KISS-ICP max_range {new:g} m: below the lasers' range_max, beams there are "
                                  "no-returns")
        occ = self.cfg.mapping.maps.occupancy
        if not self.is_set("mapping.maps.occupancy.max_range_m"):
            new = round(min(occ.max_range_m, min(NO_RETURN_FRACTION * l.range_max for l in usable)), 2)
            if new < occ.max_range_m:
                _put(o, "mapping.maps.occupancy.max_range_m", new)

    def plan_lidar3d(self, base: str) -> _Plan | None:
        if not self.s.clouds:
            return None
        chosen, assumed, notes = self._mounted(self.s.clouds, base, "point cloud")
        valid = [(c, how) for c, how in chosen if c.valid_samples]
        cloud, how = max(valid or chosen, key=lambda x: (x[0].points, x[0].rate_hz or 0.0))
        if not cloud.valid_samples:
            notes.append(f"the first {cloud.samples} clouds on {cloud.topic} hold no finite point")
        others = [c.topic for c, _ in chosen if c is not cloud]
        if others:
            notes.append(f"{', '.join(others)} not used: the lidar3d front end reads one cloud ({cloud.topic} has "
                         "the most points)")
        o: dict[str, Any] = {}
        _put(o, "mapping.odom.frontend", "lidar3d")
        spec: dict[str, Any] = {"topic": cloud.topic, "frame_id": cloud.frame_id}
        if cloud.rate_hz:
            spec["rate_hz"] = round(min(50.0, cloud.rate_hz), 3)
        _put(o, "robot.lidar_3d", spec)
        if cloud.range_p99_m and not self.is_set("mapping.sensors.lidar3d.kiss.max_range"):
            cur = self.cfg.mapping.sensors.lidar3d.kiss
            new = float(min(cur.max_range, max(5.0, math.ceil(cloud.range_p99_m * 1.1))))
            if new < cur.max_range and new > cur.min_range:
                _put(o, "mapping.sensors.lidar3d.kiss.max_range", new)  # voxel None = max_range / 100
                notes.append(f"3D KISS-ICP max_range {new:g} m from the sampled returns (99th percentile "
                                  f"{cloud.range_p99_m:.1f} m)")
        if cloud.time_field is None:
            notes.append(f"{cloud.topic} has no per-point time field ({', '.join(cloud.fields)}): sweeps are not "
                         "deskewed")
        shape = f"{cloud.height}x{cloud.width}" if cloud.height > 1 else f"{cloud.points}"
        text = (f"{cloud.topic} ({shape} points, {_hz(cloud.rate_hz)}, time field {cloud.time_field or 'none'}, "
                f"frame {cloud.frame_id} {self.via(how)})")
        return _Plan("lidar3d", [cloud.topic], text, bool(cloud.valid_samples), o, notes, assumed)

    def camera(self, base: str) -> tuple[ImageInfo, CameraInfoInfo, ImageInfo | None, str] | None:
        """(depth, camera info, colour or None, mount) of the best mounted depth camera, else None."""
        best = None
        for d in [i for i in self.s.images if i.is_depth]:
            infos = sorted(self.s.camera_infos, key=lambda c: (c.frame_id != d.frame_id, -_common(c.topic, d.topic)))
            if not infos:
                continue
            colours = sorted([i for i in self.s.images if i.encoding in COLOUR_ENCODINGS],
                             key=lambda c: (c.frame_id != d.frame_id, -_common(c.topic, d.topic)))
            colour = colours[0] if colours and (colours[0].frame_id == d.frame_id or _common(colours[0].topic, d.topic)) \
                else None
            how = self.mount(d.frame_id, base)
            key = (how in ("base", "tf_static", "calibration"), d.valid_samples > 0, d.width * d.height)
            if best is None or key > best[0]:
                best = (key, (d, infos[0], colour, how))
        return best[1] if best is not None else None

    def plan_rgbd(self, base: str) -> _Plan | None:
        cam = self.camera(base)
        if cam is None:
            return None
        d, info, colour, how = cam
        notes: list[str] = []
        if how not in ("base", "tf_static", "calibration"):  # an optical frame (z forward) is never the base's
            self.unmounted = (f"the depth camera {d.topic} has no mount: its frame '{d.frame_id}' reaches '{base}' "
                              f"neither through /tf_static nor the calibration of '{self.cfg.robot.id}' (add it to "
                              f"calibration/{self.cfg.robot.id}.yaml)")
            return None
        if not d.valid_samples:
            notes.append(f"the first {d.samples} depth images on {d.topic} hold no valid depth")
        o: dict[str, Any] = {}
        _put(o, "mapping.odom.frontend", "rgbd")
        o.setdefault("robot", {})["camera"] = self._camera_spec(d, info, colour)
        if colour is None:
            if not self.is_set("mapping.sensors.rgbd.use_color"):
                _put(o, "mapping.sensors.rgbd.use_color", False)
            if not self.is_set("mapping.sensors.rgbd.method"):
                _put(o, "mapping.sensors.rgbd.method", "kiss")
            notes.append(f"no colour image beside {d.topic}: depth-only RGB-D odometry (KISS-ICP)")
        topics = [d.topic, info.topic] + ([colour.topic] if colour is not None else [])
        text = (f"{d.topic} + {info.topic} ({d.width}x{d.height} {d.encoding}, {_hz(d.rate_hz)}, "
                f"{'colour ' + colour.topic if colour is not None else 'no colour'}, frame {d.frame_id} {self.via(how)})")
        return _Plan("rgbd", topics, text, bool(d.valid_samples), o, notes, {})

    def _camera_spec(self, d: ImageInfo, info: CameraInfoInfo, colour: ImageInfo | None) -> dict[str, Any]:
        spec: dict[str, Any] = {"depth_topic": d.topic, "info_topic": info.topic, "frame_id": d.frame_id,
                                "depth_encoding": d.encoding}
        if colour is not None:
            spec["rgb_topic"] = colour.topic
        return spec

    def side_camera(self, kind: str, base: str, o: dict) -> None:
        """For the lidar front ends: the configured camera (object colours, depth obstacle layer) if its
        topics are in the log; else a mounted depth camera of the log, else none."""
        cam = self.cfg.robot.camera
        if cam is None or self.is_set("robot.camera"):
            return
        if any(t in self.s.topics for t in (cam.rgb_topic, cam.depth_topic, cam.info_topic)):
            return
        found = self.camera(base)
        if found is not None and found[3] in ("base", "tf_static", "calibration") and found[2] is not None:
            o.setdefault("robot", {})["camera"] = self._camera_spec(found[0], found[1], found[2])
            self.notes.append(f"camera {found[0].topic} + {found[2].topic} gives objects their colours"
                              + (" and the grid its depth obstacles" if kind == "scan2d" else ""))
        else:
            _put(o, "robot.camera", None)

    # -- the decision -----------------------------------------------------------------------------
    def run(self) -> SensorChoice:
        cfg, s = self.cfg, self.s
        kind = cfg.mapping.odom.frontend
        wanted = configured_inputs(cfg)
        missing = [t for t, ty in wanted if s.topics.get(t) != ty]
        if wanted and not missing:
            base = cfg.robot.frames.base
            odom = self.odometry(False, base, {})
            topics = [t for t, _ in wanted]
            for l in s.lasers:
                if l.topic in topics and not l.valid_samples:
                    self.notes.append(f"the first {l.samples} scans on {l.topic} hold no finite return (all inf/NaN)")
            text = f"wheel odometry {odom}" if odom else "no wheel odometry"
            summary = f"auto: configured {kind} on {', '.join(topics)} (all in the log), {text}"
            return SensorChoice(True, kind, topics, odom, cfg, {}, summary, self.notes, sensors=s)
        key = _topic_key(cfg, kind)
        if self.is_set(key):
            what = "input" if len(missing) == 1 else "inputs"
            verb = "is" if len(missing) == 1 else "are"
            raise MapgError(f"the configured {kind} {what} {', '.join(missing)} ({key}, set in the config) {verb} not "
                            f"in the log, which has {s.describe_topics()}; remove {key} from the config to let mapg "
                            "choose the sensors")
        overrides: dict[str, Any] = {}
        base = self.base_frame(True, overrides)
        allowed = [kind] if self.is_set("mapping.odom.frontend") else ["scan2d", "lidar3d", "rgbd"]
        plans = []
        for k in allowed:
            if k != kind and self.is_set(_topic_key(cfg, k)):
                continue  # the user's settings of another front end stand; it is not chosen behind them
            plan = {"scan2d": self.plan_scan2d, "lidar3d": self.plan_lidar3d, "rgbd": self.plan_rgbd}[k](base)
            if plan is not None:
                plans.append(plan)
        if not plans:
            if allowed == [kind] and any(ty in RANGE_TYPES for ty in s.topics.values()):
                need = {"scan2d": "LaserScan", "lidar3d": "PointCloud2", "rgbd": "depth Image with a CameraInfo"}[kind]
                raise MapgError(f"topics: {s.describe_topics()}: no {need} for the {kind} front end asked for "
                                "(drop mapping.odom.frontend / --frontend to let mapg choose)")
            if self.unmounted is not None:
                raise MapgError(f"topics: {s.describe_topics()}: {self.unmounted}")
            raise MapgError(f"topics: {s.describe_topics()}: no range sensor")
        plan = next((p for p in plans if p.valid), plans[0])
        self.notes = plan.notes + self.notes
        overrides = _deep_merge(overrides, plan.overrides)
        if self.is_set("mapping.odom.frontend"):
            overrides.get("mapping", {}).get("odom", {}).pop("frontend", None)
        odom = self.odometry(True, base, overrides)
        if plan.kind != "rgbd":
            self.side_camera(plan.kind, base, overrides)
        config = _merged(cfg, overrides)
        text = f"wheel odometry {odom}" if odom else "no wheel odometry"
        absent = ", ".join(missing)
        verb = "is" if len(missing) == 1 else "are"
        summary = f"auto: {plan.kind} on {plan.text}, {text}; configured {absent} {verb} not in the log"
        return SensorChoice(False, plan.kind, plan.topics, odom, config, overrides, summary, self.notes,
                            assumed_mounts=plan.assumed, sensors=s)


def _common(a: str, b: str) -> int:
    """Length of the common namespace prefix of two topic names (in path segments)."""
    n = 0
    for x, y in zip(a.strip("/").split("/")[:-1], b.strip("/").split("/")[:-1]):
        if x != y:
            break
        n += 1
    return n


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    from mapg_robot.config.app import _deep_merge as merge

    return merge(base, over)


def _merged(cfg: Any, overrides: dict[str, Any]) -> Any:
    """A new config: the caller's resolved values with `overrides` merged in, validated again."""
    from pydantic import ValidationError

    if not overrides:
        return cfg.model_copy(deep=True)
    try:
        return type(cfg).model_validate(_deep_merge(cfg.model_dump(), overrides))
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        raise ConfigError(f"the sensors chosen from the log give an invalid config: '{where}' {err['msg']}") from None


def choose_sensors(sensors: LogSensors, cfg: Any, *, explicit: set[str] | None = None,
                   calibration: Any = None) -> SensorChoice:
    """Pick the front end and its topics for `sensors` (see the module docstring); pure.

    `explicit`: the dotted config paths the user set (default: `explicit_paths(cfg)`; a CLI adds
    its own options, e.g. 'mapping.odom.frontend' for --frontend). `calibration`: the robot's
    (mounts of frames the log's /tf_static lacks). MapgError when nothing can be mapped."""
    explicit = explicit_paths(cfg) if explicit is None else set(explicit)
    return _Chooser(sensors, cfg, explicit, calibration).run()


# ------------------------------------------------------------------------------------ the live bus
class _Advertised:
    """Publishers announced on the bus (rmw_zenoh liveliness tokens, kind MP): topic -> type."""

    def __init__(self, bus):
        from mapg_robot.bus.keys import ADMIN_SPACE

        self._lock = threading.Lock()
        self._by_key: dict[str, tuple[str, str]] = {}
        self._zid = bus.zid
        expr = f"{ADMIN_SPACE}/{bus.config.domain_id}/**"
        self._sub = bus._declare(lambda s: s.liveliness().declare_subscriber(expr, self._on_sample, history=True),
                                 f"liveliness subscriber on '{expr}'")

    def _on_sample(self, sample) -> None:
        import zenoh

        from mapg_robot.bus.keys import EntityKind, parse_liveliness_key

        key = str(sample.key_expr)
        try:
            info = parse_liveliness_key(key)
        except MapgError:
            return
        if info.kind is not EntityKind.PUBLISHER or info.topic is None or info.zid == self._zid:
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._by_key[key] = (info.topic, info.msgtype or "")
            else:
                self._by_key.pop(key, None)

    def topics(self) -> dict[str, str]:
        with self._lock:
            out: dict[str, str] = {}
            for topic, msgtype in self._by_key.values():
                out.setdefault(topic, msgtype)
            return out

    def close(self) -> None:
        try:
            self._sub.undeclare()
        except Exception as exc:  # the session may be closing
            log.debug("liveliness subscriber not undeclared: %s", exc)


def inspect_bus(bus, cfg: Any = None, wait_s: float = 3.0, settle_s: float = 0.5, max_samples: int = 5) -> LogSensors:
    """The sensors on the bus: the advertised publishers, then the first `max_samples` samples of each
    candidate topic. Waits at most `wait_s` for publishers (less once the configured front end's
    topics are all advertised, or `settle_s` after a range sensor appeared) and at most `wait_s`
    more for samples. /tf_static heard here is kept (`tf_static`): this bus has no transient-local
    cache, so the node itself may never hear it again."""
    from mapg_robot.msgs.typestore import deserialize, msg_class

    start = time.monotonic()
    adv = _Advertised(bus)
    try:
        need = configured_inputs(cfg) if cfg is not None else []
        first_sensor = None
        while time.monotonic() - start < wait_s:
            tops = adv.topics()
            if need and all(tops.get(t) == ty for t, ty in need):
                break
            if any(ty in RANGE_TYPES for ty in tops.values()):
                first_sensor = first_sensor or time.monotonic()
                if time.monotonic() - first_sensor >= settle_s:
                    break
            time.sleep(0.02)
        topics = adv.topics()
    finally:
        adv.close()
    collector = _Collector(topics, None, scale=max_samples / 20.0)
    if not collector.limit or (need and all(topics.get(t) == ty for t, ty in need)):
        return collector.build("bus", None)
    lock = threading.Lock()
    raw: dict[str, list[bytes]] = {t: [] for t in collector.limit}

    def on_cdr(topic: str):
        def cb(cdr: bytes, _info) -> None:
            with lock:
                if len(raw[topic]) < collector.limit[topic]:
                    raw[topic].append(bytes(cdr))
        return cb

    subs = []
    try:
        for topic in collector.limit:
            try:
                msg_class(topics[topic])
            except MapgError:
                continue  # a type this stack cannot decode
            subs.append(bus.subscribe_cdr(topic, topics[topic], on_cdr(topic)))
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline:
            with lock:
                full = all(len(raw[t]) >= n for t, n in collector.limit.items() if not _is_static_tf(t))
            if full:
                break
            time.sleep(0.02)
    finally:
        for sub in subs:
            sub.close()
    with lock:
        got = {t: list(v) for t, v in raw.items()}
    for topic, samples in got.items():
        for cdr in samples:
            try:
                msg = deserialize(cdr, topics[topic])
            except Exception:  # rosbags raises several types for bad CDR
                collector.seen[topic] += 1
                collector.bad += 1
                continue
            collector.add(topic, msg)
    return collector.build("bus", None)


def configure_live(cfg: Any, bus, calibration: Any = None, wait_s: float = 3.0):
    """What the live mapping node calls once at start-up: (cfg, Mapper or None, SensorChoice or None).

    The Mapper is new only when the choice changed the config (or added mounts); None = keep the
    node's own. Never raises: with nothing usable on the bus the configured stack is kept and the
    reason logged (sensors may still come up). The one summary line is logged (WARNING when the
    config changed, INFO when kept)."""
    from mapg_robot.calibration import load_calibration
    from mapg_robot.mapping.pipeline import Mapper

    try:
        sensors = inspect_bus(bus, cfg, wait_s)
    except MapgError as exc:
        log.warning("auto: could not list the bus's topics (%s); the configured sensors are kept", exc)
        return cfg, None, None
    if not sensors.topics:
        log.warning("auto: nothing is advertised on the bus within %.1f s; the configured %s inputs %s are kept",
                    wait_s, cfg.mapping.odom.frontend, ", ".join(t for t, _ in configured_inputs(cfg)))
        return cfg, None, None
    try:
        calib = calibration if calibration is not None else load_calibration(cfg.robot.id)
        choice = choose_sensors(sensors, cfg, calibration=calib)
        if sensors.tf_static:
            choice.heard_mounts = dict(sensors.tf_static)
        if choice.kept and not choice.heard_mounts:
            log.info("%s", choice.summary)
            return cfg, None, choice
        mapper = Mapper(choice.config, choice.calibration(calib))
    except MapgError as exc:
        log.warning("auto: %s; the configured sensors are kept", exc)
        return cfg, None, None
    (log.info if choice.kept else log.warning)("%s", choice.summary)
    for note in choice.notes:
        log.info("auto: %s", note)
    return choice.config, mapper, choice
