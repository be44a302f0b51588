"""How a path is driven: with the full margins, or through a narrow passage (`PlannerConfig.narrowed`).

The planner first keeps footprint + `planner.inflation_m` from obstacles; a goal reachable only
through a gap narrower than that is planned again at footprint + `planner.narrow_inflation_m`
(`PlanResult.narrow`). Such a path keeps a smaller margin, so its trajectory gets a smaller
budget too: `trajectory.narrow_max_deviation_m` (1 cm; its simplify tolerance half of it), so
that 2 cm of the 3 cm stay for localisation and map error and outside the collision monitor's
approach zone (footprint + 2 cm: a trajectory inside it would be throttled to a crawl), and the
base drives at `planner.narrow_speed_scale` of its linear speed limit (smaller tracking error,
more time for the monitor). Corners the budget cannot pass are slowed, down to a stop.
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
    dev = min(trajectory.narrow_max_deviation_m, trajectory.max_deviation_m)
    traj = trajectory.model_copy(update={"max_deviation_m": dev,
                                         "simplify_tolerance_m": min(trajectory.simplify_tolerance_m, dev / 2)})
    slow = base.model_copy(update={"linear": base.linear.model_copy(
        update={"velocity": base.linear.velocity * planner.narrow_speed_scale})})
    return DriveSettings(slow, traj, trajectory_clearance_m(base, tight, traj), True)
