"""One collision-monitor check: the sources' latest points + the command -> the command let through.

Order of a check (`CollisionMonitor.check`):
1. a source with no sample yet or none for longer than its `timeout_s` -> stop (a sensor that goes
   quiet stops the base);
2. every source's points are carried from their stamp to now with the base's last velocity
   (`motion_compensation`), merged, and the robot's own body (inside the footprint circle) dropped;
3. a zero command passes as it is; otherwise every enabled polygon gives a speed ratio: `stop` 0 and
   `slowdown` its ratio when `min_points` points are inside (a `travel` polygon turned to the
   commanded planar velocity, inactive below MIN_TRAVEL_SPEED), `approach` t_collision /
   time_before_collision_s when the projected footprint would touch sooner; the smallest ratio wins
   (config order breaks ties) and scales the whole command (vx, vy, wz alike, as Nav2 does: the
   direction of motion is kept).
Times are seconds on the caller's clock; points metres in base_link.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from drivers.base import BaseCommand
from mapg_robot.safety.approach import carry, time_to_collision
from mapg_robot.safety.points import SourcePoints
from mapg_robot.safety.shapes import Shape, rotate

MIN_TRAVEL_SPEED = 0.02  # m/s: slower, the travel direction is noise (settling): travel polygons are inactive


@dataclass(frozen=True)
class Action:
    """What one check did: `action` pass | slowdown | stop | approach, the polygon and source that decided
    (None for pass), the speed `ratio` applied, the nearest obstacle point beyond the footprint (m, None
    without points), the approach's time to collision (s), the command in and the command let through."""

    action: str
    polygon: str | None
    source: str | None
    ratio: float
    nearest_m: float | None
    time_to_collision_s: float | None
    reason: str
    cmd_in: BaseCommand
    cmd_out: BaseCommand

    def to_json(self) -> dict:
        d = asdict(self)
        d["cmd_in"] = [round(float(v), 5) for v in self.cmd_in]
        d["cmd_out"] = [round(float(v), 5) for v in self.cmd_out]
        for k in ("ratio", "nearest_m", "time_to_collision_s"):
            if d[k] is not None:
                d[k] = round(float(d[k]), 4)
        return d


class CollisionMonitor:
    """See the module docstring. `cfg` = config/collision.py CollisionMonitorConfig; `footprint_radius`
    (m) is used when the config leaves `footprint_radius_m` null."""

    def __init__(self, cfg, footprint_radius: float):
        self.cfg = cfg
        self.footprint_radius = float(cfg.footprint_radius_m or footprint_radius)
        self.sources = [s for s in cfg.sources if s.enabled]
        self.polygons = [(p, Shape.of(p)) for p in cfg.polygons if p.enabled]

    def check(self, cmd: BaseCommand, sources: Mapping[str, SourcePoints | None], now_s: float,
              velocity: BaseCommand | None = None,
              errors: Mapping[str, str] | None = None) -> tuple[BaseCommand, Action]:
        """(the command let through, the Action record). `sources` maps source names to their latest
        points (None = nothing received yet); `velocity` is the base's current body twist (default:
        `cmd`), used to carry points from their stamp to `now_s`; `errors` = why a source's newest
        sample could not be used (it then says so instead of 'sent nothing')."""
        cmd = BaseCommand(*(float(c) if math.isfinite(c) else 0.0 for c in cmd))
        for src in self.sources:
            sp = sources.get(src.name)
            age = None if sp is None else now_s - sp.stamp_s
            if age is None or age > src.timeout_s:
                err = (errors or {}).get(src.name)
                what = "nothing" if err is None else "no usable sample"
                why = (f"has sent {what} yet" if age is None else
                       f"has sent {what} for {age:.2f} s (timeout {src.timeout_s:g} s)")
                why += "" if err is None else f" ({err})"
                return BaseCommand(), Action("stop", None, src.name, 0.0, None, None,
                                             f"source '{src.name}' ({src.topic}) {why}", cmd, BaseCommand())
        pts, owner = self._points(sources, now_s, cmd if velocity is None else velocity)
        r = self.footprint_radius
        d = np.hypot(pts[:, 0], pts[:, 1]) if len(pts) else np.zeros(0)
        nearest = float(d.min() - r) if len(d) else None
        if cmd.is_zero():
            return cmd, Action("pass", None, None, 1.0, nearest, None, "no motion commanded", cmd, cmd)
        best = (1.0, None, None, None, "")  # ratio, polygon, source, time to collision, reason
        speed = math.hypot(cmd.vx, cmd.vy)
        for poly, shape in self.polygons:
            res = self._polygon(poly, shape, pts, d, owner, cmd, speed)
            if res is not None and res[0] < best[0]:
                best = res
        ratio, poly, source, ttc, reason = best
        if poly is None:
            return cmd, Action("pass", None, None, 1.0, nearest, None, "no polygon fired", cmd, cmd)
        out = BaseCommand(cmd.vx * ratio, cmd.vy * ratio, cmd.wz * ratio)
        return out, Action(poly.action, poly.name, source, ratio, nearest, ttc, reason, cmd, out)

    def _points(self, sources: Mapping[str, SourcePoints | None], now_s: float,
                velocity: BaseCommand) -> tuple[np.ndarray, list[tuple[int, str]]]:
        """(merged (N, 2) points outside the body, [(end index, source name)] for attribution)."""
        chunks, owner, n = [], [], 0
        for src in self.sources:
            sp = sources[src.name]
            p = np.asarray(sp.points_base, dtype=np.float64).reshape(-1, 2)
            if self.cfg.motion_compensation:
                p = carry(p, tuple(velocity), min(now_s - sp.stamp_s, src.timeout_s))
            p = p[np.hypot(p[:, 0], p[:, 1]) >= self.footprint_radius]  # the robot's own body
            chunks.append(p)
            n += len(p)
            owner.append((n, src.name))
        return (np.concatenate(chunks) if chunks else np.zeros((0, 2))), owner

    @staticmethod
    def _owner(owner: list[tuple[int, str]], i: int) -> str:
        return next(name for end, name in owner if i < end)

    def _polygon(self, poly, shape: Shape, pts: np.ndarray, d: np.ndarray, owner, cmd: BaseCommand, speed: float):
        if len(pts) < poly.min_points:
            return None
        if poly.action == "approach":
            t, i = time_to_collision(pts, tuple(cmd), shape, poly.time_before_collision_s,
                                     poly.simulation_time_step_s, poly.min_points, poly.inside_tolerance_m)
            if t >= poly.time_before_collision_s:
                return None
            return (t / poly.time_before_collision_s, poly, self._owner(owner, i), t,
                    f"contact in {t:.2f} s (keeps {poly.time_before_collision_s:g} s)")
        if poly.frame == "travel" and speed < MIN_TRAVEL_SPEED:
            return None
        near = np.flatnonzero(d <= shape.max_radius)  # only these can be inside
        if len(near) < poly.min_points:
            return None
        local = pts[near]
        if poly.frame == "travel":
            local = rotate(local, -math.atan2(cmd.vy, cmd.vx))
        inside = near[shape.contains(local)]
        n = len(inside)
        if n < poly.min_points:
            return None
        i = int(inside[np.argmin(d[inside])])
        ratio = 0.0 if poly.action == "stop" else poly.slowdown_ratio
        return (ratio, poly, self._owner(owner, i), None,
                f"{n} points inside, nearest {d[i] - self.footprint_radius:.3f} m beyond the footprint")
