"""Robot facts: base kinematics and limits, topics, frames, sensor models (no SDK imports)."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AxisLimits(_Strict):
    """Velocity, acceleration and jerk limits of one axis (SI units)."""

    velocity: float = Field(gt=0, le=20.0, description="m/s or rad/s (a mobile base, not a car)")
    acceleration: float = Field(gt=0, le=50.0, description="m/s^2 or rad/s^2")
    jerk: float = Field(gt=0, le=1000.0, description="m/s^3 or rad/s^3")


class BaseConfig(_Strict):
    kind: Literal["swerve", "diff"] = "swerve"
    footprint_radius: float = Field(0.44, gt=0, le=5.0, description="Nav2 circular footprint radius (m)")
    linear: AxisLimits = AxisLimits(velocity=1.5, acceleration=0.5, jerk=1.0)
    angular: AxisLimits = AxisLimits(velocity=1.7, acceleration=1.5, jerk=3.0)
    cmd_vel_topic: str = "/cmd_vel"
    cmd_vel_type: Literal["Twist", "TwistStamped"] = Field(
        "Twist", description="What the base takes on cmd_vel_topic: geometry_msgs/Twist, or TwistStamped (Nav2's "
        "default on Jazzy, enable_stamped_cmd_vel); our receivers accept both")
    cmd_vel_frame_id: str = Field("base_link", min_length=1, description="header.frame_id of a TwistStamped command")
    cmd_timeout_s: float = Field(0.5, ge=0.05, le=5.0, description="The base stops when no Twist arrives for this long")

    @model_validator(mode="before")
    @classmethod
    def _partial_limits(cls, data: object) -> object:
        """`linear: {velocity: 0.5}` overrides the velocity and keeps the default acceleration and jerk."""
        if isinstance(data, dict):
            for axis in ("linear", "angular"):
                if isinstance(data.get(axis), dict):
                    data = {**data, axis: {**cls.model_fields[axis].default.model_dump(), **data[axis]}}
        return data


class Lidar2DConfig(_Strict):
    """A planar scanner; its mounting pose comes from calibration (`frame_id`)."""

    topic: str
    frame_id: str
    fov_deg: float = Field(270.0, gt=0, le=360)
    beams: int = Field(540, ge=8, le=10000)
    rate_hz: float = Field(10.0, gt=0, le=100)
    range_min: float = Field(0.05, ge=0)
    range_max: float = Field(20.0, gt=0)
    range_noise_std: float = Field(0.01, ge=0)


class Lidar3DConfig(_Strict):
    topic: str = "/points"
    frame_id: str = "lidar_3d_link"
    rings: int = Field(16, ge=1, le=256)
    vertical_fov_deg: tuple[float, float] = (-15.0, 15.0)
    columns: int = Field(1024, ge=16, le=8192)
    rate_hz: float = Field(10.0, gt=0, le=50)
    range_min: float = Field(0.3, ge=0)
    range_max: float = Field(50.0, gt=0)
    range_noise_std: float = Field(0.02, ge=0)


class CameraConfig(_Strict):
    """A head RGB-D camera (rectified, pinhole, depth registered to colour)."""

    rgb_topic: str = "/zed/zed_node/rgb/image_rect_color"
    depth_topic: str = "/zed/zed_node/depth/depth_registered"
    info_topic: str = "/zed/zed_node/rgb/camera_info"
    frame_id: str = "zed_left_camera_optical_frame"
    width: int = Field(640, ge=16, le=640)
    height: int = Field(360, ge=16, le=360)
    hfov_deg: float = Field(102.0, gt=10, lt=170)
    rate_hz: float = Field(15.0, gt=0, le=60)
    depth_encoding: Literal["16UC1", "32FC1"] = "32FC1"
    depth_min: float = Field(0.1, ge=0)
    depth_max: float = Field(15.0, gt=0)

    @property
    def fx(self) -> float:
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2)


class TopicsConfig(_Strict):
    odom: str = "/odom"
    tf: str = "/tf"
    tf_static: str = "/tf_static"
    clock: str = "/clock"
    detections: str = "/detections"
    scan: str = "/scan"
    scan_cloud: str = "/scan_cloud"


class FramesConfig(_Strict):
    map: str = "map"
    odom: str = "odom"
    base: str = "base_link"


class RobotConfig(_Strict):
    id: str = Field("ai_worker", pattern=r"^[A-Za-z0-9_\-]+$", description="Robot id; calibration/<id>.yaml holds its extrinsics")
    namespace: str = Field("/", description="This robot's ROS namespace (/robot1: keys 30/robot1/scan_left/...; "
                           "MAPG_ROBOT__NAMESPACE): every topic and mapg/** key of its processes, the names in "
                           "the config included, lives under it (bus/namespace.py); '/' = a single robot")
    base: BaseConfig = BaseConfig()
    topics: TopicsConfig = TopicsConfig()
    frames: FramesConfig = FramesConfig()
    lidars_2d: list[Lidar2DConfig] = Field(
        default_factory=lambda: [
            Lidar2DConfig(topic="/scan_left", frame_id="lidar_l_link"),
            Lidar2DConfig(topic="/scan_right", frame_id="lidar_r_link"),
        ]
    )
    lidar_3d: Lidar3DConfig | None = None
    camera: CameraConfig | None = CameraConfig()

    @field_validator("namespace")
    @classmethod
    def _namespace(cls, v: str) -> str:
        from mapg_robot.config.bus import check_namespace

        return check_namespace(v)

    @model_validator(mode="after")
    def _unique_topics(self) -> "RobotConfig":
        topics = [l.topic for l in self.lidars_2d]
        if len(set(topics)) != len(topics):
            raise ValueError("two 2D lidars publish on the same topic")
        return self
