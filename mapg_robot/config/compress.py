"""`compress`: the robot -> edge link's bandwidth budget (issue 17 item 2; README "Deployment").

On the robot, `mapg node compress` subscribes to the raw camera topics and publishes them as image_transport
does: `<topic>/compressed` (sensor_msgs/CompressedImage, JPEG or PNG) for colour and
`<topic>/compressedDepth` (PNG behind compressed_depth_image_transport's 12-byte header) for depth, every
`decimate[topic]`-th frame. Other topics named in `decimate` are relayed as they are on `<topic>_throttle`
(topic_tools' name), one message in N. Scans and odometry are never decimated: they cross at full rate.

On the edge, `mapg node republish` turns them back into sensor_msgs/Image (and the throttled topics into
their own type) on `<edge_prefix><topic>`: the edge's mapping node reads those (configs/deploy/edge.yaml sets
`robot.camera.rgb_topic` / `depth_topic` to them), so no raw image is asked for across the link.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


def _topic(t: str) -> str:
    if not t.startswith("/") or t.endswith("/") or "//" in t or any(c in t for c in " *#?"):
        raise ValueError(f"'{t}' is not an absolute ROS topic name (e.g. /zed/zed_node/rgb/image_rect_color)")
    return t


class CompressConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    colour_topics: list[str] = Field(
        default_factory=lambda: ["/zed/zed_node/rgb/image_rect_color"],
        description="Raw colour sensor_msgs/Image topics (rgb8, bgr8, mono8) sent as <topic>/compressed")
    depth_topics: list[str] = Field(
        default_factory=lambda: ["/zed/zed_node/depth/depth_registered"],
        description="Raw depth sensor_msgs/Image topics (16UC1, mono16, 32FC1) sent as <topic>/compressedDepth")
    colour_format: Literal["jpeg", "png"] = Field("jpeg", description="image_transport compressed `format`")
    jpeg_quality: int = Field(90, ge=1, le=100, description="JPEG quality (image_transport's default 95)")
    jpeg_chroma: Literal["444", "420"] = Field(
        "444", description="JPEG chroma sampling: 444 keeps colour at full resolution (+20 % bytes); image_transport's "
        "420 halves it, and the colours of small objects suffer (bench bandwidth: objects' colour agreement with "
        "the ground truth 0.72 at 420 q80, 0.92 at 444 q90, 0.98 raw)")
    colour_png_level: int = Field(3, ge=0, le=9, description="PNG level of colour with colour_format png "
                                  "(image_transport's default 3)")
    depth_format: Literal["compressedDepth", "png"] = Field(
        "compressedDepth", description="compressedDepth (compressed_depth_image_transport: 16UC1 lossless, 32FC1 "
        "inverse-depth quantised) or png (the compressed transport's PNG on <topic>/compressed: 16UC1 lossless, "
        "32FC1 as 16UC1 millimetres)")
    depth_png_level: int = Field(3, ge=0, le=9, description="PNG level of depth (ROS's default 9 is 10x slower "
                                 "for 11 % fewer bytes here: 16 ms vs 1.7 ms per 160x90 frame)")
    depth_max_m: float | None = Field(None, gt=0, description="Depths beyond this are sent as 'no return' "
                                      "(compressed_depth depth_max; null: robot.camera.depth_max)")
    depth_quantization: float = Field(100.0, gt=0, le=1000, description="compressed_depth depth_quantization z0: "
                                      "32FC1 error < d^2 / (z0 (z0 + 1)), 1 cm at 10 m")
    decimate: dict[str, int] = Field(default_factory=dict, description="topic -> send one message in N (N >= 1): "
                                     "a camera topic above, or any other topic (relayed on <topic>_throttle); "
                                     "never scans or odometry")
    throttle_suffix: str = Field("_throttle", pattern=r"^[A-Za-z0-9_]+$",
                                 description="Name suffix of the relayed (decimated) non-image topics")
    edge_prefix: str = Field("/edge", description="The edge's republished raw topics: <edge_prefix><topic>. "
                             "Not empty across a link: a raw name asked for on the edge pulls the raw stream from "
                             "the robot, and the robot's own subscribers (the collision monitor's depth) would "
                             "get the edge's copies back")
    queue_max_messages: int = Field(8, ge=1, le=1000, description="Frames waiting for the codec worker (oldest "
                                    "dropped first, counted)")
    status_topic: str = "/mapg/compress/status"
    republish_status_topic: str = "/mapg/republish/status"
    status_hz: float = Field(1.0, gt=0, le=50)

    @field_validator("colour_topics", "depth_topics")
    @classmethod
    def _topics(cls, v: list[str]) -> list[str]:
        return [_topic(t) for t in v]

    @field_validator("decimate")
    @classmethod
    def _decimate(cls, v: dict[str, int]) -> dict[str, int]:
        for t, n in v.items():
            _topic(t)
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ValueError(f"decimate['{t}'] must be a whole number >= 1 (1 in N messages), got {n!r}")
        return v

    @field_validator("edge_prefix")
    @classmethod
    def _prefix(cls, v: str) -> str:
        if v:
            _topic(v)
        return v

    @model_validator(mode="after")
    def _distinct(self) -> "CompressConfig":
        both = set(self.colour_topics) & set(self.depth_topics)
        if both:
            raise ValueError(f"compress: {', '.join(sorted(both))} is listed as colour and as depth")
        return self


def check_full_rate(cfg) -> None:  # noqa: ANN001 - AppConfig (imports this module)
    """Scans and odometry cross the link at full rate: `compress.decimate` must not name them."""
    r = cfg.robot
    full = {l.topic for l in r.lidars_2d} | {r.topics.odom, r.topics.scan, r.topics.scan_cloud, r.topics.tf,
                                             r.topics.tf_static, *cfg.mapping.odom.scan2d.topics}
    if r.lidar_3d is not None:
        full.add(r.lidar_3d.topic)
    named = sorted(set(cfg.compress.decimate) & full)
    if named:
        raise ValueError(f"compress.decimate names {', '.join(named)}: scans, odometry and TF cross the link at "
                         "full rate (decimate cameras and the rest)")
