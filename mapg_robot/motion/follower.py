"""Trajectory follower core: trajectory + localisation -> the base_link Twist to send (pure, no I/O, no threads).

Call `step(now_s, pose, pose_stamp_s)` at `control.rate_hz` with the latest map -> base_link
pose (a 4x4 `T_map_base` or (x, y, yaw)) and its stamp, all on one clock (seconds). The
command is the trajectory's feedforward velocity, rotated into base_link, plus P(I)
feedback on the pose error, passed through `drivers.safety.clamp_command` against the
previous command; `step` returns the command actually to be sent (also `last_sent`).

The pose error compares the pose with the reference at the pose's own stamp (localisation
latency does not read as tracking error), and the heading used to rotate into base_link
is the measured one advanced by the reference's rotation since that stamp. A `diff` base
uses the unicycle tracking law of Kanayama et al. (1990): v = v_r cos(e_yaw) + kp_xy e_x,
w = w_r + v_r ky_diff e_y + kp_yaw sin(e_yaw), errors in base_link, vy = 0.

Zero velocity, at once, when: the pose is missing, non-finite or older than
`stale_after_s` (status `stale`); `cancel()` (`cancelled`); `stop()` (`stopped`; stop always
wins); the error exceeds `max_tracking_error_m` or the goal is not reached within
`settle_timeout_s` after the trajectory end (`diverged`); the trajectory has ended and the
robot is within `position_tolerance_m` / `yaw_tolerance_deg` (`arrived`). These states
hold until `follow()` brings a new trajectory, which pre-empts the current one at once
(the acceleration clamp continues from the last command sent; plan the new one with
`start_velocity=base_velocity_in_map(follower.last_sent, yaw)` so it starts from the
motion the base is in, not from rest). Stale is not resumed on
its own: the reference has moved on meanwhile, so the caller re-plans from the new pose. A late
tick is the caller's to judge (nodes/control_policy.py); `retime(late_s)` holds the reference.

A safety layer between the follower and the wheels (the collision monitor's slowdown and stop)
may let through less than was commanded: `throttle(sent, dt)` tells the follower what the base
really got, so the reference advances by that fraction of `dt` (a stop holds it where the robot
is, a half-speed zone halves its pace) and, once the limit is gone, speeds up with the robot.
Otherwise the reference runs away from a held robot and the follower gives up with
`diverged` once the obstacle is gone. `blocked_s` counts how long the base has been held at zero.
Held (or below half speed) near the end — within `held_arrival_m` of the trajectory's last pose and
`held_arrival_yaw_deg` of its heading for `held_arrival_s` in all — the base has `arrived`, short by
what the reason says: a goal planned beside furniture whose last centimetres a stop zone will not
let it drive is reached, not cancelled after `blocked_timeout_s`.

A base may also execute less than it is sent with nothing below the follower to say so (a payload,
a slope, a simulator starved of CPU): with `control.pace_by_lag` the measured lag behind the
reference along the motion paces it, from the pose: beyond `lag_slow_m` the reference's clock
slows, linearly to a stop at `lag_hold_m`, so the robot catches up instead of the error growing to
`max_tracking_error_m` (the lag is the distance to the reference while the robot is behind it).
`lag_delay_s` sums the time so added; past max(`blocked_timeout_s`, the
trajectory's duration) the base is not following (a wheel against a kerb) and the status is `diverged`.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Protocol

import numpy as np

from drivers.base import BaseCommand
from drivers.safety import clamp_command
from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import ControlConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import yaw_of
from mapg_robot.scenegraph.geometry import wrap_angle


class FollowStatus(str, Enum):
    IDLE = "idle"
    FOLLOWING = "following"
    ARRIVED = "arrived"
    STALE = "stale"
    CANCELLED = "cancelled"
    STOPPED = "stopped"
    DIVERGED = "diverged"


class TrajectoryLike(Protocol):
    """What the follower needs of a trajectory (`motion.trajectory.Trajectory` is one)."""

    duration: float

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...



def pose_xyyaw(pose) -> tuple[float, float, float] | None:
    """(x, y, yaw) of a 4x4 T_map_base or an (x, y, yaw) triple; None for a missing or non-finite pose."""
    if pose is None:
        return None
    p = np.asarray(pose, dtype=np.float64)
    if p.shape == (4, 4):
        p = np.array([p[0, 3], p[1, 3], yaw_of(p)])
    elif p.shape != (3,):
        raise MapgError(f"a base pose must be a 4x4 T_map_base or (x, y, yaw), got shape {p.shape}")
    return (float(p[0]), float(p[1]), float(p[2])) if np.all(np.isfinite(p)) else None


LIMITED = 0.98  # a command let through at less than this fraction was limited below the follower
HELD = 0.5  # ... at less than this, held (held_arrival_m)


def speed_ratio(commanded: BaseCommand, sent: BaseCommand) -> float:
    """The fraction (0..1) of `commanded` that `sent` carries: translation speed, else rotation; 1 for a
    command that asks for (almost) nothing."""
    want = math.hypot(commanded.vx, commanded.vy)
    if want > 1e-3:
        return min(max(math.hypot(sent.vx, sent.vy) / want, 0.0), 1.0)
    if abs(commanded.wz) > 1e-3:
        return min(max(abs(sent.wz) / abs(commanded.wz), 0.0), 1.0)
    return 1.0


def base_velocity_in_map(cmd: BaseCommand, yaw: float) -> np.ndarray:
    """(3,) vx, vy, wz in the map frame of a base_link command at heading `yaw` (a re-plan's start velocity)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy, cmd.wz])


class Follower:
    """Turns one trajectory at a time into clamped base_link velocity commands."""

    def __init__(self, traj: TrajectoryLike | None, cfg: ControlConfig, base: BaseConfig,
                 start_s: float | None = None):
        self.cfg = cfg
        self.base = base
        self._prev = BaseCommand()
        self._last_now: float | None = None
        self.status = FollowStatus.IDLE
        self.reason = "no trajectory"
        self.traj: TrajectoryLike | None = None
        self.error_xy_m = 0.0
        self.error_yaw_rad = 0.0
        self.t_ref_s = 0.0
        self.blocked_s = 0.0
        self.held_s = 0.0  # time held below HELD, less half the time let through since: held_arrival_s
        self.lag_delay_s = 0.0
        self._recovering = False
        self._ff = BaseCommand()  # the reference's own velocity at the last step
        self._ahead = False
        if traj is not None:
            self.follow(traj, start_s)

    # ------------------------------------------------------------------ commands

    def follow(self, traj: TrajectoryLike, start_s: float | None = None) -> None:
        """Follow `traj` from now on (pre-empts any current one); its t = 0 is start_s or the next step."""
        if not math.isfinite(traj.duration) or traj.duration < 0:
            raise MapgError(f"a trajectory must have a finite, non-negative duration, got {traj.duration}")
        self.traj = traj
        self._t0 = start_s
        self._int_xy = np.zeros(2)
        self._int_yaw = 0.0
        self.blocked_s, self.held_s, self.lag_delay_s, self._recovering = 0.0, 0.0, 0.0, False
        self._end = np.asarray(traj.sample(traj.duration)[0], dtype=np.float64)
        self._set(FollowStatus.FOLLOWING, "following the trajectory")

    def cancel(self, reason: str = "trajectory cancelled") -> BaseCommand:
        """Abandon the trajectory: zero velocity at once (returns the zero command to send now)."""
        return self._halt(FollowStatus.CANCELLED, reason)

    def stop(self, reason: str = "stop requested") -> BaseCommand:
        """Operator stop: zero velocity at once, whatever the state (returns the zero command to send now)."""
        return self._halt(FollowStatus.STOPPED, reason)

    def retime(self, late_s: float, pose=None) -> None:
        """A control tick came `late_s` later than its period: the next command is clamped with the
        nominal period (no jump in the command) and the reference does not jump ahead of the robot:
        it resumes at the trajectory time nearest the measured `pose`, between where it was (a base
        that stopped) and where the wall clock puts it (a base that kept executing the last command
        during the gap); held where it was without a pose. Safety: nodes/control_policy.py."""
        if late_s <= 0.0:
            return
        shift = late_s
        xyyaw = pose_xyyaw(pose)
        if self._t0 is not None and self._last_now is not None and self.traj is not None and xyyaw is not None:
            t_true = self._last_now + late_s + 1.0 / self.cfg.rate_hz - self._t0
            ts = np.clip(np.linspace(t_true - late_s, t_true, 11), 0.0, self.traj.duration)
            d = [math.hypot(*(self.traj.sample(float(t))[0][:2] - np.array(xyyaw[:2]))) for t in ts]
            shift = float(t_true - ts[int(np.argmin(d))])
        if self._t0 is not None:
            self._t0 += shift
        if self._last_now is not None:
            self._last_now += late_s

    def throttle(self, sent: BaseCommand, dt: float) -> float:
        """The base got `sent` instead of `last_sent` for the last `dt` s (a safety layer below the follower
        limited it): the reference advances by only the fraction of `dt` the base really moved (the follower
        keeps commanding its own pace: a slowdown zone scales what it gets, a stop zone leaves it asking for
        almost nothing as its reference waits). After a limit, until the base is back at the reference's
        own speed, that fraction is `sent` against the reference's speed (the reference accelerates with the
        robot instead of resuming at full speed). Returns the fraction; `blocked_s` grows while it is 0."""
        if self.status is not FollowStatus.FOLLOWING or dt <= 0.0:
            return 1.0
        ratio = speed_ratio(self._prev, sent)
        if ratio < LIMITED:
            self._recovering = True
        elif self._recovering and not self._ahead:
            ratio = speed_ratio(self._ff, sent)
            self._recovering = ratio < 0.99
        else:  # not limited (a rounding driver's 0.99x is no limit), or the robot has caught up with its reference
            ratio, self._recovering = 1.0, False
        if ratio < 1.0 and self._t0 is not None:
            self._t0 += (1.0 - ratio) * dt
        self.blocked_s = self.blocked_s + dt if ratio == 0.0 else 0.0
        self.held_s = self.held_s + dt if ratio < HELD else max(0.0, self.held_s - 0.5 * dt)  # > 1/3 held: grows
        return ratio

    @property
    def last_sent(self) -> BaseCommand:
        return self._prev

    @property
    def active(self) -> bool:
        return self.status is FollowStatus.FOLLOWING

    # ------------------------------------------------------------------ control

    def step(self, now_s: float, pose, pose_stamp_s: float | None) -> BaseCommand:
        """The command to send at `now_s` given the latest pose (T_map_base or x, y, yaw) stamped `pose_stamp_s`."""
        now = float(now_s)
        dt = 1.0 / self.cfg.rate_hz if self._last_now is None else now - self._last_now
        self._last_now = now
        if dt > self.base.cmd_timeout_s:  # silence longer than the base's timeout: it has stopped by itself
            self._prev, dt = BaseCommand(), 1.0 / self.cfg.rate_hz
        if self.status is not FollowStatus.FOLLOWING:
            return self._zero()
        assert self.traj is not None
        if self._t0 is None:
            self._t0 = now
        xyyaw = pose_xyyaw(pose)
        stamp = float(pose_stamp_s) if pose_stamp_s is not None else math.nan
        if xyyaw is None or not math.isfinite(stamp):
            return self._halt(FollowStatus.STALE, "no valid localisation")
        age = now - stamp
        if age > self.cfg.stale_after_s:
            return self._halt(FollowStatus.STALE, f"localisation is {age:.2f} s old (limit {self.cfg.stale_after_s} s)")
        if age < -self.cfg.stale_after_s:  # a pose from the future: the clocks disagree, so staleness is unknowable
            return self._halt(FollowStatus.STALE, f"localisation is stamped {-age:.2f} s in the future: the pose "
                              "source's clock and the controller's disagree")
        x, y, yaw = xyyaw
        T = self.traj.duration
        t_now = now - self._t0
        self.t_ref_s = min(max(t_now, 0.0), T)
        ref_at_pose, v_at_pose, _ = self.traj.sample(min(max(stamp - self._t0, 0.0), T))
        ref_now, _, _ = self.traj.sample(self.t_ref_s)
        _, v_ff, _ = self.traj.sample(min(max(t_now + self.cfg.feedforward_lead_s, 0.0), T))
        e_xy = ref_at_pose[:2] - np.array([x, y])
        e_yaw = wrap_angle(float(ref_at_pose[2]) - yaw)
        self.error_xy_m, self.error_yaw_rad = float(np.hypot(*e_xy)), e_yaw
        if self.error_xy_m > self.cfg.max_tracking_error_m:
            return self._halt(FollowStatus.DIVERGED, f"{self.error_xy_m:.2f} m from the reference "
                              f"(limit {self.cfg.max_tracking_error_m} m)")
        if self.cfg.pace_by_lag and t_now < T:
            lag = self._pace_by_lag(e_xy, v_at_pose, dt)
            if self.lag_delay_s > max(self.cfg.blocked_timeout_s, T):
                return self._halt(FollowStatus.DIVERGED, f"the base does not keep up with its trajectory: "
                                  f"{lag:.2f} m behind, {self.lag_delay_s:.1f} s late")
        if self.cfg.held_arrival_m > 0 and self.held_s >= self.cfg.held_arrival_s:
            short = float(math.hypot(self._end[0] - x, self._end[1] - y))
            e_end = wrap_angle(float(self._end[2]) - yaw)
            if short <= self.cfg.held_arrival_m and abs(e_end) <= math.radians(self.cfg.held_arrival_yaw_deg):
                return self._halt(FollowStatus.ARRIVED, f"arrived {short:.3f} m, {math.degrees(abs(e_end)):.1f} deg "
                                  f"short of the trajectory's end: the safety layer below the follower held the "
                                  f"base there for {self.held_s:.1f} s")
        if t_now >= T:
            if self.error_xy_m <= self.cfg.position_tolerance_m and abs(e_yaw) <= self.cfg.yaw_tolerance_rad:
                return self._halt(FollowStatus.ARRIVED, f"arrived within {self.error_xy_m:.3f} m, "
                                  f"{math.degrees(abs(e_yaw)):.1f} deg")
            if t_now >= T + self.cfg.settle_timeout_s:
                return self._halt(FollowStatus.DIVERGED, f"not within the goal tolerance {self.cfg.settle_timeout_s} s "
                                  f"after the trajectory end ({self.error_xy_m:.2f} m off)")
        self._integrate(e_xy, e_yaw, dt)
        self._ff = BaseCommand(float(v_ff[0]), float(v_ff[1]), float(v_ff[2]))  # speeds only: any frame
        self._ahead = float(np.dot(e_xy, v_ff[:2])) < 0.0  # the robot is past its reference along the motion
        yaw_now = yaw + float(ref_now[2] - ref_at_pose[2])  # the rotation the reference made since the pose
        cmd = self._diff_law(v_ff, ref_now, e_xy, e_yaw, yaw_now) if self.base.kind == "diff" else \
            self._holonomic_law(v_ff, e_xy, e_yaw, yaw_now)
        self._prev = clamp_command(cmd, self._prev, dt, self.base)
        return self._prev

    def _pace_by_lag(self, e_xy: np.ndarray, v_ref: np.ndarray, dt: float) -> float:
        """Hold the reference's clock back by the share of `dt` the lag asks (module doc); returns the lag:
        the distance to the reference while the robot is behind it along the motion (round a corner the
        reference turned first, part of the lag is across the old heading), else 0."""
        speed = float(np.hypot(v_ref[0], v_ref[1]))
        if speed < 1e-3 or float(np.dot(e_xy, v_ref[:2])) <= 0.0:  # turning in place, at rest, or not behind
            return 0.0
        lag = float(np.hypot(*e_xy))
        c = self.cfg
        hold = min(max((lag - c.lag_slow_m) / (c.lag_hold_m - c.lag_slow_m), 0.0), 1.0)
        if hold > 0.0:
            self._t0 += hold * dt
            self.lag_delay_s += hold * dt
        return lag

    def _integrate(self, e_xy: np.ndarray, e_yaw: float, dt: float) -> None:
        lim = self.cfg.integral_limit
        if self.cfg.ki_xy > 0:
            self._int_xy = np.clip(self._int_xy + e_xy * dt, -lim, lim)
        if self.cfg.ki_yaw > 0:
            self._int_yaw = float(np.clip(self._int_yaw + e_yaw * dt, -lim, lim))

    def _holonomic_law(self, v_ff: np.ndarray, e_xy: np.ndarray, e_yaw: float, yaw_now: float) -> BaseCommand:
        c = self.cfg
        v_map = v_ff[:2] + c.kp_xy * e_xy + c.ki_xy * self._int_xy
        wz = float(v_ff[2]) + c.kp_yaw * e_yaw + c.ki_yaw * self._int_yaw
        cy, sy = math.cos(yaw_now), math.sin(yaw_now)
        return BaseCommand(cy * v_map[0] + sy * v_map[1], -sy * v_map[0] + cy * v_map[1], wz)

    def _diff_law(self, v_ff: np.ndarray, ref: np.ndarray, e_xy: np.ndarray, e_yaw: float,
                  yaw_now: float) -> BaseCommand:
        c = self.cfg
        cy, sy = math.cos(yaw_now), math.sin(yaw_now)
        e_x, e_y = cy * e_xy[0] + sy * e_xy[1], -sy * e_xy[0] + cy * e_xy[1]
        v_r = float(v_ff[0] * math.cos(ref[2]) + v_ff[1] * math.sin(ref[2]))  # signed speed along the heading
        v = v_r * math.cos(e_yaw) + c.kp_xy * e_x + c.ki_xy * float(self._int_xy @ (cy, sy))
        wz = float(v_ff[2]) + v_r * c.ky_diff * e_y + c.kp_yaw * math.sin(e_yaw) + c.ki_yaw * self._int_yaw
        return BaseCommand(v, 0.0, wz)

    # ------------------------------------------------------------------ helpers

    def _set(self, status: FollowStatus, reason: str) -> None:
        self.status, self.reason = status, reason

    def _zero(self) -> BaseCommand:
        self._prev = BaseCommand()
        return self._prev

    def _halt(self, status: FollowStatus, reason: str) -> BaseCommand:
        self._set(status, reason)
        return self._zero()
