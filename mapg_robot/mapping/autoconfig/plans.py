"""The per-front-end planners of `choose_sensors` (rules 2, 4 and 5 in choose.py): `_Planner` turns
the log's lasers (scan2d), clouds (lidar3d) or depth cameras (rgbd) into a `_Plan`: the topics, the
config overrides, the notes and the identity mounts assumed. Whether a sensor's frame reaches the
base frame (itself, /tf_static, the calibration) decides which sensors are used."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.mapping.autoconfig.overrides import _is_set, _put
from mapg_robot.mapping.autoconfig.sensors import COLOUR_ENCODINGS, CameraInfoInfo, ImageInfo, LaserInfo, LogSensors

NO_RETURN_FRACTION = 0.99  # returns at or beyond this share of range_max are no-returns
_MOUNTED = ("base", "tf_static", "calibration")  # the mounts a sensor is used with as it is (not assumed)


def _hz(v: float | None) -> str:
    return f"{v:.1f} Hz" if v else "rate unknown"


@dataclass
class _Plan:
    kind: str
    topics: list[str]
    text: str
    valid: bool
    overrides: dict[str, Any]
    notes: list[str]
    assumed: dict[str, str]


class _Planner:
    """The sensors, the config, the paths the user set and the calibration: how frames are mounted and
    one plan per front end."""

    def __init__(self, sensors: LogSensors, cfg: Any, explicit: set[str], calibration: Any):
        self.s, self.cfg, self.explicit, self.calibration = sensors, cfg, explicit, calibration
        self.notes: list[str] = []
        self.unmounted: str | None = None  # why a depth camera could not be used

    def is_set(self, path: str) -> bool:
        return _is_set(self.explicit, path)

    def mount(self, frame: str, base: str) -> str:
        """'base' | 'tf_static' | 'calibration' | 'tf' (moving link only) | 'none'."""
        how, _ = self.s.mount(frame, base)
        if how in ("base", "tf_static"):
            return how
        if self.calibration is not None:
            try:
                self.calibration.T(base, frame)
                return "calibration"
            except MapgError:
                pass
        return how

    def T_base(self, frame: str, base: str) -> np.ndarray | None:
        """T_base_frame from /tf_static or the calibration; None when neither has it."""
        _, T = self.s.mount(frame, base)
        if T is None and self.calibration is not None:
            try:
                T = self.calibration.T(base, frame)
            except MapgError:
                return None
        return T

    @staticmethod
    def via(how: str) -> str:
        return {"base": "the base frame itself", "tf_static": "via /tf_static", "calibration": "via the calibration",
                "assumed": "mounted at the base (assumed)"}.get(how, how)

    # -- per front end ----------------------------------------------------------------------------
    def _mounted(self, items: list, base: str, label: str) -> tuple[list[tuple[Any, str]], dict[str, str], list[str]]:
        """Pick the sensors whose frame reaches the base: (item, how) pairs, assumed mounts, notes."""
        notes: list[str] = []
        rated = [(x, self.mount(x.frame_id, base)) for x in items]
        good = [(x, how) for x, how in rated if how in _MOUNTED]
        for x, how in rated:
            if how == "tf" and good:
                notes.append(f"{x.topic} is not used: its frame '{x.frame_id}' reaches '{base}' only through /tf "
                             "(a moving mount)")
            elif how == "none" and good:
                notes.append(f"{x.topic} is not used: its frame '{x.frame_id}' reaches '{base}' neither through "
                             f"/tf_static nor the calibration of '{self.cfg.robot.id}'")
        if good:
            return good, {}, notes
        pick = max(items, key=lambda x: (x.valid_samples > 0, getattr(x, "beams", 0) or getattr(x, "points", 0),
                                         x.rate_hz or 0.0))
        how = dict((x.topic, h) for x, h in rated)[pick.topic]
        where = "only through /tf (a moving mount)" if how == "tf" else \
            f"neither through /tf_static nor the calibration of '{self.cfg.robot.id}'"
        notes.append(f"the frame '{pick.frame_id}' of {pick.topic} reaches '{base}' {where}: the {label} is used as "
                     f"if mounted at '{base}' (identity); add its mount to calibration/{self.cfg.robot.id}.yaml or "
                     "the log's /tf_static if it is not")
        others = [x.topic for x in items if x is not pick]
        if others:
            notes.append(f"{', '.join(others)} not used: only one unmounted {label} can share the base frame")
        return [(pick, "assumed")], {pick.frame_id: base}, notes

    def plan_scan2d(self, base: str) -> _Plan | None:
        if not self.s.lasers:
            return None
        chosen, assumed, notes = self._mounted(self.s.lasers, base, "scan")
        if len(chosen) > 1:  # a scan already in the base frame beside mounted lasers is their merge (AI Worker /scan)
            merged = [l for l, how in chosen if how == "base"]
            if merged and len(merged) < len(chosen):
                chosen = [(l, how) for l, how in chosen if how != "base"]
                notes.append(f"{', '.join(l.topic for l in merged)} in '{base}' is taken as the merge of the other "
                             "scans and not used")
        valid = [(l, how) for l, how in chosen if l.valid_samples]
        for l, _ in chosen:
            if not l.valid_samples:
                notes.append(f"the first {l.samples} scans on {l.topic} hold no finite return in "
                             f"[{l.range_min:g}, {l.range_max:g}] m (all inf/NaN)"
                             + ("; not used" if valid else ""))
        chosen = valid or chosen
        lasers = [l for l, _ in chosen]
        o: dict[str, Any] = {}
        _put(o, "mapping.odom.frontend", "scan2d")
        _put(o, "mapping.odom.scan2d.topics", [l.topic for l in lasers])
        rates = [l.rate_hz for l in lasers if l.rate_hz]
        if rates and not self.is_set("mapping.odom.scan2d.rate_hz"):
            _put(o, "mapping.odom.scan2d.rate_hz", round(min(100.0, min(rates)), 3))
        if not self.is_set("robot.lidars_2d"):
            specs = [self._lidar_spec(l) for l in lasers]
            if all(s is not None for s in specs):
                _put(o, "robot.lidars_2d", specs)
        self._ranges(lasers, base, o, notes)
        texts = [f"{l.topic} ({l.beams} beams, {l.fov_deg:.0f}°, {_hz(l.rate_hz)}, frame {l.frame_id} "
                 f"{self.via(how)})" for l, how in chosen]
        return _Plan("scan2d", [l.topic for l in lasers], ", ".join(texts), bool(valid), o, notes, assumed)

    def _lidar_spec(self, l: LaserInfo) -> dict[str, Any] | None:
        from pydantic import ValidationError

        from mapg_robot.config.robot import Lidar2DConfig

        spec = {"topic": l.topic, "frame_id": l.frame_id, "fov_deg": round(min(360.0, l.fov_deg), 3), "beams": l.beams,
                "range_min": max(0.0, l.range_min), "range_max": l.range_max}
        if l.rate_hz:
            spec["rate_hz"] = round(min(100.0, l.rate_hz), 3)
        try:
            Lidar2DConfig.model_validate(spec)
        except ValidationError:
            return None
        return spec

    def _ranges(self, lasers: list[LaserInfo], base: str, o: dict, notes: list[str]) -> None:
        """KISS-ICP max_range and the grid's max_range_m below the lasers' range_max (no-returns), capped
        by the configured values."""
        usable = [l for l in lasers if math.isfinite(l.range_max) and l.range_max > 0]
        if not usable:
            return
        kiss = self.cfg.mapping.odom.kiss
        offsets = []
        for l in usable:
            T = self.T_base(l.frame_id, base)
            offsets.append(float(np.hypot(T[0, 3], T[1, 3])) if T is not None else 0.0)
        gate = min(NO_RETURN_FRACTION * l.range_max - d for l, d in zip(usable, offsets))
        if not self.is_set("mapping.odom.kiss.max_range"):
            new = round(min(kiss.max_range, gate), 2)
            if new < kiss.max_range and new > kiss.min_range + 0.5:
                _put(o, "mapping.odom.kiss.max_range", new)
                notes.append(f"KISS-ICP max_range {new:g} m: below the lasers' range_max, beams there are "
                                  "no-returns")
        occ = self.cfg.mapping.maps.occupancy
        if not self.is_set("mapping.maps.occupancy.max_range_m"):
            new = round(min(occ.max_range_m, min(NO_RETURN_FRACTION * l.range_max for l in usable)), 2)
            if new < occ.max_range_m:
                _put(o, "mapping.maps.occupancy.max_range_m", new)

    def plan_lidar3d(self, base: str) -> _Plan | None:
        if not self.s.clouds:
            return None
        chosen, assumed, notes = self._mounted(self.s.clouds, base, "point cloud")
        valid = [(c, how) for c, how in chosen if c.valid_samples]
        cloud, how = max(valid or chosen, key=lambda x: (x[0].points, x[0].rate_hz or 0.0))
        if not cloud.valid_samples:
            notes.append(f"the first {cloud.samples} clouds on {cloud.topic} hold no finite point")
        others = [c.topic for c, _ in chosen if c is not cloud]
        if others:
            notes.append(f"{', '.join(others)} not used: the lidar3d front end reads one cloud ({cloud.topic} has "
                         "the most points)")
        o: dict[str, Any] = {}
        _put(o, "mapping.odom.frontend", "lidar3d")
        spec: dict[str, Any] = {"topic": cloud.topic, "frame_id": cloud.frame_id}
        if cloud.rate_hz:
            spec["rate_hz"] = round(min(50.0, cloud.rate_hz), 3)
        _put(o, "robot.lidar_3d", spec)
        if cloud.range_p99_m and not self.is_set("mapping.sensors.lidar3d.kiss.max_range"):
            cur = self.cfg.mapping.sensors.lidar3d.kiss
            new = float(min(cur.max_range, max(5.0, math.ceil(cloud.range_p99_m * 1.1))))
            if new < cur.max_range and new > cur.min_range:
                _put(o, "mapping.sensors.lidar3d.kiss.max_range", new)  # voxel None = max_range / 100
                notes.append(f"3D KISS-ICP max_range {new:g} m from the sampled returns (99th percentile "
                                  f"{cloud.range_p99_m:.1f} m)")
        if cloud.time_field is None:
            notes.append(f"{cloud.topic} has no per-point time field ({', '.join(cloud.fields)}): sweeps are not "
                         "deskewed")
        shape = f"{cloud.height}x{cloud.width}" if cloud.height > 1 else f"{cloud.points}"
        text = (f"{cloud.topic} ({shape} points, {_hz(cloud.rate_hz)}, time field {cloud.time_field or 'none'}, "
                f"frame {cloud.frame_id} {self.via(how)})")
        return _Plan("lidar3d", [cloud.topic], text, bool(cloud.valid_samples), o, notes, assumed)

    def camera(self, base: str) -> tuple[ImageInfo, CameraInfoInfo, ImageInfo | None, str] | None:
        """(depth, camera info, colour or None, mount) of the best mounted depth camera, else None."""
        best = None
        for d in [i for i in self.s.images if i.is_depth]:
            infos = sorted(self.s.camera_infos, key=lambda c: (c.frame_id != d.frame_id, -_common(c.topic, d.topic)))
            if not infos:
                continue
            colours = sorted([i for i in self.s.images if i.encoding in COLOUR_ENCODINGS],
                             key=lambda c: (c.frame_id != d.frame_id, -_common(c.topic, d.topic)))
            colour = colours[0] if colours and (colours[0].frame_id == d.frame_id or _common(colours[0].topic, d.topic)) \
                else None
            how = self.mount(d.frame_id, base)
            key = (how in _MOUNTED, d.valid_samples > 0, d.width * d.height)
            if best is None or key > best[0]:
                best = (key, (d, infos[0], colour, how))
        return best[1] if best is not None else None

    def plan_rgbd(self, base: str) -> _Plan | None:
        cam = self.camera(base)
        if cam is None:
            return None
        d, info, colour, how = cam
        notes: list[str] = []
        if how not in _MOUNTED:  # an optical frame (z forward) is never the base's
            self.unmounted = (f"the depth camera {d.topic} has no mount: its frame '{d.frame_id}' reaches '{base}' "
                              f"neither through /tf_static nor the calibration of '{self.cfg.robot.id}' (add it to "
                              f"calibration/{self.cfg.robot.id}.yaml)")
            return None
        if not d.valid_samples:
            notes.append(f"the first {d.samples} depth images on {d.topic} hold no valid depth")
        o: dict[str, Any] = {}
        _put(o, "mapping.odom.frontend", "rgbd")
        o.setdefault("robot", {})["camera"] = self._camera_spec(d, info, colour)
        if colour is None:
            if not self.is_set("mapping.sensors.rgbd.use_color"):
                _put(o, "mapping.sensors.rgbd.use_color", False)
            if not self.is_set("mapping.sensors.rgbd.method"):
                _put(o, "mapping.sensors.rgbd.method", "kiss")
            notes.append(f"no colour image beside {d.topic}: depth-only RGB-D odometry (KISS-ICP)")
        topics = [d.topic, info.topic] + ([colour.topic] if colour is not None else [])
        text = (f"{d.topic} + {info.topic} ({d.width}x{d.height} {d.encoding}, {_hz(d.rate_hz)}, "
                f"{'colour ' + colour.topic if colour is not None else 'no colour'}, frame {d.frame_id} {self.via(how)})")
        return _Plan("rgbd", topics, text, bool(d.valid_samples), o, notes, {})

    def _camera_spec(self, d: ImageInfo, info: CameraInfoInfo, colour: ImageInfo | None) -> dict[str, Any]:
        spec: dict[str, Any] = {"depth_topic": d.topic, "info_topic": info.topic, "frame_id": d.frame_id,
                                "depth_encoding": d.encoding}
        if colour is not None:
            spec["rgb_topic"] = colour.topic
        return spec

    def side_camera(self, kind: str, base: str, o: dict) -> None:
        """For the lidar front ends: the configured camera (object colours, depth obstacle layer) if its
        topics are in the log; else a mounted depth camera of the log, else none."""
        cam = self.cfg.robot.camera
        if cam is None or self.is_set("robot.camera"):
            return
        if any(t in self.s.topics for t in (cam.rgb_topic, cam.depth_topic, cam.info_topic)):
            return
        found = self.camera(base)
        if found is not None and found[3] in _MOUNTED and found[2] is not None:
            o.setdefault("robot", {})["camera"] = self._camera_spec(found[0], found[1], found[2])
            self.notes.append(f"camera {found[0].topic} + {found[2].topic} gives objects their colours"
                              + (" and the grid its depth obstacles" if kind == "scan2d" else ""))
        else:
            _put(o, "robot.camera", None)


def _common(a: str, b: str) -> int:
    """Length of the common namespace prefix of two topic names (in path segments)."""
    n = 0
    for x, y in zip(a.strip("/").split("/")[:-1], b.strip("/").split("/")[:-1]):
        if x != y:
            break
        n += 1
    return n
