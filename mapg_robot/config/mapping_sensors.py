"""Per-sensor odometry front-end settings (3D lidar, RGB-D): pydantic models, defaults in code.

Code defaults are sensor-agnostic (for the 3D lidar they are KISS-ICP's own defaults, so an
unknown robot starts from what KISS-ICP ships); the measured indoor presets live in
`configs/mapping_lidar3d.yaml` and `configs/mapping_rgbd.yaml`. Each sensor section carries
its own `kiss:` block (`KissIcpConfig`, the model of the 2D front end's `mapping.odom.kiss`),
because a 16-beam lidar, a depth camera and planar scans want different KISS-ICP settings.
In the application config they live at `mapping.sensors.lidar3d` / `mapping.sensors.rgbd`;
a preset also sets `mapping.odom.frontend`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from mapg_robot.config.mapping_odom import KissIcpConfig

TimeUnit = Literal["auto", "s", "ms", "us", "ns"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")

    @model_validator(mode="after")
    def _slab(self):
        crop = getattr(self, "crop_z_base", None)
        if crop is not None and not crop[0] < crop[1]:
            raise ValueError(f"crop_z_base must be [lo, hi] with lo < hi, got {list(crop)}")
        return self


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
    sigma_xyz_yaw: tuple[float, float, float, float] = (0.01, 0.01, 0.01, 0.003)
    sigma_fallback_xyz_yaw: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 0.02)
    # KISS-ICP's own defaults (64-beam outdoor lidars) with deskew on; min/max_range are also the
    # range gate applied in the SENSOR frame before points reach KISS-ICP in base_link.
    kiss: KissIcpConfig = KissIcpConfig(voxel_size=None, max_range=100.0, min_range=0.0, deskew=True,
                                        max_points_per_voxel=20, initial_threshold=2.0, min_motion_th=0.1,
                                        max_num_threads=0)


class Open3DRgbdSettings(_Strict):
    """open3d.pipelines.odometry.compute_rgbd_odometry (hybrid colour + depth term)."""

    image_scale: int | None = Field(None, ge=1, le=8, description="Decimate images by this factor first (speed); "
                                    "None = to about 320 px wide")
    depth_diff_max: float = Field(0.07, gt=0, description="Max depth difference of a correspondence (m)")
    iterations_per_level: tuple[int, ...] = Field((30, 20, 10), min_length=1, max_length=6,
                                                  description="Iterations per pyramid level, coarsest level first (Open3D order)")
    keyframe_m: float = Field(0.15, gt=0, description="Register against the last keyframe; a new one after this motion (m)")
    keyframe_deg: float = Field(8.0, gt=0, description="... or this rotation (deg)")


class RgbdOdometryConfig(_Strict):
    """RGB-D front end: depth + CameraInfo (+ colour) -> base_link points -> KISS-ICP or Open3D."""

    method: Literal["kiss", "open3d"] = Field(
        "open3d", description="open3d: best on full-rate cameras (ATE 3.8-5.6 cm vs 6.8-22 cm for kiss on the "
        "simulated apartment); kiss: best on low-rate, low-resolution depth (the default log: 6.6 vs 11.2 cm)")
    min_interval_s: float = Field(0.19, ge=0, le=10, description="Skip frames closer than this to the last one used "
                                  "(0 = every frame): ~5 Hz beats 15 Hz for both methods (fewer, larger motions "
                                  "above the depth noise) at a third of the cost")
    use_color: bool = Field(True, description="Pair each depth image with its colour image (needed by 'open3d'; "
                            "false for depth-only cameras)")
    depth_min: float = Field(0.2, ge=0, description="Depth gate along the optical axis (m)")
    depth_max: float = Field(6.0, gt=0, description="Stereo depth noise grows with z^2; far pixels hurt")
    stride: int | None = Field(None, ge=1, le=32, description="Use every stride-th pixel in u and v; None = from target_points")
    target_points: int = Field(4000, ge=100, description="Auto stride aims at about this many sampled pixels")
    use_wheel_prior: bool = True
    correction_gain: float = Field(
        1.0, ge=0, le=1, description="Share of the registration's correction to the wheel prediction that is kept "
        "(1 = registration, 0 = wheel odometry); a complementary filter when the wheels are locally better")
    max_prior_deviation_m: float | None = Field(0.15, gt=0, description="Registration further than this from the wheel prediction -> the prediction (ok=False)")
    max_prior_deviation_deg: float | None = Field(8.0, gt=0, description="Same gate for rotation (deg)")
    planar: bool = Field(True, description="Project each pose onto SE(2) (the head camera rides a planar base)")
    crop_z_base: tuple[float, float] | None = Field(
        None, description="Keep only points with base_link z in [lo, hi] (m): the floor, most of a downward-looking "
        "camera's pixels, fixes no planar motion but makes point-to-point ICP stick to the previous pose")
    min_points: int = Field(200, ge=1)
    degeneracy_threshold: float = Field(
        0.02, ge=0, le=0.5, description="Planar translation eigenvalue ratio of the point-to-plane Hessian "
        "(0 = one wall only, 0.5 = well spread normals) below which ICP is not trusted along the weak axis")
    normal_radius: float = Field(0.15, gt=0, description="Normal estimation radius for the degeneracy check (m)")
    sigma_xyz_yaw: tuple[float, float, float, float] = (0.02, 0.02, 0.02, 0.01)
    sigma_fallback_xyz_yaw: tuple[float, float, float, float] = (0.05, 0.05, 0.05, 0.03)
    # KISS-ICP on the depth points (method 'kiss'); max_range is a base-frame norm, keep it >= depth_max.
    # min_motion_th above any frame-to-frame model deviation keeps the correspondence threshold at
    # initial_threshold (0.1 m): KISS-ICP's adaptive one grows to metres, and with a narrow FOV the
    # newly seen image border then drags every registration back toward the previous pose.
    kiss: KissIcpConfig = KissIcpConfig(voxel_size=0.05, max_range=8.0, min_range=0.0, deskew=False,
                                        max_points_per_voxel=3, initial_threshold=0.1, min_motion_th=5.0,
                                        max_num_iterations=30, convergence_criterion=1e-3, max_num_threads=0)
    open3d: Open3DRgbdSettings = Open3DRgbdSettings()

    @model_validator(mode="after")
    def _ranges(self) -> "RgbdOdometryConfig":
        if self.depth_min >= self.depth_max:
            raise ValueError(f"depth_min {self.depth_min} must be below depth_max {self.depth_max}")
        return self


class SensorPresets(_Strict):
    """`mapping.sensors`: the 3D-lidar and RGB-D front ends' settings (`mapping.odom.frontend` picks one)."""

    lidar3d: Lidar3DOdometryConfig = Lidar3DOdometryConfig()
    rgbd: RgbdOdometryConfig = RgbdOdometryConfig()
