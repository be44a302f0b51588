"""What the planner takes and returns: goal candidates, the plan result, the planning error.

`goals_from_grounding` turns a grounding result into the goal list (its nav pose, then its top-k
waypoints); `motion.planner.Planner.plan` takes such a list and returns a `PlanResult` or raises
`PlanningError` with the reason of every goal tried.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError


class PlanningError(MapgError):
    """No collision-free path: a start that cannot be freed, or no goal reachable (`tried` says why)."""

    def __init__(self, message: str, tried: list[tuple[tuple[float, float, float], str]] | None = None):
        super().__init__(message)
        self.tried = list(tried or [])


@dataclass
class GoalCandidate:
    """One goal pose in `map` (x, y m; yaw rad, None = face the direction of travel) and where it came from."""

    x: float
    y: float
    yaw: float | None
    label: str = "goal"


@dataclass
class PlanResult:
    """A planned path in `map`: `path_xyyaw` (N, 3) densified, `vertices_xyyaw` (M, 3) the simplified corners."""

    path_xyyaw: np.ndarray
    vertices_xyyaw: np.ndarray
    goal_index: int
    goal_xyyaw: tuple[float, float, float]
    planner: str
    plan_time_s: float
    length_m: float
    status: str  # "planned" (first goal) | "fallback" (a later goal)
    tried: list[tuple[tuple[float, float, float], str]] = field(default_factory=list)
    goal_label: str = ""
    start_xyyaw: tuple[float, float, float] = (0.0, 0.0, 0.0)
    min_clearance_m: float = 0.0
    notes: list[str] = field(default_factory=list)
    narrow: bool = False  # planned through a narrow passage, at footprint + planner.narrow_inflation_m

    def to_json(self) -> dict[str, Any]:
        rnd = lambda v: [round(float(x), 4) for x in v]  # noqa: E731
        return {"status": self.status, "planner": self.planner, "goal_index": self.goal_index,
                "goal_label": self.goal_label, "goal_xyyaw": rnd(self.goal_xyyaw), "start_xyyaw": rnd(self.start_xyyaw),
                "length_m": round(self.length_m, 4), "plan_time_s": round(self.plan_time_s, 5),
                "min_clearance_m": round(self.min_clearance_m, 4), "narrow": self.narrow,
                "points": int(len(self.path_xyyaw)),
                "vertices": [rnd(v) for v in self.vertices_xyyaw],
                "tried": [{"goal": rnd(g), "reason": r} for g, r in self.tried], "notes": list(self.notes)}


def goals_from_grounding(result: Any, max_goals: int = 5) -> list[GoalCandidate]:
    """Goals of a `GroundingResult`: its nav pose, then its top-k waypoints (facing the nav pose's yaw).

    Waypoints are (x, y, z, score) goal points; the base is asked to stand on them, which
    works for floor goals and fails (and is skipped) for goals on or inside furniture."""
    out: list[GoalCandidate] = []
    nav = getattr(result, "nav_pose", None)
    if nav is not None:
        out.append(GoalCandidate(float(nav[0]), float(nav[1]), float(nav[2]), "nav_pose"))
    yaw = None if nav is None else float(nav[2])
    for k, w in enumerate(getattr(result, "waypoints", None) or []):
        out.append(GoalCandidate(float(w[0]), float(w[1]), yaw, f"waypoint {k}"))
    if not out:
        raise PlanningError(f"the grounding has no goal to plan to (status {getattr(result, 'status', '?')})")
    return out[:max_goals]


def as_goal(g: GoalCandidate | Sequence[float], k: int) -> GoalCandidate:
    if isinstance(g, GoalCandidate):
        return g
    v = [float(x) for x in g]
    if len(v) not in (2, 3):
        raise PlanningError(f"goal {k} must be (x, y) or (x, y, yaw), got {len(v)} numbers")
    return GoalCandidate(v[0], v[1], v[2] if len(v) == 3 else None, f"goal {k}")
