"""A simulated mobile base: Twist commands in, true motion out (pure, no I/O, no clock).

What the AI Worker's base does with `geometry_msgs/Twist` on `/cmd_vel`, step by step:

- a command reaches the wheels `latency_s` after it arrived (`CommandQueue`);
- no command for `cmd_timeout_s` -> the target becomes zero and the base decelerates;
- the target is clamped to the velocity limits (planar speed along its direction, |wz|),
  a differential base drops vy, and the velocity moves towards the target no faster than
  the acceleration limits allow (stopping too: a real base cannot stop at once);
- the pose integrates the mean body twist of the step exactly on SE(2);
- the base is a disc of `radius` that cannot enter walls or furniture (`Obstacles`): a
  step that would is cut at the contact and the translation velocity drops to zero.

Units: m, rad, s; velocities in base_link (vx forward, vy left, wz counter-clockwise), poses
x, y, yaw of base_link in `map` with yaw unwrapped (continuous).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mapg_robot.config.robot import BaseConfig
from mapg_robot.msgs.geometry import se2_matrix

Twist3 = tuple[float, float, float]  # vx, vy (m/s), wz (rad/s) in base_link


class CommandQueue:
    """Twists in arrival order; `active(t)` is the one the wheels execute at time t (s).

    A command arriving at t_recv takes effect at t_recv + latency_s; it stays in force until
    a newer one takes effect or `timeout_s` passes (then the target is zero). Non-finite
    components are read as 0. Not thread-safe: the caller serialises push and active.
    """

    def __init__(self, latency_s: float, timeout_s: float):
        self.latency_s, self.timeout_s = latency_s, timeout_s
        self._pending: deque[tuple[float, Twist3]] = deque()
        self._current: Twist3 | None = None
        self._current_t: float | None = None  # when `_current` took effect
        self.received = 0
        self.last_arrival: float | None = None

    def push(self, t_recv: float, cmd: Twist3) -> None:
        clean = tuple(float(c) if math.isfinite(c) else 0.0 for c in cmd)
        self._pending.append((t_recv, clean))
        self.received += 1
        self.last_arrival = t_recv

    def clear(self) -> None:
        """Forget every command, pending or in force (the counters stay)."""
        self._pending.clear()
        self._current = self._current_t = None

    def active(self, t: float) -> tuple[Twist3, bool]:
        """(target twist at t, whether it comes from a live command rather than the timeout's zero)."""
        while self._pending and self._pending[0][0] + self.latency_s <= t:
            t_recv, self._current = self._pending.popleft()
            self._current_t = t_recv + self.latency_s
        if self._current is None or t - self._current_t > self.timeout_s:
            return (0.0, 0.0, 0.0), False
        return self._current, True


def limit_velocity(target: Twist3, current: Twist3, dt: float, base: BaseConfig) -> Twist3:
    """The body velocity after `dt` s of a base at `current` driving towards `target`, within the
    velocity limits and the acceleration limits (planar: the change vector; angular: |dwz|)."""
    vx, vy, wz = target
    if base.kind == "diff":
        vy = 0.0
    speed = math.hypot(vx, vy)
    if speed > base.linear.velocity:
        vx, vy = vx * base.linear.velocity / speed, vy * base.linear.velocity / speed
    wz = min(base.angular.velocity, max(-base.angular.velocity, wz))
    dv = np.array([vx - current[0], vy - current[1]])
    norm, max_dv = float(np.hypot(*dv)), base.linear.acceleration * dt
    if norm > max_dv:
        dv *= max_dv / norm
    max_dw = base.angular.acceleration * dt
    dw = min(max_dw, max(-max_dw, wz - current[2]))
    return current[0] + float(dv[0]), current[1] + float(dv[1]), current[2] + dw


def integrate_twist(pose: np.ndarray, twist: Twist3, dt: float) -> np.ndarray:
    """(3,) pose after moving with the constant body twist for dt (exact SE(2) exponential)."""
    vx, vy, wz = twist
    dth = wz * dt
    if abs(dth) < 1e-9:
        bx, by = vx * dt, vy * dt
    else:
        s, c = math.sin(dth), math.cos(dth)
        bx, by = (vx * s + vy * (c - 1.0)) / wz, (vx * (1.0 - c) + vy * s) / wz
    cy, sy = math.cos(pose[2]), math.sin(pose[2])
    return np.array([pose[0] + cy * bx - sy * by, pose[1] + sy * bx + cy * by, pose[2] + dth])


class Obstacles:
    """Convex obstacle polygons (walls, furniture parts); `clearance(xy)` is the signed distance (m)
    from a map point to the nearest obstacle boundary (negative inside one)."""

    def __init__(self, polygons: list[np.ndarray]):
        self.polygons = [np.asarray(p, dtype=float) for p in polygons]
        polys = np.asarray(polygons, dtype=float)
        if polys.ndim != 3 or polys.shape[2] != 2:
            raise ValueError("obstacles must be polygons with the same number of (x, y) corners")
        a, b = polys, np.roll(polys, -1, axis=1)
        area = np.sum(a[..., 0] * b[..., 1] - b[..., 0] * a[..., 1], axis=1)
        polys[area < 0] = polys[area < 0, ::-1]  # all counter-clockwise
        self.a = polys.reshape(-1, 2)
        self.e = (np.roll(polys, -1, axis=1) - polys).reshape(-1, 2)
        self.ee = np.maximum(np.einsum("ij,ij->i", self.e, self.e), 1e-18)
        self.shape = polys.shape[:2]

    def with_polygons(self, polygons: list[np.ndarray]) -> "Obstacles":
        """These obstacles and `polygons` (same corner count): a box dropped into the world."""
        return Obstacles(self.polygons + [np.asarray(p, dtype=float) for p in polygons])

    def clearance(self, xy: np.ndarray) -> float:
        w = np.asarray(xy, dtype=float)[:2] - self.a
        t = np.clip(np.einsum("ij,ij->i", w, self.e) / self.ee, 0.0, 1.0)
        d = np.hypot(w[:, 0] - t * self.e[:, 0], w[:, 1] - t * self.e[:, 1])
        inside = np.all((self.e[:, 0] * w[:, 1] - self.e[:, 1] * w[:, 0]).reshape(self.shape) >= 0.0, axis=1)
        d_poly = d.reshape(self.shape).min(axis=1)
        if np.any(inside):
            return -float(d_poly[inside].max())
        return float(d_poly.min())


@dataclass
class StepResult:
    pose: np.ndarray  # (3,) x, y, yaw in map after the step
    velocity: Twist3  # body twist at the end of the step
    blocked: bool  # the step was cut at a contact


class SimBase:
    """The base's true state (`pose` (3,) in map, body `velocity`) advanced by `step`."""

    def __init__(self, base: BaseConfig, obstacles: Obstacles, radius: float, pose: np.ndarray):
        self.base, self.obstacles, self.radius = base, obstacles, radius
        self.pose = np.asarray(pose, dtype=float).copy()
        self.velocity: Twist3 = (0.0, 0.0, 0.0)

    def free(self, xy: np.ndarray) -> bool:
        return self.obstacles.clearance(xy) >= self.radius

    def reset(self, pose: np.ndarray) -> None:
        self.pose, self.velocity = np.asarray(pose, dtype=float).copy(), (0.0, 0.0, 0.0)

    def step(self, target: Twist3, dt: float) -> StepResult:
        v0 = self.velocity
        v1 = limit_velocity(target, v0, dt, self.base)
        mean = ((v0[0] + v1[0]) / 2, (v0[1] + v1[1]) / 2, (v0[2] + v1[2]) / 2)
        new = integrate_twist(self.pose, mean, dt)
        blocked = False
        if abs(new[0] - self.pose[0]) + abs(new[1] - self.pose[1]) > 0.0:
            c_new = self.obstacles.clearance(new)
            if c_new < self.radius and c_new < self.obstacles.clearance(self.pose):
                new[:2] = self._contact(self.pose[:2], new[:2])
                v1, blocked = (0.0, 0.0, v1[2]), True
        self.pose, self.velocity = new, v1
        return StepResult(new.copy(), v1, blocked)

    def _contact(self, p0: np.ndarray, p1: np.ndarray, iters: int = 10) -> np.ndarray:
        """The farthest point on p0 -> p1 the disc reaches without entering an obstacle (bisection)."""
        lo, hi = 0.0, 1.0
        limit = min(self.radius, self.obstacles.clearance(p0))
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            if self.obstacles.clearance(p0 + mid * (p1 - p0)) >= limit:
                lo = mid
            else:
                hi = mid
        return p0 + lo * (p1 - p0)


class PoseHistory:
    """Recent true poses (t s, x, y, yaw unwrapped), for sensors that sample the motion at their own
    times (lidar beams, camera exposures). `pose_at` interpolates, clamped at both ends."""

    def __init__(self, window_s: float, rate_hz: float):
        self._keep = max(4, int(math.ceil(window_s * rate_hz)) + 2)
        self._buf = np.zeros((2 * self._keep, 4))
        self._n = 0

    def append(self, t: float, pose: np.ndarray) -> None:
        if self._n == len(self._buf):
            self._buf[: self._keep] = self._buf[self._n - self._keep: self._n]
            self._n = self._keep
        self._buf[self._n] = (t, pose[0], pose[1], pose[2])
        self._n += 1

    def clear(self) -> None:
        self._n = 0

    def pose_at(self, t: np.ndarray | float) -> np.ndarray:
        h = self._buf[: self._n]
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        return np.stack([np.interp(tt, h[:, 0], h[:, k]) for k in (1, 2, 3)], axis=1)

    def T_map_base(self, t: float) -> np.ndarray:
        x, y, yaw = self.pose_at(t)[0]
        return se2_matrix(x, y, yaw)
