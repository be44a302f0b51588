"""Typed messages between the grounding and planner nodes (pure: numpy and typestore only).

- goal density: nav_msgs/OccupancyGrid of P(x) on the density window, 0..100 linear in P with
  100 at the peak and 0 where P is zero or infeasible, so RViz's map display and Foxglove's grid
  panel show it over /map;
- goal pose: geometry_msgs/PoseStamped of the reachable base pose (z = 0);
- goal candidates: nav_msgs/Path in `map` of the goals the planner tries in order: the nav pose
  first, then the top-k waypoints (facing the nav pose's yaw), each farther than
  `min_separation_m` from the earlier ones. The header stamp identifies the command (its
  receipt time, ns; the grounding result JSON carries the same `stamp_ns` with the command id).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError
from mapg_robot.msgs.geometry import ns_from_stamp, se2_matrix, yaw_of
from mapg_robot.msgs.nav import occupancy_grid_msg, path_msg, path_to_matrices, pose_stamped_msg

MIN_SEPARATION_M = 0.05


def density_percent(log_density: np.ndarray) -> np.ndarray:
    """(H, W) int8 0..100 of a log-density grid: round(100 P / max P); 0 where P is 0 (log -inf)."""
    logp = np.asarray(log_density, dtype=np.float64)
    finite = np.isfinite(logp)
    out = np.zeros(logp.shape, np.int8)
    if finite.any():
        peak = logp[finite].max()
        out[finite] = np.rint(100.0 * np.exp(logp[finite] - peak)).astype(np.int8)
    return out


def density_grid_msg(density: Any, t_ns: int, frame_id: str = "map") -> Any:
    """nav_msgs/OccupancyGrid of a GoalDensity (its window, resolution and origin; row 0 = lowest y)."""
    return occupancy_grid_msg(density_percent(density.log_density), float(density.resolution),
                              (float(density.origin[0]), float(density.origin[1])), t_ns, frame_id)


def goal_pose_msg(xyyaw: Sequence[float], t_ns: int, frame_id: str = "map") -> Any:
    """geometry_msgs/PoseStamped of a planar goal pose (x, y m, yaw rad)."""
    x, y, yaw = (float(v) for v in xyyaw)
    return pose_stamped_msg(se2_matrix(x, y, yaw), t_ns, frame_id)


def goal_candidates(result: Any, max_goals: int, robot_pose: Sequence[float] | None = None,
                    min_separation_m: float = MIN_SEPARATION_M) -> list:
    """The planner's goals of a GroundingResult, in order: nav pose, then the waypoints.

    Built on `motion.planner.goals_from_grounding`; a waypoint within `min_separation_m` of an
    earlier goal is dropped (the nav pose of a floor goal stands on waypoint 0). Without a nav
    pose the waypoints face away from the robot (or yaw 0 without a pose), because a Path pose
    needs a yaw; the planner treats them as any other goal."""
    from mapg_robot.motion.plan_types import GoalCandidate, goals_from_grounding

    out: list[GoalCandidate] = []
    for g in goals_from_grounding(result, max_goals=max_goals + 8):  # room for the ones dropped below
        if any(math.hypot(g.x - o.x, g.y - o.y) < min_separation_m for o in out):
            continue
        yaw = g.yaw
        if yaw is None:
            yaw = 0.0 if robot_pose is None else math.atan2(g.y - robot_pose[1], g.x - robot_pose[0])
        out.append(GoalCandidate(g.x, g.y, float(yaw), g.label))
        if len(out) == max_goals:
            break
    return out


def candidates_path_msg(candidates: Sequence[Any], t_ns: int, frame_id: str = "map") -> Any:
    """nav_msgs/Path of GoalCandidates (x, y, yaw; a None yaw is not allowed here)."""
    if not candidates:
        raise MapgError("no goal candidates to publish")
    if any(c.yaw is None for c in candidates):
        raise MapgError("every goal candidate needs a yaw to go into a nav_msgs/Path")
    return path_msg([se2_matrix(c.x, c.y, c.yaw) for c in candidates], t_ns, frame_id)


def candidates_from_path(msg: Any, expected_frame: str = "map") -> tuple[list, int]:
    """(GoalCandidates labelled 'candidate k', header stamp ns) of a goal-candidates Path; MapgError
    when it is empty, in another frame or carries a non-finite pose."""
    from mapg_robot.motion.planner import GoalCandidate

    if msg.header.frame_id != expected_frame:
        raise MapgError(f"goal candidates are in frame '{msg.header.frame_id}', the planner plans in "
                        f"'{expected_frame}'")
    if not msg.poses:
        raise MapgError("the goal candidates message holds no pose")
    out = []
    for k, T in enumerate(path_to_matrices(msg)):
        x, y, yaw = float(T[0, 3]), float(T[1, 3]), yaw_of(T)
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise MapgError(f"goal candidate {k} is not finite")
        out.append(GoalCandidate(x, y, yaw, f"candidate {k}"))
    return out, ns_from_stamp(msg.header.stamp)
