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

Only while the base drives to it, with the base still more than `refine_stop_m` from the pose it
drives to, for at most `refine_window_s` after the command, and never across a new command or any
stop or cancel (typed, the consoles' STOP on the stop topic, the planner's cancels). After the
control node said arrived, one more look: when the base stands at its nav pose and that pose is
more than `refine_gain_m` from the goal point, the maps of the next `refine_after_arrival_s` (its
scans from there see what the doorway hid on the way) may refine it once more, as a person steps in
once they see the floor; otherwise, and after that look, an arrival is final. The pose driven to so far stays
the next candidate, so a refined pose the planner cannot reach falls back to it instead of cancelling.
`Approach` and `approach_of` are pure; `refine_step` and `end_on` are the node's hooks.
"""

from __future__ import annotations

import math
import time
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
    sent_ns: int = 0  # wall clock when its goal went out (control states before it are another motion's)
    following: bool = False  # the control node said "following" since then (its earlier states are the last motion's)
    refined: int = 0
    look_until_s: float | None = None  # arrived short of the goal point: one more look until then (monotonic)
    looked: bool = False  # that look was used (the next arrival is final)

    @property
    def nav_xy(self) -> tuple[float, float]:
        return self.candidates[0].x, self.candidates[0].y

    def distance_to_goal(self) -> float:
        return math.hypot(self.nav_xy[0] - self.goal_xy[0], self.nav_xy[1] - self.goal_xy[1])

    def look_after_arrival(self, robot_xyyaw, gain_m: float, stop_m: float) -> bool:
        """An arrival at (within `stop_m` of) a nav pose standing more than `gain_m` off its goal point gets
        one more look (the first arrival only)."""
        return (not self.looked and robot_xyyaw is not None and self.distance_to_goal() > gain_m
                and math.hypot(robot_xyyaw[0] - self.nav_xy[0], robot_xyyaw[1] - self.nav_xy[1]) <= stop_m)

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
        old = self.candidates[0]
        first = GoalCandidate(float(nav.x), float(nav.y), float(nav.yaw), old.label)
        kept = [GoalCandidate(old.x, old.y, old.yaw, "nav_pose before"), *self.candidates[1:]]
        rest = [c for c in kept if math.hypot(c.x - first.x, c.y - first.y) >= 0.05]
        self.candidates = [first, *rest][: max(len(self.candidates), 2)]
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
                    now_s + window_s, time.time_ns())


def refine_step(node: Any) -> None:
    """The grounding node's worker, after its free space was refreshed: refine the watched approach on a
    free space it has not been checked on, and send its candidates again when the pose came nearer."""
    import logging

    from mapg_robot.nodes.goal_msgs import candidates_path_msg, goal_pose_msg

    ap, gn = node.approach, node.gn
    if ap is None or node._fs is None:
        return
    now = time.monotonic()
    if now > ap.deadline_s or ap.epoch != node._epoch or ap.look_until_s is not None and now > ap.look_until_s:
        end_on(node, ap)
        return
    if node._fs_key == node._approach_key:
        return
    node._approach_key = node._fs_key
    pose = node.pose.latest
    looking = ap.look_until_s is not None  # arrived: the base stands at its pose
    got = ap.refine(node._fs, None if pose is None else pose.xyyaw, node.gcfg.spatial.footprint_radius,
                    node.cfg.planner, gn.refine_gain_m, 0.0 if looking else gn.refine_stop_m)
    if got is None:
        return
    cands, nav = got
    with node._lock:  # no stop, cancel or arrival between the check and the goal going out
        if node.approach is not ap or ap.epoch != node._epoch:
            return
        if ap.look_until_s is not None:  # also a refinement found on the way that goes out after the arrival
            ap.looked, ap.look_until_s = True, None
        node.refined += 1
        node.goal_pub.publish(goal_pose_msg((nav.x, nav.y, nav.yaw), ap.stamp_ns, node.frame))
        node.candidates_pub.publish(candidates_path_msg(cands, ap.stamp_ns, node.frame))
    logging.getLogger(__name__).info("grounding: the map around the goal filled in: nav pose refined to (%.2f, %.2f), "
                                     "%.2f m from the goal point", nav.x, nav.y, nav.distance_to_goal)


END_STATES = ("arrived", "stopped", "cancelled")  # control states after which a motion is over


def end_on(node: Any, ap: Approach | None = None) -> None:
    """End the watched approach (`ap`: only if it is still that one): a stop, a cancel, an arrival."""
    with node._lock:
        if ap is None or node.approach is ap:
            node.approach = None


def on_control_state(node: Any, cdr: bytes) -> None:
    """A mapg-control-state/1 record (std_msgs/String CDR): the motion is over once the control node,
    after following since the goal went out, says arrived, stopped or cancelled (it repeats its last
    status until the new trajectory comes: an "arrived" before that is the previous motion's); an
    arrival that gets one more look (`Approach.look_after_arrival`) ends it only if that look finds nothing."""
    import json

    from mapg_robot.msgs.typestore import deserialize

    ap = node.approach
    if ap is None:
        return
    try:
        doc = json.loads(deserialize(cdr, "std_msgs/msg/String").data)
    except Exception:  # not a state record: nothing to end
        return
    if int(doc.get("stamp_ns") or 0) <= ap.sent_ns:
        return
    status, gn, pose = doc.get("status"), node.gn, node.pose.latest
    with node._lock:  # the worker's refine_step reads and sets the same fields under it
        if node.approach is not ap:
            return
        if status == "following":
            ap.following, ap.look_until_s = True, None
            return
        if not ap.following or status not in END_STATES:
            return
        if (status == "arrived" and gn.refine_after_arrival_s > 0
                and ap.look_after_arrival(None if pose is None else pose.xyyaw, gn.refine_gain_m, gn.refine_stop_m)):
            ap.following, ap.look_until_s = False, time.monotonic() + gn.refine_after_arrival_s
            return
        node.approach = None


def subscribe_endings(node: Any) -> list:
    """The grounding node's subscriptions that end a refinement: any stop or cancel (the consoles' STOP on
    the stop topic, the planner's cancels) and the control node's state."""
    gn, bus = node.gn, node.bus
    return [bus.subscribe_cdr(gn.stop_topic, gn.stop_msgtype, lambda _c, _i: end_on(node)),
            bus.subscribe_cdr(gn.cancel_topic, "std_msgs/msg/String", lambda _c, _i: end_on(node)),
            bus.subscribe_cdr(node.cfg.control_node.state_topic, "std_msgs/msg/String",
                              lambda c, _i: on_control_state(node, c))]
