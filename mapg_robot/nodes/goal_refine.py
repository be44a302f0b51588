"""Nearer the goal as the map fills in: a motion command's nav pose refined while the base drives there.

A grounded motion command's nav pose is the reachable pose nearest its goal point on the free
space known when the command came (grounding/goals.nav_pose). Cells near the goal that nobody
has seen yet are unknown, and unknown is not free, so the pose can stand well off the goal. In
the closed loop "500 mm on the WC's own left" stood 0.54 m from its goal point, in front of a
wedge of the bathroom the lidar had not seen from the hall (the ground truth's pose: 0.20 m).
While the base drives there its scans see those cells. On every new free space the grounding node
asks the same rule again (`Approach.refine`) and, when the new pose is nearer the goal point by
more than `grounding_node.refine_gain_m`, sends the goal candidates again with that pose first
and the same stamp: the same command for the planner (which replans from the newest pose, as for a
goal that became occupied) and for the consoles.

Only while the base is still more than `refine_stop_m` from the pose it drives to (an arrival is
final), for at most `refine_window_s` after the command, and never across a new command, stop or
cancel (the node's epoch). Pure: free space and poses in, candidates out; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass
class Approach:
    """The motion command whose nav pose may still come nearer its goal point."""

    stamp_ns: int  # the goal candidates' stamp (names the command)
    epoch: int  # the grounding node's stop / cancel epoch when its goal went out
    goal_xy: tuple[float, float]
    face_xy: tuple[float, float] | None  # the primary anchor (the nav pose's heading on the goal point)
    candidates: list  # GoalCandidates as last sent, the nav pose first
    deadline_s: float  # monotonic
    refined: int = 0

    @property
    def nav_xy(self) -> tuple[float, float]:
        return self.candidates[0].x, self.candidates[0].y

    def distance_to_goal(self) -> float:
        return math.hypot(self.nav_xy[0] - self.goal_xy[0], self.nav_xy[1] - self.goal_xy[1])

    def refine(self, fs: Any, robot_xyyaw, radius_m: float, planner_cfg: Any, gain_m: float,
               stop_m: float) -> tuple[list, Any] | None:
        """(the candidates to send again, the new NavPose) when a reachable pose on `fs` is nearer the goal
        point than the one driven to by more than `gain_m`; None otherwise (or with the base within `stop_m`
        of its pose, or no robot pose)."""
        from mapg_robot.grounding.goals import nav_pose
        from mapg_robot.motion.plan_types import GoalCandidate

        if robot_xyyaw is None or self.distance_to_goal() <= gain_m:
            return None
        if math.hypot(robot_xyyaw[0] - self.nav_xy[0], robot_xyyaw[1] - self.nav_xy[1]) <= stop_m:
            return None
        nav = nav_pose((*self.goal_xy, 0.0), fs, radius_m, robot_xyyaw, self.face_xy, planner_cfg=planner_cfg)
        if not nav.reachable or self.distance_to_goal() - nav.distance_to_goal <= gain_m:
            return None
        first = GoalCandidate(float(nav.x), float(nav.y), float(nav.yaw), self.candidates[0].label)
        rest = [c for c in self.candidates[1:] if math.hypot(c.x - first.x, c.y - first.y) >= 0.05]
        self.candidates = [first, *rest][: len(self.candidates)]
        self.refined += 1
        return self.candidates, nav


def approach_of(res: Any, candidates: list, stamp_ns: int, epoch: int, now_s: float,
                window_s: float) -> Approach | None:
    """The approach to watch for a motion command just sent (GroundingResult + its candidates), or None
    when it has no goal point or its first candidate is not its nav pose."""
    if not candidates or res.goal_xyz is None or res.nav_pose is None or window_s <= 0:
        return None
    d = res.density
    face = None
    if d is not None and d.primary_anchor in d.anchors:
        face = tuple(float(v) for v in d.anchors[d.primary_anchor].xy[:2])
    return Approach(int(stamp_ns), epoch, (float(res.goal_xyz[0]), float(res.goal_xyz[1])), face, list(candidates),
                    now_s + window_s)


def refine_step(node: Any) -> None:
    """The grounding node's worker, after its free space was refreshed: refine the watched approach on a
    free space it has not been checked on, and send its candidates again when the pose came nearer."""
    import logging
    import time

    from mapg_robot.nodes.goal_msgs import candidates_path_msg, goal_pose_msg

    ap, gn = node.approach, node.gn
    if ap is None or node._fs is None or node._fs_key == node._approach_key:
        return
    node._approach_key = node._fs_key
    if time.monotonic() > ap.deadline_s or ap.epoch != node._epoch:
        node.approach = None
        return
    pose = node.pose.latest
    got = ap.refine(node._fs, None if pose is None else pose.xyyaw, node.gcfg.spatial.footprint_radius,
                    node.cfg.planner, gn.refine_gain_m, gn.refine_stop_m)
    if got is None:
        return
    cands, nav = got
    with node._lock:  # no stop between the check and the goal going out
        if ap.epoch != node._epoch:
            node.approach = None
            return
        node.goal_pub.publish(goal_pose_msg((nav.x, nav.y, nav.yaw), ap.stamp_ns, node.frame))
        node.candidates_pub.publish(candidates_path_msg(cands, ap.stamp_ns, node.frame))
        node.refined += 1
    logging.getLogger(__name__).info("grounding: the map around the goal filled in: nav pose refined to (%.2f, %.2f), "
                                     "%.2f m from the goal point", nav.x, nav.y, nav.distance_to_goal)
