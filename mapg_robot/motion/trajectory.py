"""Jerk-limited time parameterisation of a planned SE(2) path with ruckig (map frame, SI units).

`time_parameterize(path_map (N, 3), base, cfg)` turns the planner's (x, y, yaw) polyline into
a `Trajectory` that starts and ends at rest and passes exactly through its corners.

How it works. The community edition of ruckig (the pip package) computes state-to-state
motions only; its intermediate waypoints need Ruckig Pro or the cloud API, which are not
used. So a dense planner path is first reduced to its corners (Douglas-Peucker, within
`simplify_tolerance_m` in xy and `simplify_yaw_tolerance_deg` in yaw), then each
segment is one 3-DoF ruckig call (along-track s, cross-track n, yaw; time-synchronised,
so all three DoFs start and finish together) from the state at one corner to the state at
the next. A swerve base passes through a corner with velocity along the bisector of the
two segments, at the speed whose cross-track component can be braked within the deviation
budget (`max_deviation_m - simplify_tolerance_m`) under the cross-track acceleration and
jerk limits. The bulge that results lies on the outside of the corner, away from the
obstacle a shortcut path usually hugs. Every segment's exact position extrema (from its
ruckig profile phases) are checked; one that strays too far gets slower corners, down to
a stop (a rest-to-rest segment is a straight line). Then each corner is passed or stopped
at, whichever gives the shorter total (a Viterbi pass over the corners), so the result is
never slower than `corner_speed: stop`, which stops at every corner. A `diff`
base rotates in place to each segment's heading and drives forward along it (no lateral
velocity, no reversing); the intermediate path yaws are ignored, the final yaw is reached
by a last rotation in place.

Clearance. Given the `costmap` the path was planned on, every candidate segment is sampled
(>= 100 Hz and <= 1 cm of travel apart) and must keep `min_clearance_m` (default: the
footprint radius) on it; one that does not is treated like one that strays too far (slower
corners, down to a stop). Without a costmap, `trajectory.max_deviation_m <= planner.inflation_m`
(checked by the app config) bounds the loss of clearance instead.

Limits, as the base receives them (`robot.base.linear` / `.angular`):
- Planar speed |(vx, vy)| <= linear.velocity. A norm is frame independent, so this is the
  speed in base_link too and implies |vx|, |vy| <= linear.velocity on each base axis. It
  holds because each segment's (s, n) velocity box has its diagonal at the limit.
- The planar acceleration and jerk norms are bounded the same way, in the map frame
  (what the wheels must produce), and also in base_link: the Twist the base receives
  changes as d/dt(R^T v) = R^T (a - w S v), with jerk R^T (j - 2 w S a - dw S v - w^2 v).
  A segment that turns the base while driving therefore gives part of the linear budget to
  the rotation terms: |a| + |w||v| <= linear.acceleration and
  |j| + 2|w||a| + |dw||v| + w^2 |v| <= linear.jerk (the fastest such split is chosen per
  segment). The safety clamp (`drivers/safety.clamp_command`) limits the change of the
  base_link command, so a feedforward within these bounds passes it unchanged.
  `limits_frame: map` drops this coupling (faster when turning while driving; the base_link
  command then may change faster than linear.acceleration).
- |yaw rate|, |yaw acceleration|, |yaw jerk| <= angular limits; yaw is unwrapped
  (continuous, may leave [-pi, pi)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import TrajectoryConfig
from mapg_robot.errors import MapgError
from mapg_robot.motion.costmap import Costmap
from mapg_robot.motion.polyline import distance_to_polyline, simplify_polyline
from mapg_robot.motion.ruckig_eval import positions_at, states_at
from mapg_robot.motion.segment_limits import (CROSS_SHARE, TINY, SegmentLimits, corner_speeds, segment_limits,
                                             speed_change_distance)
from mapg_robot.scenegraph.geometry import wrap_angle

_MAX_PASSES = 12
_SPEED_FLOOR = 0.02  # m/s; slower corner speeds become a stop
CLEARANCE_HZ = 100.0  # clearance check: at least this sample rate ...
CLEARANCE_STEP_M = 0.01  # ... and at most this much travel between samples


class TrajectoryError(MapgError):
    """A path that cannot be time-parameterised."""


@dataclass(frozen=True)
class _Segment:
    t0: float
    duration: float
    origin: np.ndarray  # (2,) map
    e: np.ndarray  # (2,) along-track unit vector, map
    n: np.ndarray  # (2,) cross-track unit vector, map (e rotated by +90 deg)
    ruckig_traj: object  # ruckig.Trajectory over (s, n, yaw)


class Trajectory:
    """A time-parameterised SE(2) trajectory in the map frame; t in seconds from its start."""

    def __init__(self, segments: list[_Segment], path_map: np.ndarray, waypoints_map: np.ndarray,
                 corner_speeds: np.ndarray, kind: str):
        self._segments = segments
        self._starts = np.array([s.t0 for s in segments])
        self.path_map = path_map  # (N, 3) the input path, yaw unwrapped
        self.waypoints_map = waypoints_map  # (K, 3) the corners the trajectory passes through exactly
        self.corner_speeds = corner_speeds  # (K,) planar speed (m/s) at each corner
        self.kind = kind
        self.duration = float(segments[-1].t0 + segments[-1].duration) if segments else 0.0

    @property
    def segment_start_times(self) -> np.ndarray:
        """(K-1,) start time (s) of each corner-to-corner segment."""
        return self._starts.copy()

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose (3,) x, y, yaw; vel (3,) vx, vy, wz; acc (3,)) in the map frame at t (clipped to [0, duration])."""
        if not self._segments:
            return self.waypoints_map[-1].copy(), np.zeros(3), np.zeros(3)
        t = min(max(float(t_s), 0.0), self.duration)
        k = int(np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self._segments) - 1))
        seg = self._segments[k]
        (s, n, yaw), (vs, vn, w), (a_s, a_n, dw) = seg.ruckig_traj.at_time(min(t - seg.t0, seg.duration))
        pose = np.array([*(seg.origin + s * seg.e + n * seg.n), yaw])
        vel = np.array([*(vs * seg.e + vn * seg.n), w])
        acc = np.array([*(a_s * seg.e + a_n * seg.n), dw])
        return pose, vel, acc

    def sample_grid(self, hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t (M,), pose (M, 3), vel (M, 3), acc (M, 3)) at `hz`, from 0 to the end inclusive."""
        if not (math.isfinite(hz) and hz > 0):
            raise TrajectoryError(f"sample rate must be a positive number of Hz, got {hz}")
        t = np.arange(int(math.floor(self.duration * hz + 1e-9)) + 1) / hz
        if t[-1] < self.duration - 1e-9:  # end exactly at the end, without a sliver of an interval
            t = np.append(t, self.duration) if self.duration - t[-1] > 0.25 / hz else np.append(t[:-1], self.duration)
        if not self._segments:
            return t, np.tile(self.waypoints_map[-1], (len(t), 1)), np.zeros((len(t), 3)), np.zeros((len(t), 3))
        k = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0, len(self._segments) - 1)
        pose, vel, acc = np.empty((len(t), 3)), np.empty((len(t), 3)), np.empty((len(t), 3))
        for i, seg in enumerate(self._segments):
            idx = np.flatnonzero(k == i)
            if idx.size == 0:
                continue
            raw = states_at(seg.ruckig_traj, np.minimum(t[idx] - seg.t0, seg.duration))  # (m, 3, 3) as at_time
            frame = np.stack([seg.e, seg.n])  # (2, 2): rows e, n
            pose[idx, :2] = seg.origin + raw[:, 0, :2] @ frame
            vel[idx, :2], acc[idx, :2] = raw[:, 1, :2] @ frame, raw[:, 2, :2] @ frame
            pose[idx, 2], vel[idx, 2], acc[idx, 2] = raw[:, 0, 2], raw[:, 1, 2], raw[:, 2, 2]
        return t, pose, vel, acc

    def max_deviation(self, hz: float = 100.0) -> float:
        """Largest distance (m) of the trajectory, sampled at `hz`, from the input polyline."""
        _, pose, _, _ = self.sample_grid(hz)
        return float(distance_to_polyline(pose[:, :2], self.path_map[:, :2]).max())


def time_parameterize(path_map: np.ndarray, base: BaseConfig, cfg: TrajectoryConfig | None = None,
                      start_velocity: np.ndarray | None = None, *, costmap: Costmap | None = None,
                      min_clearance_m: float | None = None) -> Trajectory:
    """The jerk-limited trajectory through the planned path (N, 3) of (x, y, yaw) in the map frame.

    `start_velocity` (3,) vx, vy, wz in the map frame is the base's velocity at the path's
    first pose (a re-plan while moving; default at rest). The first segment then starts
    with it: a swerve base blends into the path, a diff base first brakes straight ahead
    along its heading (its yaw rate is taken as zero). That braking is not part of the
    deviation budget (nor of the clearance check): plan from where the base can stop.

    With a `costmap` (the one the path was planned on) every segment is also sampled at least
    every `CLEARANCE_STEP_M` of travel and every 1 / `CLEARANCE_HZ` s and its clearance (bilinear,
    `Costmap.clearance`) must stay >= `min_clearance_m` (default: the footprint radius); a
    segment that comes closer gets slower corners, down to a stop (a straight line along the
    simplified path), and `TrajectoryError` when even that does not keep it.
    """
    cfg = cfg or TrajectoryConfig()
    path = _checked_path(path_map)
    v0 = np.zeros(3) if start_velocity is None else np.asarray(start_velocity, dtype=np.float64).reshape(-1)
    if v0.shape != (3,) or not np.all(np.isfinite(v0)):
        raise TrajectoryError("the start velocity must be three finite numbers (vx, vy, wz in the map frame)")
    if base.kind == "diff":
        keep = simplify_polyline(path, cfg.simplify_tolerance_m, math.inf)
        heading = np.array([math.cos(path[0, 2]), math.sin(path[0, 2])])
        v0 = np.array([*(float(v0[:2] @ heading) * heading), 0.0])
        start = path[:1]
        if np.hypot(*v0[:2]) > 1e-9:  # brake straight ahead first, then rotate and drive from there
            d = speed_change_distance(float(np.hypot(*v0[:2])), 0.0, base.linear.acceleration, base.linear.jerk)
            start = np.array([path[0], [*(path[0, :2] + math.copysign(d, v0[:2] @ heading) * heading), path[0, 2]]])
        waypoints = np.vstack([start[:-1], _diff_waypoints(np.vstack([start[-1:], path[keep][1:]]))])
    else:
        waypoints = path[simplify_polyline(path, cfg.simplify_tolerance_m, cfg.simplify_yaw_tolerance_rad)]
    waypoints = _drop_repeats(waypoints)
    if len(waypoints) == 1 and np.any(v0 != 0.0):  # moving at a one-pose path: brake and come back to it
        waypoints = np.vstack([waypoints, waypoints])
    budget = cfg.max_deviation_m - cfg.simplify_tolerance_m
    pass_through = cfg.corner_speed == "deviation" and base.kind != "diff"
    keeps = None
    if costmap is not None:
        need = float(base.footprint_radius if min_clearance_m is None else min_clearance_m)
        keeps = lambda seg: segment_min_clearance(seg, costmap, base.linear.velocity) >= need  # noqa: E731
    segments, speeds = _build(waypoints, base, budget, pass_through, cfg.limits_frame == "base_link", v0, keeps)
    return Trajectory(segments, path, waypoints, speeds, base.kind)


def segment_min_clearance(seg: _Segment, costmap: Costmap, v_max: float) -> float:
    """Smallest costmap clearance (m) of one segment's positions, sampled every CLEARANCE_STEP_M of
    travel at the planar speed bound `v_max` (m/s) and at least at CLEARANCE_HZ, ends included."""
    traj = seg.ruckig_traj
    dt = min(1.0 / CLEARANCE_HZ, CLEARANCE_STEP_M / v_max if v_max > 0 else math.inf)
    n = max(int(math.ceil(seg.duration / dt)), 1)
    raw = np.zeros((n + 1, 3))  # s, n (yaw not needed); at_time's numbers at the times seg.duration * k / n
    raw[:, :2] = positions_at(traj, seg.duration * np.arange(n + 1.0) / n, (0, 1))
    xy = seg.origin + raw[:, :2] @ np.stack([seg.e, seg.n])
    return float(costmap.clearance(xy).min())


# --------------------------------------------------------------------------- input


def _checked_path(path_map: np.ndarray) -> np.ndarray:
    p = np.asarray(path_map, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise TrajectoryError(f"a path must be an (N, 3) array of x, y, yaw, got shape {p.shape}")
    if p.shape[0] == 0:
        raise TrajectoryError("the path is empty")
    if not np.all(np.isfinite(p)):
        raise TrajectoryError("the path contains NaN or infinite values")
    p = p.copy()
    p[:, 2] = np.unwrap(p[:, 2])
    return _drop_repeats(p)


def _drop_repeats(p: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    if len(p) < 2:
        return p
    step = np.abs(np.diff(p, axis=0))
    keep = np.concatenate([[True], (step[:, :2].max(axis=1) > eps) | (step[:, 2] > eps)])
    return p[keep]


def _diff_waypoints(corners: np.ndarray) -> np.ndarray:
    """Rotate-in-place / drive-forward sequence of a differential base through (x, y) corners."""
    out = [corners[0]]
    yaw = corners[0, 2]
    for a, b in zip(corners[:-1], corners[1:]):
        d = b[:2] - a[:2]
        if np.hypot(*d) > 1e-9:
            yaw = yaw + wrap_angle(math.atan2(d[1], d[0]) - yaw)
            out += [np.array([a[0], a[1], yaw]), np.array([b[0], b[1], yaw])]
    final = corners[-1, 2]
    out.append(np.array([corners[-1, 0], corners[-1, 1], yaw + wrap_angle(final - yaw)]))
    return np.array(out)


# --------------------------------------------------------------------------- segments


def _position_range(profile) -> tuple[float, float]:
    """Exact (min, max) position of one DoF's ruckig profile (brake phases, then 7 constant-jerk phases).

    Computed from the phases rather than `Trajectory.position_extrema`, which the community
    edition gets wrong for some synchronised profiles (pantor/ruckig issue 215).
    """
    lo = hi = float(profile.p[0])
    phases = []
    if profile.brake.duration > 0:
        b = profile.brake
        phases += [(b.t[i], b.j[i], b.p[i], b.v[i], b.a[i]) for i in range(2)]
    phases += [(profile.t[i], profile.j[i], profile.p[i], profile.v[i], profile.a[i]) for i in range(7)]
    for tau, j, p0, v0, a0 in phases:
        if tau <= 0:
            continue
        ts = [tau]
        if abs(j) > 1e-15:  # v(t) = v0 + a0 t + j t^2 / 2 = 0
            disc = a0 * a0 - 2.0 * j * v0
            if disc >= 0:
                ts += [(-a0 + sgn * math.sqrt(disc)) / j for sgn in (-1.0, 1.0)]
        elif abs(a0) > 1e-15:
            ts.append(-v0 / a0)
        for t in ts:
            if 0.0 < t <= tau:
                p = p0 + v0 * t + a0 * t * t / 2.0 + j * t ** 3 / 6.0
                lo, hi = min(lo, p), max(hi, p)
    return lo, hi


def _solve_segment(otg, inp, traj_cls, p0, p1, v0, v1, lim: SegmentLimits, w0: float = 0.0,
                   free_start: bool = False):
    """One time-synchronised ruckig call p0 -> p1 (x, y, yaw) with map velocities v0, v1 (2,).

    Returns (segment, deviation bound (m) from the chord), or (None, inf) when a boundary
    velocity does not fit the segment's velocity box. With `free_start` the start state
    (v0, yaw rate w0) is the base's actual one and may lie outside the box; ruckig then
    brakes into it first.
    """
    d = p1[:2] - p0[:2]
    length = float(np.hypot(*d))
    e = d / length if length > 1e-9 else np.array([math.cos(p0[2]), math.sin(p0[2])])
    n = np.array([-e[1], e[0]])
    u0, u1 = (float(v0 @ e), float(v0 @ n)), (float(v1 @ e), float(v1 @ n))
    moving = length > 1e-9 or (free_start and np.hypot(*v0) > 1e-9)
    v_n = max(abs(u0[1]), abs(u1[1]))
    cross = v_n > TINY * lim.v
    if free_start:  # brake the start's cross velocity into the box, and have room to come back to the chord
        v_n = max(abs(u1[1]), min(abs(u0[1]), CROSS_SHARE * lim.v))
    v_n = max(v_n, TINY * lim.v)
    v_s = math.sqrt(max(lim.v ** 2 - v_n ** 2, 0.0)) if moving else TINY * lim.v
    if max(0.0 if free_start else abs(u0[0]), abs(u1[0])) > v_s * (1.0 + 1e-12):
        return None, math.inf
    share = CROSS_SHARE if cross else TINY
    a_n, j_n = share * lim.a, share * lim.j
    a_s = math.sqrt(lim.a ** 2 - a_n ** 2) if moving else TINY * lim.a
    j_s = math.sqrt(lim.j ** 2 - j_n ** 2) if moving else TINY * lim.j
    inp.current_position, inp.target_position = [0.0, 0.0, float(p0[2])], [length, 0.0, float(p1[2])]
    inp.current_velocity, inp.target_velocity = [u0[0], u0[1], float(w0)], [u1[0], u1[1], 0.0]
    inp.current_acceleration = inp.target_acceleration = [0.0, 0.0, 0.0]
    inp.max_velocity = [v_s, v_n, lim.w]
    inp.max_acceleration = [a_s, a_n, lim.dw]
    inp.max_jerk = [j_s, j_n, lim.ddw]
    traj = traj_cls(3)
    try:
        result = otg.calculate(inp, traj)
    except (RuntimeError, ValueError) as exc:  # RuckigError on invalid input; ValueError on an error code
        raise TrajectoryError(f"ruckig rejected a trajectory segment: {str(exc).strip()}") from None
    if int(result) < 0:
        raise TrajectoryError(f"ruckig could not time-parameterise a segment ({result})")
    (s_min, s_max), (n_min, n_max) = (_position_range(traj.profiles[0][i]) for i in (0, 1))
    over = max(0.0, -s_min, s_max - length)
    n_ext = max(-n_min, n_max)
    return _Segment(0.0, float(traj.duration), p0[:2].copy(), e, n, traj), math.hypot(over, n_ext)


def _build(wp: np.ndarray, base: BaseConfig, budget: float, pass_through: bool, coupled: bool,
           v_start: np.ndarray, keeps=None):
    """Segments through the corners `wp` (K, 3) and the planar speed (K,) chosen at each corner.

    Corner speeds start from `corner_speeds` and are lowered where a segment strays
    further than `budget` from its chord. Passing a corner is not always faster than
    stopping there (the cross-track motion has to be synchronised with the segment and
    takes part of the acceleration budget), so a Viterbi pass over the corners then picks,
    for each, pass or stop, minimising the total duration; all-stop is always feasible,
    so the result is never slower than `corner_speed: stop`. A non-zero `v_start` (3,) is
    the fixed state at corner 0; the first segment's deviation is then not budgeted. `keeps`
    (segment -> bool, e.g. the costmap clearance check) rejects segments like the deviation
    budget does (not the first one from a moving start).
    """
    from ruckig import InputParameter, Ruckig
    from ruckig import Trajectory as RuckigTrajectory

    K = len(wp)
    if K < 2:
        return [], np.zeros(K)
    d = np.diff(wp, axis=0)
    lims = [segment_limits(float(np.hypot(dx, dy)), float(dyaw), base, coupled) for dx, dy, dyaw in d]
    speed, direc = corner_speeds(wp, lims, budget) if pass_through else (np.zeros(K), np.zeros((K, 2)))
    moving = bool(np.any(v_start != 0.0))
    if moving:
        speed[0] = float(np.hypot(*v_start[:2]))
        direc[0] = v_start[:2] / speed[0] if speed[0] > 0 else 0.0
    otg, inp = Ruckig(3), InputParameter(3)
    cache: dict[tuple[int, float, float], _Segment | None] = {}

    def solve(k: int, pass_a: bool, pass_b: bool) -> _Segment | None:
        va, vb = (speed[k] if pass_a else 0.0), (speed[k + 1] if pass_b else 0.0)
        key = (k, va, vb)
        if key not in cache:
            free = moving and k == 0
            seg, dev = _solve_segment(otg, inp, RuckigTrajectory, wp[k], wp[k + 1], va * direc[k], vb * direc[k + 1],
                                      lims[k], v_start[2] if free else 0.0, free)
            ok = seg is not None and (free or (dev <= budget and (keeps is None or keeps(seg))))
            cache[key] = seg if ok else None
        return cache[key]

    for attempt in range(_MAX_PASSES):  # lower the corner speeds of segments that stray too far
        bad = [k for k in range(K - 1) if solve(k, True, True) is None]
        if not bad:
            break
        for k in bad:
            for c in (k, k + 1) if not (moving and k == 0) else (k + 1,):
                speed[c] = 0.0 if (attempt >= _MAX_PASSES - 2 or speed[c] * 0.6 < _SPEED_FLOOR) else speed[c] * 0.6
    passing = speed > 0
    inf = math.inf
    cost = [[inf, 0.0] if moving else [0.0, inf]]  # best total duration up to corner k; state 0 stop, 1 pass
    back: list[list[int]] = [[0, 0]]
    for k in range(K - 1):
        row, arg = [inf, inf], [0, 0]
        for sb in (0, 1):
            if sb and not passing[k + 1]:
                continue
            for sa in (0, 1):
                seg = solve(k, bool(sa), bool(sb)) if cost[k][sa] < inf else None
                if seg is not None and cost[k][sa] + seg.duration < row[sb]:
                    row[sb], arg[sb] = cost[k][sa] + seg.duration, sa
        cost.append(row)
        back.append(arg)
    if cost[-1][0] == inf:  # (all-stop is always feasible from rest)
        raise TrajectoryError("no trajectory stays within max_deviation_m of the path and keeps the footprint's "
                              "clearance on the costmap, even stopping at every corner")
    states = [0]
    for k in range(K - 1, 0, -1):
        states.append(back[k][states[-1]])
    states.reverse()
    t0, out = 0.0, []
    for k in range(K - 1):
        seg = solve(k, bool(states[k]), bool(states[k + 1]))
        out.append(_Segment(t0, seg.duration, seg.origin, seg.e, seg.n, seg.ruckig_traj))
        t0 += seg.duration
    return out, np.where(np.array(states, dtype=bool), speed, 0.0)
