"""Data passed between mapping stages (no I/O). Poses are 4x4 homogeneous T_parent_child."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

SensorKind = Literal["scan2d", "lidar3d", "rgbd"]


@dataclass
class SensorFrame:
    """One sensor sweep turned into points in base_link.

    `points_base` (N, 3) are in base_link at `stamp_ns` after applying the static
    extrinsics, but NOT deskewed; `time_s` (N,) is each point's capture time relative
    to `stamp_ns` (None when the sensor is global-shutter). `colors` (N, 3) in 0..1 for
    RGB-D. `image_rgb`/`depth_m`/`K`/`T_base_camera` are kept for RGB-D front ends
    that work on images (Open3D RGB-D odometry).
    """

    stamp_ns: int
    kind: SensorKind
    points_base: np.ndarray
    time_s: np.ndarray | None = None
    colors: np.ndarray | None = None
    image_rgb: np.ndarray | None = None
    depth_m: np.ndarray | None = None
    K: np.ndarray | None = None
    T_base_camera: np.ndarray | None = None
    scan_stamps_ns: tuple[int, ...] = ()  # header stamps of the scans merged into it (2D front end)


@dataclass
class OdometryStep:
    """A front end's estimate after registering one SensorFrame.

    `T_odom_base`: the front end's pose estimate (its own odom frame, starting at identity
    or at the first wheel pose). `T_odom_base_wheel`: wheel odometry at the same stamp as
    /odom has it (None if unavailable). `points_base` (M, 3): deskewed, downsampled points used for
    keyframes and loop closure. `sigma_xyz_yaw` (4,): the 1-sigma uncertainty of this
    step's relative motion (m, m, m, rad) for the pose-graph factor. `ok`: False when the
    front end judged registration unreliable (e.g. too few points) and fell back on the
    motion prior.
    """

    stamp_ns: int
    T_odom_base: np.ndarray
    points_base: np.ndarray
    T_odom_base_wheel: np.ndarray | None = None
    sigma_xyz_yaw: np.ndarray = field(default_factory=lambda: np.array([0.02, 0.02, 0.02, 0.01]))
    ok: bool = True
    scan_stamps_ns: tuple[int, ...] = ()  # the SensorFrame's scan header stamps (full-rate trajectory)
    # the wheel odometry with its systematic errors taken out (scan2d's wheel_calibration.py), for the
    # graph's wheel factors; None = T_odom_base_wheel. T_odom_base_wheel stays the /odom (and /tf) pose:
    # map -> odom is published against it.
    T_odom_base_wheel_cal: np.ndarray | None = None
    # 1-sigma (rad) of the calibrated wheels' turn since the previous step as the calibration's own covariance
    # has it (WheelCalibration.yaw_sigma: degrees over a recording gap with the robot standing); 0 = not known.
    # The graph's wheel factor is never surer than this (pose_graph.py).
    wheel_cal_yaw_sigma: float = 0.0


@dataclass
class LoopClosure:
    """A verified (or rejected) constraint T_i_j between keyframes i and j."""

    i: int
    j: int
    T_i_j: np.ndarray
    fitness: float
    rmse: float
    accepted: bool
    reason: str = ""
    cov: np.ndarray | None = None  # (3, 3) of T_i_j from the registration fit (fit_information.py)
