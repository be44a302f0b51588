"""Odometry front-end settings: the shared KISS-ICP block and the 2D-scan front end.

Defaults are the indoor values measured on the simulated apartment (AI Worker, two 270°
2D lidars, 10 Hz) — see `configs/mapping_scan2d.yaml` for the preset and Intel notes.
KISS-ICP's own defaults (voxel = max_range / 100, max_range 100 m, initial_threshold 2 m)
are tuned for outdoor 64-beam lidars and are too coarse for planar indoor scans.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class KissIcpConfig(_Strict):
    """The KISS-ICP knobs we expose (mapped 1:1 onto `kiss_icp.config.KISSConfig`)."""

    voxel_size: float | None = Field(
        0.15, gt=0.005, le=10.0, description="Local-map voxel (m), scans sampled at 0.5x and 1.5x; None = max_range / 100 (KISS-ICP's rule)")
    max_range: float = Field(20.0, gt=0, le=500.0, description="Points farther than this from the base are dropped (m)")
    min_range: float = Field(0.3, ge=0, description="Points closer than this are dropped (m): the robot's own body")
    deskew: bool = Field(False, description="KISS-ICP's constant-velocity deskew (needs per-point timestamps)")
    max_points_per_voxel: int = Field(10, ge=1, le=1000)
    initial_threshold: float = Field(0.5, gt=0, le=10.0, description="Initial correspondence threshold (m) until KISS-ICP has learned one")
    min_motion_th: float = Field(0.01, ge=0, le=5.0, description="Model deviations below this (m) do not update the adaptive threshold")
    max_num_iterations: int = Field(500, ge=1, le=10000)
    convergence_criterion: float = Field(1e-4, gt=0)
    max_num_threads: int = Field(
        1, ge=0, le=64, description="0 = all cores; 1 is fastest for small 2D clouds. TBB-global: the first KissICP of a process wins")

    @model_validator(mode="after")
    def _ranges(self) -> "KissIcpConfig":
        if self.min_range >= self.max_range:
            raise ValueError("min_range must be smaller than max_range")
        return self

    def resolved_voxel_size(self) -> float:
        return self.voxel_size if self.voxel_size is not None else self.max_range / 100.0


class Scan2DConfig(_Strict):
    """2D planar scans -> base_link cloud -> SE(2) odometry.

    `topics` empty = the robot's `lidars_2d` topics (the AI Worker's /scan_left + /scan_right);
    a single entry (e.g. ["/scan"] for the Intel log) disables pairing.
    """

    topics: list[str] = Field(default_factory=list, description="LaserScan topics to merge; empty = robot.lidars_2d")
    odom_topic: str | None = Field(None, description="Wheel odometry (nav_msgs/Odometry); None = robot.topics.odom")
    tf_static_topic: str | None = Field(None, description="None = robot.topics.tf_static")
    rate_hz: float = Field(10.0, gt=0, le=100, description="Nominal scan rate, for pairing and the no-time_increment case")
    pair_tolerance_s: float | None = Field(None, gt=0, le=1.0, description="Max stamp gap of a left/right pair; None = half a period")
    time_increment_s: float | None = Field(
        None, ge=0, le=0.01, description="Seconds between beams; None = the message's time_increment (override a driver that lies)")
    deskew: Literal["wheel", "kiss", "none"] = Field(
        "wheel", description="wheel: per-beam poses from interpolated /odom; kiss: KISS-ICP's constant-velocity deskew"
    )
    use_motion_prior: bool = Field(True, description="Feed the wheel-odometry delta to KISS-ICP as last_delta before each frame")
    slab_half_height: float = Field(0.0, ge=0, le=1.0, description="Lift points to z +- h copies (0 = off) for ICP conditioning")
    min_points: int = Field(40, ge=3, description="Fewer valid points than this -> the step falls back on wheel odometry")
    points_voxel: float = Field(0.05, ge=0, le=1.0, description="Voxel of the deskewed cloud kept per step for keyframes (m); 0 = all")
    odom_wait_s: float = Field(0.3, ge=0, le=5.0, description="Wait this long (log time) for /odom to cover a sweep before extrapolating")
    # Honest 1-sigma of one step's relative motion when registration is healthy (measured on the sim,
    # see configs/mapping_scan2d.yaml), inflated when ICP disagrees with the wheel prior.
    sigma_xy: float = Field(0.004, gt=0, description="Per-step translation sigma of a healthy registration (m)")
    sigma_yaw: float = Field(0.002, gt=0, description="Per-step yaw sigma of a healthy registration (rad)")
    max_prior_deviation_m: float = Field(0.25, gt=0, description="ICP further than this from the wheel prior -> fall back on the prior")
    max_prior_deviation_rad: float = Field(0.15, gt=0, description="Same gate for yaw (rad)")
    prior_search: bool = Field(
        True, description="When the calibrated wheels' turn over a step is less sure than max_prior_deviation_rad "
                          "(3 sigma; a gap in the scans), correct the prior by a correlative match against the local map first")
    wheel_sigma_per_m: float = Field(0.02, gt=0, description="Wheel translation sigma per metre travelled (fallback steps)")
    wheel_sigma_yaw_per_rad: float = Field(0.02, gt=0, description="Wheel yaw sigma per radian turned (fallback steps)")
    wheel_calibration: bool = Field(
        True, description="Estimate the wheel odometry's systematic errors (yaw rate bias, turn scale, yaw per metre, "
                          "distance scale) against healthy registrations and correct /odom with them "
                          "(mapping/wheel_calibration.py); off = raw /odom (the estimate is still reported)")
    wheel_calibration_window_s: float = Field(120.0, gt=0, description="Forgetting time constant of that estimate (s of log time)")

    def pair_tolerance(self) -> float:
        return self.pair_tolerance_s if self.pair_tolerance_s is not None else 0.5 / self.rate_hz + 1e-3


class MappingOdomConfig(_Strict):
    """`mapping.odom`: which front end and its settings."""

    frontend: Literal["scan2d", "lidar3d", "rgbd"] = "scan2d"
    kiss: KissIcpConfig = KissIcpConfig()
    scan2d: Scan2DConfig = Scan2DConfig()
