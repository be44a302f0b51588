"""What a new keyframe puts into the occupancy grid: its rays, the depth camera's obstacles, the swept body.

    grid_in = KeyframeGrid(cfg, occupancy, frontend, static_tf, wheel, stats, on_depth_error)
    grid_in.push_scan(topic, laser_scan)      # the 2D front end's raw scans, kept for the keyframe's rays
    grid_in.push_depth(stamp_ns, depth_image) # the obstacle layer's depth images (when it is on)
    grid_in.add(kf, keyframes, K, K_size)     # a keyframe (new, or a resumed map's) into the grid
    grid_in.add_look(kf, T_kf_base, stamp_ns) # a scan between keyframes, as more rays of `kf` (new_space.py)

With the 2D-scan front end each lidar's latest scan before the keyframe is cast from that lidar's
own mount (every beam, wheel-deskewed to the keyframe stamp, one return per grid cell), and the
head depth camera adds its obstacles (`mapping.maps.occupancy.depth`, depth_layer.py); the other
front ends (and a resumed map's keyframes) put in the keyframe cloud from base_link. The base's
path since the previous keyframe (planar wheel odometry) is marked free where the body surely was.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.mapping.occupancy import OccupancyGridMap
from mapg_robot.mapping.pose_graph import Keyframe
from mapg_robot.mapping.tf_buffer import PoseBuffer, StaticTf
from mapg_robot.msgs.geometry import ns_from_stamp

# Share of the circular (circumscribed, Nav2) footprint radius taken as surely inside the base's
# body when its swept path is marked free: a circle around a rectangular base overshoots its sides.
_BODY_FRACTION = 0.7


def uses_depth_layer(cfg) -> bool:
    """The depth image marks obstacles beside the 2D lidar's (`mapping.maps.occupancy.depth`)."""
    return (cfg.robot.camera is not None and cfg.mapping.odom.frontend == "scan2d"
            and cfg.mapping.maps.occupancy.depth.enabled)


class KeyframeGrid:
    """Feeds the occupancy grid one keyframe at a time (see module doc)."""

    def __init__(self, cfg, occupancy: OccupancyGridMap, frontend: Any, static_tf: StaticTf, wheel: PoseBuffer,
                 stats: Any, on_depth_error=None):
        self.cfg = cfg
        self.stats = stats  # the Mapper's counters: depth_images_bad
        self.occupancy = occupancy
        self.frontend = frontend
        self.static_tf = static_tf
        m = cfg.mapping
        # the latest 2D scans of each lidar: the occupancy grid casts them from their own mounts
        self.raw_scans: dict[str, deque] = {t: deque(maxlen=32) for t in getattr(frontend, "topics", [])} \
            if m.odom.frontend == "scan2d" else {}
        self.depth_in = None  # the depth images the obstacle layer takes, one per keyframe
        if uses_depth_layer(cfg):
            from mapg_robot.mapping.depth_input import DepthInput

            self.depth_in = DepthInput(m.maps.occupancy.depth, static_tf, wheel, cfg.robot.base.footprint_radius)
            self.depth_in.on_error = on_depth_error

    def takes_scan(self, topic: str) -> bool:
        return topic in self.raw_scans

    def push_scan(self, topic: str, msg: Any) -> None:
        self.raw_scans[topic].append((ns_from_stamp(msg.header.stamp), msg))

    def clear_scans(self) -> None:
        """A clock reset: scans of the old time base never pair with new keyframes."""
        for buf in self.raw_scans.values():
            buf.clear()

    def add(self, kf: Keyframe, keyframes: list[Keyframe], K: np.ndarray | None, K_size: tuple[int, int]) -> None:
        """`kf` into the grid at its current pose; `keyframes` are the graph's (kf last when new)."""
        # Planar scans are obstacles at any mounting height (the Intel laser sits at z = 0, where the
        # 3D height band would read its returns as floor); 3D sensors go through the height band.
        planar = self.cfg.mapping.odom.frontend == "scan2d"
        scans = self._lidar_scans(kf.stamp_ns) if planar else []
        if scans:  # every beam, each lidar's rays from that lidar
            for origin_kf, points_kf in scans:
                self.occupancy.add_keyframe(kf.id, kf.T_map_base, points_kf[:, :2], origin_kf)
        else:  # a resumed map's keyframes, other front ends: the keyframe cloud from base_link
            self.occupancy.add_keyframe(kf.id, kf.T_map_base, kf.points_base[:, :2] if planar else kf.points_base)
        if scans and self.depth_in is not None:
            depth = self.depth_in.points_at(kf.stamp_ns, K, K_size)
            self.stats.depth_images_bad = self.depth_in.bad
            if depth is not None:
                self.occupancy.add_depth(kf.id, kf.T_map_base, depth[1], depth[0])
        path = self._swept_path(kf, keyframes)
        if path is not None:
            self.occupancy.add_footprint(kf.id, path, _BODY_FRACTION * self.cfg.robot.base.footprint_radius)

    @property
    def takes_looks(self) -> bool:
        """Looks are the 2D front end's raw scans (the other front ends' clouds go in at keyframes only)."""
        return bool(self.raw_scans)

    def add_look(self, kf: Keyframe, T_kf_base: np.ndarray, stamp_ns: int) -> bool:
        """Each lidar's scan at `stamp_ns` into the grid as more rays of keyframe `kf`, moved into its
        frame by `T_kf_base` (the front end's motion since the keyframe), so a rebuild after
        re-optimisation moves them with it; they only fill cells nothing observed yet
        (OccupancyGridMap.add_keyframe). False when no scan of that stamp is kept."""
        scans = self._lidar_scans(stamp_ns)
        R, t = T_kf_base[:3, :3], T_kf_base[:3, 3]
        for origin_base, points_base in scans:
            self.occupancy.add_keyframe(kf.id, kf.T_map_base, (points_base @ R.T + t)[:, :2], R @ origin_base + t,
                                        fill_unknown=True)
        return bool(scans)

    def _lidar_scans(self, stamp_ns: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """(origin (3,), points (N, 3)) in base_link at `stamp_ns` (wheel-deskewed) of each lidar's
        latest scan within one pairing tolerance before the keyframe stamp; [] when none is kept."""
        from mapg_robot.mapping.planar_odom import deskew_wheel
        from mapg_robot.mapping.scan_merge import scan_to_base
        from mapg_robot.mapping.types import SensorFrame

        tol = self.frontend.merger.tolerance_ns
        res = self.occupancy.resolution
        out = []
        for buf in self.raw_scans.values():
            cands = [(t, msg) for t, msg in buf if stamp_ns - 2 * tol <= t <= stamp_ns]
            if not cands:
                continue
            t, msg = cands[-1]
            try:
                T_base_sensor = self.static_tf.T_base(msg.header.frame_id)
            except MapgError:
                continue
            pts, dt = scan_to_base(msg, T_base_sensor, time_increment_s=self.cfg.mapping.odom.scan2d.time_increment_s)
            origin = T_base_sensor[:3, 3]
            time_s = np.append((t - stamp_ns) * 1e-9 + dt, (t - stamp_ns) * 1e-9 + (dt.mean() if dt.size else 0.0))
            frame = SensorFrame(stamp_ns=stamp_ns, kind="scan2d", points_base=np.vstack([pts, origin]), time_s=time_s)
            moved = deskew_wheel(frame, self.frontend.wheel)
            moved = frame.points_base if moved is None else moved
            pts = moved[:-1]
            # one return per grid cell: the same hit cells and nearly the same rays, a fraction of the cost
            _, first = np.unique(np.floor(pts[:, :2] / res).astype(np.int64), axis=0, return_index=True)
            out.append((moved[-1], pts[np.sort(first)]))
        return out

    def _swept_path(self, kf: Keyframe, kfs: list[Keyframe]) -> np.ndarray | None:
        """(M, 2) base positions in `kf`'s frame from the previous keyframe's stamp to this one
        (planar wheel odometry every 0.1 s), or None without it / before the first keyframe."""
        i = len(kfs) - 1
        wheel = getattr(self.frontend, "wheel", None)  # the 2D front end's planar odometry buffer
        if i < 1 or kfs[i] is not kf or kfs[i - 1].stamp_ns >= kf.stamp_ns or not hasattr(wheel, "xy_yaw"):
            return None
        n = max(2, int((kf.stamp_ns - kfs[i - 1].stamp_ns) / 1e8) + 1)
        v = wheel.xy_yaw(np.linspace(kfs[i - 1].stamp_ns, kf.stamp_ns, n).astype(np.int64))
        if v is None:
            return None
        c, s = math.cos(v[-1, 2]), math.sin(v[-1, 2])
        d = v[:, :2] - v[-1, :2]
        return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
