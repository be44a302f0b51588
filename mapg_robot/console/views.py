"""What a console holds of the robot's streams: numpy views of the messages (no I/O).

    GridView        an OccupancyGrid (map, goal density) as an (H, W) int8 array, row 0 at the lowest y
    TrajectoryView  a MultiDOFJointTrajectory as times and (x, y, yaw) poses
    NodeHealth      one node's DiagnosticStatus
    Latest          the newest value of every stream (ConsoleClient.latest)
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: control states during which the base is (or is about to be) moving
MOVING_STATES = frozenset({"following", "moving", "replanning", "rotating", "starting"})


@dataclass(frozen=True)
class GridView:
    """An OccupancyGrid as numpy: `grid` (H, W) int8 (-1 unknown, 0..100), row 0 at the lowest y of `map`."""

    grid: np.ndarray
    resolution_m: float
    origin_xy: tuple[float, float]
    stamp_ns: int
    frame_id: str = ""


@dataclass(frozen=True)
class TrajectoryView:
    """A received MultiDOFJointTrajectory: t_s (M,) from its start, poses_xyyaw (M, 3) in map, duration_s."""

    t_s: np.ndarray
    poses_xyyaw: np.ndarray
    duration_s: float
    stamp_ns: int


@dataclass(frozen=True)
class NodeHealth:
    """One node's DiagnosticStatus: level 0 ok, 1 warn, 2 error, 3 stale; values as strings."""

    level: int
    message: str
    values: dict[str, str]
    recv_ns: int


@dataclass
class Latest:
    """The newest value of every stream (None until one arrives)."""

    map: GridView | None = None
    pose_xyyaw: np.ndarray | None = None
    goal_density: GridView | None = None
    goal_pose_xyyaw: np.ndarray | None = None
    goal_candidates_xyyaw: np.ndarray | None = None
    path_xyyaw: np.ndarray | None = None
    trajectory: TrajectoryView | None = None
    control_state: dict[str, Any] | None = None
    grounding_result: dict[str, Any] | None = None
    plan_result: dict[str, Any] | None = None
    statuses: dict[str, NodeHealth] = field(default_factory=dict)
    scene_graph: dict[str, Any] | None = None

    @property
    def moving(self) -> bool:
        """True while the control node reports a moving state."""
        return bool(self.control_state) and str(self.control_state.get("status")) in MOVING_STATES


def poses_xyyaw(poses: list[Any]) -> np.ndarray:
    """(N, 3) x, y, yaw of geometry_msgs/Pose objects."""
    out = np.empty((len(poses), 3))
    for i, p in enumerate(poses):
        q = p.orientation
        out[i] = (p.position.x, p.position.y, np.arctan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2)))
    return out


def json_doc(msg: Any) -> dict[str, Any]:
    try:
        out = json.loads(msg.data)
    except ValueError:
        return {"status": "error", "error": f"undecodable JSON: {msg.data[:80]!r}"}
    return out if isinstance(out, dict) else {"value": out}
