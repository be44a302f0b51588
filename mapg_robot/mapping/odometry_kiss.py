"""A thin wrapper around KISS-ICP's Python API (`kiss_icp.kiss_icp.KissICP`, kiss-icp 1.3).

Shared by every front end (2D scans, 3D lidar, RGB-D). The whole API:

    odo = KissOdometry(KissIcpConfig(...), planar=False, T_odom_base_init=np.eye(4))
    T_odom_base = odo.register(points_base, timestamps=None, motion_prior=T_prev_curr)
    odo.deskewed_points      # (N, 3) the frame after KISS-ICP's deskew + range filter, base frame
    odo.registered_points    # (M, 3) the downsampled points ICP aligned (base frame)
    odo.prior_deviation      # 4x4 inv(prediction) @ estimate of the last frame
    odo.pose                 # 4x4 current T_odom_base
    odo.local_map_points()   # (K, 3) KISS-ICP's voxel map, odom frame
    odo.reset(T_odom_base)   # start over (empty local map) at a pose
    odo.advance(motion_prior)        # no usable frame: dead-reckon on the prior (map unchanged)
    odo.override_pose(T_odom_base)   # replace the last estimate (a rejected registration); note
                                     # that KISS-ICP has already merged that frame into its map

Config: `KissIcpConfig` (mapg_robot/config/mapping_odom.py) holds KISS-ICP's knobs under
KISS-ICP's own names plus the range gate and deskew flag, so another settings model with the
same names converts with `KissIcpConfig(**settings.model_dump(), max_range=..., min_range=...,
deskew=...)`. KISS-ICP's TBB thread limit is process-wide: the first instance's
`max_num_threads` applies to all.

Conventions:
- `points_base` (N, 3) in the body frame (base_link) at the frame's reference time; the
  caller applies the static extrinsics. Finite values only (drop NaN/inf first).
- `timestamps` (N,) per-point times in any unit, or None. KISS-ICP 1.3 normalises them
  itself by their min/max ((t - min) / (max - min)) and deskews every point to the time of
  the LATEST point, assuming the motion over [min, max] equals `last_delta`. So the pose
  returned is the pose at the latest point's time, and timestamps are only correct when
  the sweep spans one frame period. They are ignored unless `KissIcpConfig.deskew` is set.
  Front ends that deskew themselves (e.g. from wheel odometry) pass None.
- `motion_prior` T_prev_curr (4x4): the body's motion since the previous registered frame
  (e.g. from wheel odometry). It is injected the way KISS-ICP's maintainers intend: it is
  written to `KissICP.last_delta` before `register_frame`, so it drives both the initial
  guess (last_pose @ last_delta) and the deskew. None keeps KISS-ICP's constant-velocity
  model.
- `planar=True` projects every estimate to SE(2) (z = initial z, roll = pitch = 0) and writes
  the projection back into KISS-ICP's state, so out-of-plane drift cannot accumulate.
"""

from __future__ import annotations

import numpy as np
from kiss_icp.config import KISSConfig
from kiss_icp.kiss_icp import KissICP

from mapg_robot.config.mapping_odom import KissIcpConfig
from mapg_robot.errors import MapgError


def kiss_config(cfg: KissIcpConfig) -> KISSConfig:
    """Our pydantic settings -> KISS-ICP's own config object (init kwargs, not its env/yaml loader)."""
    return KISSConfig(
        out_dir="results",
        data={"max_range": cfg.max_range, "min_range": cfg.min_range, "deskew": cfg.deskew},
        mapping={"voxel_size": cfg.resolved_voxel_size(), "max_points_per_voxel": cfg.max_points_per_voxel},
        registration={
            "max_num_iterations": cfg.max_num_iterations,
            "convergence_criterion": cfg.convergence_criterion,
            "max_num_threads": cfg.max_num_threads,
        },
        adaptive_threshold={"initial_threshold": cfg.initial_threshold, "min_motion_th": cfg.min_motion_th},
    )


def project_se2(T: np.ndarray, z: float = 0.0) -> np.ndarray:
    """The planar part of a 4x4 pose: yaw about +z, x, y kept, z set to `z`, roll = pitch = 0."""
    yaw = float(np.arctan2(T[1, 0], T[0, 0]))
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[0, 3], out[1, 3], out[2, 3] = T[0, 3], T[1, 3], z
    return out


class KissOdometry:
    """KISS-ICP frame-to-local-map odometry with an optional external motion prior."""

    def __init__(self, config: KissIcpConfig, planar: bool = False, T_odom_base_init: np.ndarray | None = None):
        self.config = config
        self.planar = planar
        self._kiss_config = kiss_config(config)
        self.reset(np.eye(4) if T_odom_base_init is None else T_odom_base_init)

    def reset(self, T_odom_base: np.ndarray) -> None:
        """Forget the local map and start at `T_odom_base`."""
        T0 = np.asarray(T_odom_base, dtype=float)
        if T0.shape != (4, 4) or not np.all(np.isfinite(T0)):
            raise MapgError(f"the initial pose must be a finite 4x4 matrix, got shape {T0.shape}")
        self._z0 = float(T0[2, 3])
        self._kiss = KissICP(self._kiss_config)
        self._kiss.last_pose = project_se2(T0, self._z0) if self.planar else T0.copy()
        self._kiss.last_delta = np.eye(4)
        self._T_before_last = self._kiss.last_pose.copy()
        self.frames = 0
        self.deskewed_points = np.zeros((0, 3))
        self.registered_points = np.zeros((0, 3))
        self.prior_deviation = np.eye(4)

    @property
    def pose(self) -> np.ndarray:
        """T_odom_base after the last registered frame."""
        return self._kiss.last_pose.copy()

    def local_map_points(self) -> np.ndarray:
        return self._kiss.local_map.point_cloud()

    def register(
        self,
        points_base: np.ndarray,
        timestamps: np.ndarray | None = None,
        motion_prior: np.ndarray | None = None,
    ) -> np.ndarray:
        """Register one frame; returns T_odom_base at the frame's reference time (see module doc)."""
        pts = np.ascontiguousarray(points_base, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise MapgError(f"points must have shape (N, 3), got {pts.shape}")
        if timestamps is None or not self.config.deskew:
            ts = np.zeros(0)
        else:
            ts = np.ascontiguousarray(timestamps, dtype=np.float64).reshape(-1)
            if ts.size != len(pts):
                raise MapgError(f"{len(pts)} points but {ts.size} timestamps")
            if ts.size and np.ptp(ts) <= 0:
                ts = np.zeros(0)  # KISS-ICP would divide by zero: no spread, no deskew
        if motion_prior is not None:
            prior = np.asarray(motion_prior, dtype=float)
            if prior.shape != (4, 4) or not np.all(np.isfinite(prior)):
                raise MapgError("the motion prior must be a finite 4x4 matrix")
            self._kiss.last_delta = project_se2(prior) if self.planar else prior.copy()
        T_prev = self._kiss.last_pose.copy()
        self._T_before_last = T_prev
        prediction = T_prev @ self._kiss.last_delta
        frame, source = self._kiss.register_frame(pts, ts)
        T_new = self._kiss.last_pose
        if self.planar:
            T_new = project_se2(T_new, self._z0)
            self._kiss.last_pose = T_new
            self._kiss.last_delta = np.linalg.inv(T_prev) @ T_new
        self.prior_deviation = np.linalg.inv(prediction) @ T_new
        self.deskewed_points = np.asarray(frame)
        self.registered_points = np.asarray(source)
        self.frames += 1
        return T_new.copy()

    def advance(self, motion_prior: np.ndarray) -> np.ndarray:
        """Move the pose by `motion_prior` without a frame (dropout); returns the new T_odom_base."""
        prior = project_se2(motion_prior) if self.planar else np.asarray(motion_prior, dtype=float).copy()
        self._T_before_last = self._kiss.last_pose.copy()
        self._kiss.last_pose = self._T_before_last @ prior
        self._kiss.last_delta = prior
        self.prior_deviation = np.eye(4)
        return self._kiss.last_pose.copy()

    def override_pose(self, T_odom_base: np.ndarray) -> None:
        """Replace the last estimate (after `register`), keeping KISS-ICP's local map."""
        T = project_se2(T_odom_base, self._z0) if self.planar else np.asarray(T_odom_base, dtype=float).copy()
        self._kiss.last_pose = T
        self._kiss.last_delta = np.linalg.inv(self._T_before_last) @ T
