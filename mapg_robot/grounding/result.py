"""What grounding returns: `GroundingResult` (the stable `mapg ground --json` record via `to_json`,
plus the in-memory density and beliefs), its parts, the robot-pose parser shared by the CLI and
the nodes."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from mapg_robot.errors import MapgError
from mapg_robot.grounding import goals as G
from mapg_robot.grounding.clauses import Clause
from mapg_robot.grounding.density import GoalDensity
from mapg_robot.grounding.ledger import Ledger, jsonable
from mapg_robot.grounding.belief import Belief
from mapg_robot.grounding.verifier import Check


class GroundingError(MapgError):
    """Input the pipeline cannot ground at all (a malformed robot pose, 'my left' without one)."""


@dataclass
class AnchorResult:
    id: str | None
    label: str | None
    belief: list[tuple[str, float]]
    kind: str = "object"
    text: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "label": self.label, "belief": [[i, round(float(p), 6)] for i, p in self.belief],
                "kind": self.kind, "text": self.text}


@dataclass
class SelectedObject:
    id: str
    label: str
    center: tuple[float, float, float]
    score: float

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "label": self.label, "center": [round(v, 4) for v in self.center],
                "score": round(self.score, 6)}


@dataclass
class GroundingResult:
    """Everything `mapg ground --json` prints (`to_json`), plus the in-memory density and beliefs."""

    query: str
    type: str
    status: str  # "grounded" | "clarification"
    clauses: list[Clause]
    anchor: AnchorResult | None
    goal_xyz: tuple[float, float, float] | None
    nav_pose: tuple[float, float, float] | None
    waypoints: list[tuple[float, float, float, float]]
    frame: str | None
    selected_objects: list[SelectedObject]
    clarification: str | None
    ledger: Ledger
    clarification_kind: str | None = None
    options: list[dict[str, Any]] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    density: GoalDensity | None = field(default=None, repr=False)
    beliefs: dict[str, Belief] = field(default_factory=dict, repr=False)
    nav: G.NavPose | None = field(default=None, repr=False)
    robot_pose: tuple[float, float, float] | None = None
    nav_reason: str | None = None  # why nav_pose is null though there is a goal ("the spot ... is in space ...")

    @property
    def exit_code(self) -> int:
        return 0 if self.status == "grounded" else 2

    def to_json(self) -> dict[str, Any]:
        r = lambda v: None if v is None else [round(float(x), 4) for x in v]  # noqa: E731
        return {"query": self.query, "type": self.type, "status": self.status,
                "clauses": [c.to_json() for c in self.clauses],
                "anchor": None if self.anchor is None else self.anchor.to_json(),
                "goal_xyz": r(self.goal_xyz),
                "nav_pose": None if self.nav_pose is None else [round(float(x), 4 if k < 2 else 6)
                                                                for k, x in enumerate(self.nav_pose)],
                "waypoints": [[round(float(x), 4) for x in w[:3]] + [round(float(w[3]), 6)] for w in self.waypoints],
                "frame": self.frame, "selected_objects": [o.to_json() for o in self.selected_objects],
                "nav_reason": self.nav_reason,
                "clarification": self.clarification, "clarification_kind": self.clarification_kind,
                "options": jsonable(self.options), "warnings": list(self.warnings), "ledger": self.ledger.to_json()}


def parse_pose(pose: Any) -> tuple[float, float, float] | None:
    """(x, y, yaw) from a sequence of 2 or 3 finite numbers (yaw 0 when missing), or None; GroundingError."""
    if pose is None:
        return None
    try:
        vals = [float(v) for v in pose]
    except (TypeError, ValueError):
        raise GroundingError(f"the robot pose must be x, y, yaw numbers, got {pose!r:.60}") from None
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
        raise GroundingError(f"the robot pose must be 2 or 3 finite numbers (x, y[, yaw]), got {pose!r:.60}")
    return (vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0)

