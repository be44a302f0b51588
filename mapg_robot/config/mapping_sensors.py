"""Per-sensor odometry front-end settings (3D lidar, RGB-D): pydantic models, defaults in code.

Code defaults are sensor-agnostic (for the 3D lidar they are KISS-ICP's own defaults, so an
unknown robot starts from what KISS-ICP ships); the measured indoor presets live in
`configs/mapping_lidar3d.yaml` and `configs/mapping_rgbd.yaml`. Each sensor section carries
its own `kiss:` block (`KissIcpConfig`, shared with the 2D front end's model), because a
16-beam lidar, a depth camera and planar scans want different KISS-ICP settings. A preset
file holds `mapping: odom: {frontend, lidar3d: ..., rgbd: ...}`, the keys the application
config uses; `load_sensor_preset` reads the lidar3d / rgbd sections of one on its own.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from mapg_robot.config.mapping_odom import KissIcpConfig
from mapg_robot.errors import ConfigError

TimeUnit = Literal["auto", "s", "ms", "us", "ns"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Lidar3DOdometryConfig(_Strict):
    """3D lidar front end: PointCloud2 -> base_link points -> KISS-ICP (deskewed)."""

    time_field: str = Field("auto", description="Per-point time field; 'auto' = time / t / timestamp / time_stamp / offset_time")
    time_unit: TimeUnit = Field("auto", description="'auto': integer fields are ns (Ouster t), floats s (Velodyne time)")
    time_reference: Literal["auto", "relative", "absolute"] = Field(
        "auto", description="'absolute' stamps are re-based on the header; 'auto' decides from magnitude")
    use_wheel_prior: bool = Field(True, description="Wheel odometry sets KISS-ICP's motion prior (last_delta)")
    planar: bool = Field(False, description="Project each pose onto SE(2) (ground robot on a flat floor)")
    correction_gain: float = Field(
        1.0, ge=0, le=1, description="Share of the registration's correction to the wheel prediction that is kept "
        "(1 = registration, 0 = wheel odometry); a complementary filter when the wheels are locally better")
    max_prior_deviation_m: float | None = Field(None, gt=0, description="Registration further than this from the wheel prediction -> the prediction (ok=False)")
    max_prior_deviation_deg: float | None = Field(None, gt=0, description="Same gate for rotation (deg)")
    crop_z_base: tuple[float, float] | None = Field(
        None, description="Keep only points with base_link z in [lo, hi] (m): drops floor and ceiling rings, which "
        "bias point-to-point ICP on sparse lidars; use with planar (z, roll, pitch are then unobserved)")
    min_points: int = Field(100, ge=1, description="Fewer valid points: the step falls back on the motion prior (ok=False)")
    degeneracy_threshold: float = Field(
        0.0, ge=0, le=0.5, description="Planar point-to-plane eigenvalue ratio below which a step is degenerate; 0 = off")
    sigma_xyz_yaw: tuple[float, float, float, float] = (0.01, 0.01, 0.01, 0.003)
    sigma_fallback_xyz_yaw: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 0.02)
    # KISS-ICP's own defaults (64-beam outdoor lidars) with deskew on; min/max_range are also the
    # range gate applied in the SENSOR frame before points reach KISS-ICP in base_link.
    kiss: KissIcpConfig = KissIcpConfig(voxel_size=None, max_range=100.0, min_range=0.0, deskew=True,
                                        max_points_per_voxel=20, initial_threshold=2.0, min_motion_th=0.1,
                                        max_num_threads=0)


class Open3DRgbdSettings(_Strict):
    """open3d.pipelines.odometry.compute_rgbd_odometry (hybrid colour + depth term)."""

    image_scale: int = Field(1, ge=1, le=8, description="Downsample images by this factor first (speed)")
    depth_diff_max: float = Field(0.07, gt=0, description="Max depth difference of a correspondence (m)")
    iterations_per_level: tuple[int, ...] = Field((20, 10, 5), min_length=1, max_length=6,
                                                  description="Iterations per pyramid level, coarsest level first (Open3D order)")
    min_information: float = Field(
        0.02, ge=0, le=1, description="Reject if the weak/strong ratio of the planar translation information is below")
    keyframe_m: float = Field(0.15, gt=0, description="Register against the last keyframe; a new one after this motion (m)")
    keyframe_deg: float = Field(8.0, gt=0, description="... or this rotation (deg)")


class RgbdOdometryConfig(_Strict):
    """RGB-D front end: depth + CameraInfo (+ colour) -> base_link points -> KISS-ICP or Open3D."""

    method: Literal["kiss", "open3d"] = "kiss"
    depth_min: float = Field(0.2, ge=0, description="Depth gate along the optical axis (m)")
    depth_max: float = Field(6.0, gt=0, description="Stereo depth noise grows with z^2; far pixels hurt")
    stride: int | None = Field(None, ge=1, le=32, description="Use every stride-th pixel in u and v; None = from target_points")
    target_points: int = Field(15000, ge=100, description="Auto stride aims at about this many sampled pixels")
    use_wheel_prior: bool = True
    correction_gain: float = Field(
        1.0, ge=0, le=1, description="Share of the registration's correction to the wheel prediction that is kept "
        "(1 = registration, 0 = wheel odometry); a complementary filter when the wheels are locally better")
    max_prior_deviation_m: float | None = Field(0.15, gt=0, description="Registration further than this from the wheel prediction -> the prediction (ok=False)")
    max_prior_deviation_deg: float | None = Field(8.0, gt=0, description="Same gate for rotation (deg)")
    planar: bool = Field(True, description="Project each pose onto SE(2) (the head camera rides a planar base)")
    min_points: int = Field(200, ge=1)
    degeneracy_threshold: float = Field(
        0.02, ge=0, le=0.5, description="Planar translation eigenvalue ratio of the point-to-plane Hessian "
        "(0 = one wall only, 0.5 = well spread normals) below which ICP is not trusted along the weak axis")
    normal_radius: float = Field(0.15, gt=0, description="Normal estimation radius for the degeneracy check (m)")
    sigma_xyz_yaw: tuple[float, float, float, float] = (0.02, 0.02, 0.02, 0.01)
    sigma_fallback_xyz_yaw: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 0.03)
    # KISS-ICP on the depth points (method 'kiss'); max_range is a base-frame norm, keep it >= depth_max.
    kiss: KissIcpConfig = KissIcpConfig(voxel_size=0.05, max_range=8.0, min_range=0.0, deskew=False,
                                        max_points_per_voxel=20, initial_threshold=0.5, min_motion_th=0.02,
                                        max_num_threads=0)
    open3d: Open3DRgbdSettings = Open3DRgbdSettings()

    @model_validator(mode="after")
    def _ranges(self) -> "RgbdOdometryConfig":
        if self.depth_min >= self.depth_max:
            raise ValueError(f"depth_min {self.depth_min} must be below depth_max {self.depth_max}")
        return self


class SensorPresets(_Strict):
    """The `mapping.odom` keys of this module (the rest of `mapping.odom` belongs to other front ends)."""

    lidar3d: Lidar3DOdometryConfig = Lidar3DOdometryConfig()
    rgbd: RgbdOdometryConfig = RgbdOdometryConfig()


def _explain(exc: ValidationError, path: Path) -> str:
    err = exc.errors()[0]
    key = ".".join(["mapping", "odom", *(str(p) for p in err["loc"])])
    msg = "is not a known setting" if err["type"] == "extra_forbidden" else err["msg"].replace("Input should", "should")
    if err["type"] != "extra_forbidden" and "input" in err and not isinstance(err["input"], (dict, list)):
        msg = f"{msg} (got {err['input']!r})"
    return f"invalid config: '{key}' {msg[0].lower()}{msg[1:]} in {path}"


def load_sensor_preset(path: str | Path) -> SensorPresets:
    """Read `mapping.odom.lidar3d` / `mapping.odom.rgbd` from a preset YAML; ConfigError naming the key otherwise."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"preset file {p} does not exist")
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError:
        raise ConfigError(f"preset file {p} is not valid YAML") from None
    mapping = data.get("mapping", {}) if isinstance(data, dict) else None
    section = mapping.get("odom", {}) if isinstance(mapping, dict) else None
    if not isinstance(section, dict):
        raise ConfigError(f"preset file {p} must hold a 'mapping: odom:' mapping with lidar3d and/or rgbd")
    mine = {k: v for k, v in section.items() if k in SensorPresets.model_fields}
    try:
        return SensorPresets.model_validate(mine)
    except ValidationError as exc:
        raise ConfigError(_explain(exc, p)) from None
