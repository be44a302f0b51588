"""How a path is driven: with the full margins, or through a narrow passage (`PlannerConfig.narrowed`).

The planner first keeps footprint + `planner.inflation_m` from obstacles; a goal reachable only
through a gap narrower than that is planned again at footprint + `planner.narrow_inflation_m`
(`PlanResult.narrow`). Such a path keeps a smaller margin, so its trajectory gets a smaller
budget too: `trajectory.max_deviation_m` and `simplify_tolerance_m` shrink by the same ratio
(narrow / full inflation), so the share of the margin left for localisation, tracking and map
error stays the same share, and the base drives at `planner.narrow_speed_scale` of its linear
speed limit (smaller tracking error, more time for the collision monitor).
"""

from __future__ import annotations

from dataclasses import dataclass

from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.config.trajectory import TrajectoryConfig
from mapg_robot.motion.costmap import trajectory_clearance_m


@dataclass(frozen=True)
class DriveSettings:
    """The base limits, trajectory config and clearance (m) a plan's trajectory is built and checked with."""

    base: BaseConfig
    trajectory: TrajectoryConfig
    min_clearance_m: float
    narrow: bool


def drive_settings(narrow: bool, base: BaseConfig, planner: PlannerConfig,
                   trajectory: TrajectoryConfig) -> DriveSettings:
    """The settings for a plan made with the full margins (`narrow` False) or through a narrow passage."""
    tight = planner.narrowed() if narrow else None
    if tight is None:
        return DriveSettings(base, trajectory, trajectory_clearance_m(base, planner, trajectory), False)
    ratio = tight.inflation_m / planner.inflation_m
    traj = trajectory.model_copy(update={"max_deviation_m": trajectory.max_deviation_m * ratio,
                                         "simplify_tolerance_m": trajectory.simplify_tolerance_m * ratio})
    slow = base.model_copy(update={"linear": base.linear.model_copy(
        update={"velocity": base.linear.velocity * planner.narrow_speed_scale})})
    return DriveSettings(slow, traj, trajectory_clearance_m(base, tight, traj), True)
