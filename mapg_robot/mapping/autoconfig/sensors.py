"""What a log (or the bus) holds: the ROS types of the candidate topics, one dataclass per sensor
kind (LaserInfo, CloudInfo, ImageInfo, CameraInfoInfo, OdomInfo) and LogSensors, which gathers
them with every topic, the counts and the TF links heard."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

LASER, CLOUD = "sensor_msgs/msg/LaserScan", "sensor_msgs/msg/PointCloud2"
IMAGE, INFO = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"
ODOM, TF = "nav_msgs/msg/Odometry", "tf2_msgs/msg/TFMessage"
RANGE_TYPES = (LASER, CLOUD, IMAGE)
DEPTH_ENCODINGS = ("16UC1", "32FC1")  # robot.camera.depth_encoding
COLOUR_ENCODINGS = ("rgb8", "bgr8")
MAX_LISTED_TOPICS = 12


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
