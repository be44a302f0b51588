"""The planner node's replanning: the goal the base drives to, and what to do when it must change.

Two events replan a goal while the base drives to it (`nodes/planner_node.py` wires them):

- a replan request from the control node (`control_node.replan_topic`, mapg-replan-request/1:
  localisation jumped or came back after going stale): the same goal candidates again, planned
  from the newest pose;
- the goal becomes occupied: a new /map marks the goal pose blocked for the footprint while the
  control node follows its trajectory. Then the nearest free pose within
  `planner_node.goal_free_search_m` (same heading) goes first, before the remaining candidates;
  with none, the motion is cancelled and the plan result says so (the consoles show it) and asks
  for a new command.

Pure: costmaps and candidates in, candidates out; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

REPLAN_SCHEMA = "mapg-replan-request/1"
DRIVING = "following"


@dataclass
class ActiveGoal:
    """What the planner last sent the base towards."""

    goals: list  # the GoalCandidates of the command, in order
    goal_stamp_ns: int  # the goal-candidates stamp (names the command)
    goal_index: int  # which candidate the trajectory goes to
    goal_xyyaw: tuple[float, float, float]
    trajectory_stamp_ns: int
    driving: bool = False  # the control node follows this trajectory (its state said so)
    narrow: bool = False  # planned through a narrow passage (its goal is checked with the narrow margin)


def goal_blocked(planner: Any, goal_xyyaw) -> bool:
    """The footprint (plus inflation) no longer fits at the goal on this planner's costmap."""
    return not planner.is_valid(float(goal_xyyaw[0]), float(goal_xyyaw[1]))


def free_goals_near(planner: Any, active: ActiveGoal, within_m: float,
                    start_xy: tuple[float, float] | None = None) -> tuple[list, float | None]:
    """(candidates to replan with, the distance of the nearest free pose or None).

    The nearest pose where the footprint fits within `within_m` of the blocked goal (same heading;
    in the free space connected to `start_xy` when given, not behind a wall) first, then the
    candidates after the blocked one; [] when nothing is free nearby and no candidate remains."""
    from mapg_robot.motion.planner import GoalCandidate

    gx, gy, gyaw = (float(v) for v in active.goal_xyyaw)
    rest = [g for g in active.goals[active.goal_index + 1:] if planner.is_valid(g.x, g.y)]
    label = None
    if start_xy is not None:
        label = planner.costmap.label_of(float(start_xy[0]), float(start_xy[1]), planner.check_radius_m) or None
    near = planner.costmap.nearest_clear(gx, gy, planner.check_radius_m, within_m, label)
    if near is None:
        return rest, None
    # nearest_clear answers cell centres: keep one only if the planner's own check accepts it
    if not planner.is_valid(*near):
        return rest, None
    return [GoalCandidate(near[0], near[1], gyaw, "nearest free pose to the blocked goal"), *rest], \
        math.hypot(near[0] - gx, near[1] - gy)
