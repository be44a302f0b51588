"""Relocalisation: where is a new session's odom frame in a saved map? Pure: no I/O, no clock.

A robot that rebooted starts a new odometry frame unrelated to the saved map's `map` frame.
`SessionRelocalizer` buffers the new session's first odometry steps and, at the first step and
then every `probe_every_m` / `probe_every_deg` of travel, builds a probe -- the scans of the
last `probe_span_m` of travel stitched into the newest step's base_link by the front end's
odometry -- and registers it against the saved keyframes (map_matcher.MapMatcher: global 2D
correlative search, ICP, fitness / RMSE gates, free-space consistency, ambiguity margin).
The first accepted probe gives T_map_odom = T_map_base(probe) @ inv(T_odom_base(probe)),
which seeds PoseGraph2D.begin_session, and the buffered steps are handed back for the pose
graph; after `max_attempts` rejected probes (or a stream that ends first) RelocalizationError.
An optional initial guess (the robot's map pose at the first step) narrows every probe's
search to `search_radius_m` / `guess_yaw_deg` around it, carried along by the odometry.

Measured (first 40 s of logs/default.mcap mapped, probes along the remaining 45 s): 31 of 45
probes accepted, all within 5.4 cm / 0.8 deg of the truth, none wrong (the 14 rejected ones lie
in rooms the first 40 s never saw); a log of another apartment: 0 of 12 accepted. About 1 s a
probe on one core (the FFT search over ~180 yaws of an 18 x 16 m map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mapg_robot.mapping.map_matcher import (  # noqa: F401  (re-exported: the relocalisation API)
    Attempt,
    Candidate,
    MapMatcher,
    RelocalizationError,
    RelocalizeConfig,
)
from mapg_robot.mapping.odometry_kiss import project_se2
from mapg_robot.mapping.types import OdometryStep


@dataclass
class SessionRelocalizer:
    """Holds a new session's steps until it is placed in the saved map (see the module doc).

        reloc = SessionRelocalizer(MapMatcher(saved_keyframes, RelocalizeConfig()))
        for step in steps:
            ready = reloc.push(step)     # None while searching; then [buffered steps...]
            if ready is not None: graph.begin_session(reloc.T_map_odom, *reloc.prior_sigmas); ...

    `T_map_base_guess`: the robot's map pose at the session's first step, if known.
    """

    matcher: MapMatcher
    T_map_base_guess: np.ndarray | None = None
    attempts: list[Attempt] = field(default_factory=list)
    T_map_odom: np.ndarray | None = None
    _buffer: list[OdometryStep] = field(default_factory=list)
    _path: list[float] = field(default_factory=list)
    _last_probe: int | None = None

    @property
    def done(self) -> bool:
        return self.T_map_odom is not None

    @property
    def prior_sigmas(self) -> tuple[float, float]:
        c = self.matcher.cfg
        return c.prior_sigma_xy, c.prior_sigma_yaw

    def push(self, step: OdometryStep) -> list[OdometryStep] | None:
        """Buffer one step; returns every buffered step once relocalised (then [step] each time)."""
        if self.done:
            return [step]
        if self._buffer:
            rel = np.linalg.inv(self._buffer[-1].T_odom_base) @ step.T_odom_base
            self._path.append(self._path[-1] + float(np.linalg.norm(rel[:2, 3])))
        else:
            self._path.append(0.0)
        self._buffer.append(step)
        k = len(self._buffer) - 1
        if self._last_probe is not None:
            c = self.matcher.cfg
            ref = self._buffer[self._last_probe]
            rel = np.linalg.inv(ref.T_odom_base) @ step.T_odom_base
            moved = self._path[k] - self._path[self._last_probe] >= c.probe_every_m
            turned = abs(math.degrees(math.atan2(rel[1, 0], rel[0, 0]))) >= c.probe_every_deg
            if not (moved or turned):
                return None
        self._last_probe = k
        attempt = self.matcher.match(self.probe(k), step.stamp_ns, self._guess(k), scan=step.points_base)
        self.attempts.append(attempt)
        if attempt.accepted:
            self.T_map_odom = attempt.best.T_map_base @ np.linalg.inv(project_se2(step.T_odom_base))
            out, self._buffer = self._buffer, []
            return out
        if len(self.attempts) >= self.matcher.cfg.max_attempts:
            self.fail()
        return None

    def fail(self, ended: bool = False) -> None:
        """Raise the RelocalizationError that sums up the attempts so far (`ended`: the stream ended first)."""
        n = len(self.attempts)
        last = self.attempts[-1].reason if self.attempts else "the session produced no odometry steps"
        when = " before the log ended" if ended and n < self.matcher.cfg.max_attempts else ""
        raise RelocalizationError(f"no unambiguous match in {n} probe{'s' if n != 1 else ''}{when} (last: {last})")

    def probe(self, k: int) -> np.ndarray:
        """(N, 3) points of the steps within probe_span_m of travel before step k, in step k's base_link."""
        T_inv = np.linalg.inv(self._buffer[k].T_odom_base)
        parts = []
        for s, p in zip(self._buffer[:k + 1], self._path[:k + 1]):
            if self._path[k] - p <= self.matcher.cfg.probe_span_m:
                T = T_inv @ s.T_odom_base
                parts.append(np.asarray(s.points_base) @ T[:3, :3].T + T[:3, 3])
        from kiss_icp.voxelization import voxel_down_sample

        return voxel_down_sample(np.concatenate(parts), self.matcher.closer.config.voxel_m)

    def _guess(self, k: int) -> np.ndarray | None:
        if self.T_map_base_guess is None:
            return None
        T_first_k = np.linalg.inv(self._buffer[0].T_odom_base) @ self._buffer[k].T_odom_base  # odometry since the guess
        return project_se2(self.T_map_base_guess @ T_first_k)
