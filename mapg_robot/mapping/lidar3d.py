"""3D lidar odometry front end: PointCloud2 -> SensorFrame (base_link) -> KISS-ICP -> OdometryStep.

Wiring: `front = Lidar3DFrontEnd(cfg.mapping.sensors.lidar3d, wheel)` with `wheel` a
`PoseBuffer` fed from /odom; per PointCloud2, `step = front.process(front.frame_from_msg(msg,
static_tf))`. `frame_from_msg` (or `pointcloud2_to_frame`) gives a `SensorFrame` in base_link:
non-finite points dropped, range-gated in the sensor frame, optionally a base-frame height
slab, per-point time in seconds relative to the header stamp; a missing extrinsic raises
CalibrationError naming the frame. Wheel odometry between frames is KISS-ICP's motion prior
(`last_delta`), which drives both the initial guess and the deskew.

Time: KISS-ICP 1.3 normalises the per-point stamps of a frame to [0, 1] itself
((t - t_min) / (t_max - t_min)) and deskews every point to the pose at the LAST point
(normalised time 1) using the frame-to-frame motion. So an OdometryStep is stamped at
`stamp + max(time_s)` (the end of the sweep), and the wheel prior is taken between
those end-of-sweep stamps. Ouster (`t`, uint32 ns), Velodyne (`time`, float32 s
relative), Hesai/Robosense (`timestamp`, float64 absolute s) and Livox (`timestamp`,
float64 absolute ns, or `offset_time`, uint32 ns) are recognised by `time_field: auto`;
anything else is named by configuration (`time_field`, `time_unit`, `time_reference`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapg_robot.config.mapping_odom import KissIcpConfig
from mapg_robot.config.mapping_sensors import Lidar3DOdometryConfig
from mapg_robot.errors import MapgError
from mapg_robot.mapping.odometry_kiss import KissOdometry
from mapg_robot.mapping.tf_buffer import PoseBuffer, StaticTf
from mapg_robot.mapping.types import OdometryStep, SensorFrame
from mapg_robot.msgs.geometry import ns_from_stamp
from mapg_robot.msgs.sensors import pointcloud2_to_numpy

_AUTO_TIME_FIELDS = ("time", "t", "timestamp", "time_stamp", "offset_time")
_UNIT_S = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_INTEGER_DATATYPES = {1, 2, 3, 4, 5, 6}


@dataclass
class FrontEndStats:
    """Counts a front end keeps for the mapping summary (nothing is dropped silently)."""

    frames: int = 0
    registered: int = 0
    fallback: int = 0  # steps taken from the motion prior (ok=False)
    degenerate: int = 0
    empty_frames: int = 0
    points_nonfinite: int = 0
    points_out_of_range: int = 0
    points_cropped: int = 0  # outside the base-frame height slab (floor / ceiling), when configured
    no_wheel_prior: int = 0
    out_of_order: int = 0  # frames whose stamp is not after the previous one (skipped)
    skipped: int = 0  # frames dropped by a rate limit (min_interval_s)
    seconds: float = 0.0  # processing time spent in process()

    def ms_per_frame(self) -> float:
        return 1e3 * self.seconds / max(self.frames, 1)


def point_times_s(values: np.ndarray, integer: bool, stamp_ns: int, unit: str = "auto",
                  reference: str = "auto") -> np.ndarray:
    """Per-point capture times (N,) in seconds relative to the header stamp.

    `unit='auto'`: integer fields are nanoseconds (Ouster `t`), float fields seconds
    (Velodyne `time`) unless their magnitude says absolute nanoseconds (Livox float64
    `timestamp`). `reference='auto'`: values above 1e6 s are absolute and re-based on the
    stamp (done in integer ns where possible, so float64 keeps sub-microsecond precision).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return v
    med = float(np.median(np.abs(v)))
    if unit == "auto":
        unit = "ns" if integer or med > 1e15 else "s"
    scale = _UNIT_S[unit]
    absolute = reference == "absolute" or (reference == "auto" and med * scale > 1e6)
    if not absolute:
        return v * scale
    if unit == "ns":
        return (v - float(stamp_ns)) * 1e-9
    return v * scale - stamp_ns * 1e-9


def kiss_timestamps(time_s: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(normalised times in [0, 1], reference time s) as KISS-ICP uses them; None if all equal.

    The reference time is max(time_s): KISS-ICP's deskewed frame and the registered pose
    are at the last point's capture time.
    """
    if time_s is None or time_s.size == 0:
        return None
    t0, t1 = float(time_s.min()), float(time_s.max())
    if not t1 > t0:
        return None
    return (time_s - t0) / (t1 - t0), t1


def _time_field(msg: Any, wanted: str) -> tuple[str | None, bool]:
    fields = {f.name: f.datatype for f in msg.fields}
    names = _AUTO_TIME_FIELDS if wanted == "auto" else (wanted,)
    for name in names:
        if name in fields:
            return name, fields[name] in _INTEGER_DATATYPES
    if wanted != "auto":
        raise MapgError(f"PointCloud2 in frame '{msg.header.frame_id}' has no per-point time field '{wanted}'")
    return None, False


def pointcloud2_to_frame(msg: Any, T_base_lidar: np.ndarray, cfg: Lidar3DOdometryConfig | None = None,
                         stats: FrontEndStats | None = None) -> SensorFrame:
    """A PointCloud2 as a SensorFrame in base_link (points NOT deskewed; time_s relative to the stamp).

    Drops non-finite points, gates range in the sensor frame (kiss.min_range .. kiss.max_range)
    and, with `crop_z_base`, keeps only a height slab of base_link (floor and ceiling out).
    """
    cfg = cfg or Lidar3DOdometryConfig()
    stamp_ns = ns_from_stamp(msg.header.stamp)
    fields = pointcloud2_to_numpy(msg)  # drops points with a non-finite coordinate
    xyz_lidar = fields["xyz"]
    n_total = int(msg.width) * int(msg.height)
    n_nonfinite = n_total - len(xyz_lidar)
    name, integer = _time_field(msg, cfg.time_field)
    time_s = None
    keep = np.ones(len(xyz_lidar), dtype=bool)
    if name is not None:
        time_s = point_times_s(fields[name], integer, stamp_ns, cfg.time_unit, cfg.time_reference)
        finite_t = np.isfinite(time_s)
        n_nonfinite += int((~finite_t).sum())
        keep &= finite_t
    r = np.linalg.norm(xyz_lidar, axis=1)
    in_range = (r >= cfg.kiss.min_range) & (r <= cfg.kiss.max_range)
    n_out = int((keep & ~in_range).sum())
    keep &= in_range
    points_base = xyz_lidar[keep] @ T_base_lidar[:3, :3].T + T_base_lidar[:3, 3]
    n_crop = 0
    if cfg.crop_z_base is not None:
        z = points_base[:, 2]
        in_slab = (z >= cfg.crop_z_base[0]) & (z <= cfg.crop_z_base[1])
        n_crop = int((~in_slab).sum())
        points_base = points_base[in_slab]
        keep[np.flatnonzero(keep)[~in_slab]] = False
    if stats is not None:
        stats.points_nonfinite += n_nonfinite
        stats.points_out_of_range += n_out
        stats.points_cropped += n_crop
    return SensorFrame(stamp_ns=stamp_ns, kind="lidar3d", points_base=points_base,
                       time_s=None if time_s is None else time_s[keep])


def fuse_with_prior(T_pred: np.ndarray, T_reg: np.ndarray, gain_t: np.ndarray, gain_rot: float) -> np.ndarray:
    """Keep part of a registration's correction to the prediction: T_pred @ (gain * (T_pred^-1 T_reg)).

    `gain_t` (3, 3) scales the translation of the correction in the predicted base frame (1 = the
    registration, 0 = the prediction, a projector drops a weak axis); `gain_rot` its rotation vector.
    """
    from scipy.spatial.transform import Rotation

    C = np.linalg.inv(T_pred) @ T_reg
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(gain_rot * Rotation.from_matrix(C[:3, :3]).as_rotvec()).as_matrix()
    out[:3, 3] = gain_t @ C[:3, 3]
    return T_pred @ out


def deviation(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(translation m, rotation deg) of T_a^-1 T_b."""
    D = np.linalg.inv(T_a) @ T_b
    return float(np.linalg.norm(D[:3, 3])), float(np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1))))


def front_end_settings(cfg) -> dict:
    """KissFrontEnd keyword arguments from a sensor section (Lidar3DOdometryConfig, RgbdOdometryConfig)."""
    return dict(use_wheel_prior=cfg.use_wheel_prior, planar=cfg.planar, min_points=cfg.min_points,
                sigma_ok=cfg.sigma_xyz_yaw, sigma_fallback=cfg.sigma_fallback_xyz_yaw,
                correction_gain=cfg.correction_gain,
                max_deviation=(cfg.max_prior_deviation_m, cfg.max_prior_deviation_deg))


class KissFrontEnd:
    """Shared front-end logic on the KISS-ICP wrapper: wheel prior, start pose, fallback, stats.

    Subclasses provide `_timestamps(frame)` and may override `_judge(...)` (RGB-D degeneracy).
    The first frame starts KISS-ICP at the wheel pose of that stamp (identity without wheel
    odometry), so every front end shares /odom's frame and its steps compare directly.
    """

    def __init__(self, kiss: KissIcpConfig, use_wheel_prior: bool, planar: bool, min_points: int,
                 sigma_ok: tuple[float, ...], sigma_fallback: tuple[float, ...], wheel: PoseBuffer | None = None,
                 correction_gain: float = 1.0, max_deviation: tuple[float | None, float | None] = (None, None)):
        self.odo = KissOdometry(kiss, planar=planar)
        self.correction_gain = correction_gain
        self.max_deviation = max_deviation
        self.wheel = wheel
        self.use_wheel_prior = use_wheel_prior
        self.min_points = min_points
        self.sigma_ok = np.asarray(sigma_ok, dtype=float)
        self.sigma_fallback = np.asarray(sigma_fallback, dtype=float)
        self.voxel_size = kiss.resolved_voxel_size()
        self.stats = FrontEndStats()
        self._started = False
        self._W_prev: np.ndarray | None = None
        self._T_prev = np.eye(4)
        self._delta = np.eye(4)  # last step's motion (constant-velocity fallback)
        self._last_stamp_ns: int | None = None

    def _timestamps(self, frame: SensorFrame) -> tuple[np.ndarray | None, int, int]:
        """(per-point times for KISS-ICP or None, stamp of the registered pose, sweep span ns)."""
        return None, frame.stamp_ns, 0

    def process(self, frame: SensorFrame) -> OdometryStep | None:
        """One frame in, one step out; None for an out-of-order or duplicated frame (counted)."""
        t_start = time.perf_counter()
        try:
            return self._process(frame)
        finally:
            self.stats.seconds += time.perf_counter() - t_start

    def _prior(self, W: np.ndarray | None) -> np.ndarray | None:
        """Wheel motion since the previous frame (for the first frame: since its sweep started)."""
        prior = None
        if self.use_wheel_prior and W is not None and self._W_prev is not None:
            prior = np.linalg.inv(self._W_prev) @ W
        elif self.use_wheel_prior and self._W_prev is not None:
            self.stats.no_wheel_prior += 1
        if W is not None:
            self._W_prev = W
        return prior

    def _process(self, frame: SensorFrame) -> OdometryStep | None:
        ts, stamp_ns, span_ns = self._timestamps(frame)
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            self.stats.out_of_order += 1
            return None
        self._last_stamp_ns = stamp_ns
        self.stats.frames += 1
        W = self.wheel.at(stamp_ns) if self.wheel is not None and len(self.wheel) else None
        if not self._started:
            # Start at the wheel pose; with a sweep span, at the sweep's START, so that the first
            # registration (deskewed by the wheel motion over the sweep) lands on the wheel pose.
            W0 = self.wheel.at(stamp_ns - span_ns) if W is not None and span_ns > 0 and self.use_wheel_prior else None
            self._W_prev = W0
            self.odo.reset(W0 if W0 is not None else (W if W is not None else np.eye(4)))
            self._T_prev = self.odo.pose
            self._started = True
        prior = self._prior(W)
        pts = frame.points_base
        if len(pts) < self.min_points:
            self.stats.empty_frames += 1
            T, ok, step_pts = self.odo.advance(prior if prior is not None else self._delta), False, np.zeros((0, 3))
        else:
            T_reg = self.odo.register(pts, ts, prior)
            T_pred = self._T_prev @ (prior if prior is not None else self._delta)
            gain_t, gain_rot, ok = self._judge(frame, T_pred, T_reg, prior is not None)
            T = T_reg
            if gain_rot < 1.0 or not np.allclose(gain_t, np.eye(3)):
                self.odo.override_pose(fuse_with_prior(T_pred, T_reg, gain_t, gain_rot))
                T = self.odo.pose
            step_pts = self._downsample(self.odo.deskewed_points)
        self.stats.registered += int(ok)
        self.stats.fallback += int(not ok)
        self._delta = np.linalg.inv(self._T_prev) @ T
        self._T_prev = T
        return OdometryStep(stamp_ns=stamp_ns, T_odom_base=T, points_base=step_pts, T_odom_base_wheel=W,
                            sigma_xyz_yaw=(self.sigma_ok if ok else self.sigma_fallback).copy(), ok=ok)

    def _judge(self, frame: SensorFrame, T_pred: np.ndarray, T_reg: np.ndarray,
               wheel_prior: bool) -> tuple[np.ndarray, float, bool]:
        """(translation gain (3, 3), rotation gain, ok) for the registration's correction to the prediction.

        The configured gain (1 without wheel odometry: the prediction is then constant velocity),
        or 0 (the prediction) when the registration departs from it by more than the deviation
        gates; the RGB-D front end also drops weak axes.
        """
        max_m, max_deg = self.max_deviation
        dev_m, dev_deg = deviation(T_pred, T_reg)
        if (max_m is not None and dev_m > max_m) or (max_deg is not None and dev_deg > max_deg):
            return np.zeros((3, 3)), 0.0, False
        gain = self.correction_gain if wheel_prior else 1.0
        return gain * np.eye(3), gain, True

    def _downsample(self, points: np.ndarray) -> np.ndarray:
        from kiss_icp.voxelization import voxel_down_sample

        if len(points) == 0:
            return np.zeros((0, 3))
        return np.asarray(voxel_down_sample(np.ascontiguousarray(points, dtype=np.float64), 0.5 * self.voxel_size))


class Lidar3DFrontEnd(KissFrontEnd):
    """KISS-ICP on deskewed 3D lidar sweeps in base_link, wheel odometry as the motion prior."""

    def __init__(self, cfg: Lidar3DOdometryConfig | None = None, wheel: PoseBuffer | None = None):
        self.cfg = cfg = cfg or Lidar3DOdometryConfig()
        super().__init__(cfg.kiss, wheel=wheel, **front_end_settings(cfg))

    def frame_from_msg(self, msg: Any, tf: StaticTf | np.ndarray) -> SensorFrame:
        """PointCloud2 -> SensorFrame with this front end's gates, counting what was dropped.

        `tf`: the StaticTf that knows base_link -> msg.header.frame_id (CalibrationError naming
        the frame otherwise), or T_base_lidar itself.
        """
        T_base_lidar = tf.T_base(msg.header.frame_id) if isinstance(tf, StaticTf) else np.asarray(tf, dtype=float)
        return pointcloud2_to_frame(msg, T_base_lidar, self.cfg, self.stats)

    def _timestamps(self, frame: SensorFrame) -> tuple[np.ndarray | None, int, int]:
        """Normalised per-point times, the stamp the registered pose refers to (the last point), span."""
        if not self.cfg.kiss.deskew or frame.time_s is None:
            return None, frame.stamp_ns, 0
        norm = kiss_timestamps(frame.time_s)
        if norm is None:
            return None, frame.stamp_ns, 0
        ts01, t_ref_s = norm
        span_ns = int(round((t_ref_s - float(frame.time_s.min())) * 1e9))
        return ts01, frame.stamp_ns + int(round(t_ref_s * 1e9)), span_ns
