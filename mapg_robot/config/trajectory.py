"""Settings of the ruckig trajectory generator (`trajectory`) and of the follower (`control`).

The robot's velocity/acceleration/jerk limits and its kind (swerve | diff) come from
`robot.base`; these sections only say how close to the planned path the trajectory must
stay and how the follower closes the loop. Distances in metres, times in seconds, gains
in 1/s, angles in degrees (config only; the code works in radians).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class TrajectoryConfig(BaseModel):
    """Time parameterisation of a planned (x, y, yaw) path with ruckig."""

    model_config = ConfigDict(extra="forbid")

    sample_hz: float = Field(10.0, gt=0, le=200, description="Rate of the poses in the published "
                             "trajectory_msgs/MultiDOFJointTrajectory")
    corner_speed: Literal["deviation", "stop"] = Field(
        "deviation", description="Speed through intermediate waypoints: 'deviation' = as fast as the corner angle "
        "and the limits allow while staying within max_deviation_m; 'stop' = come to rest at every waypoint")
    max_deviation_m: float = Field(0.05, gt=0, le=2.0, description="Largest distance of the trajectory from the "
                                   "planned (collision-free) polyline; at most planner.inflation_m, the margin "
                                   "the planned path keeps beyond the footprint")
    simplify_tolerance_m: float = Field(0.03, ge=0, le=1.0, description="Dense planner paths are reduced to their "
                                        "corners first (Douglas-Peucker); the reduced polyline stays this close "
                                        "to the input. Part of max_deviation_m")
    narrow_max_deviation_m: float = Field(0.01, gt=0, le=1.0, description="max_deviation_m of a trajectory "
                                          "through a narrow passage (planned at footprint + "
                                          "planner.narrow_inflation_m); the rest of that margin, 2 cm by default, "
                                          "stays clear for localisation and the collision monitor's approach zone "
                                          "(footprint + 2 cm). Its simplify tolerance is half of it")
    limits_frame: Literal["base_link", "map"] = Field(
        "base_link", description="Where the linear acceleration/jerk limits hold: 'base_link' (the Twist the base "
        "receives; turning while driving shares the budget) or 'map' only (inertial, faster turns)")
    simplify_yaw_tolerance_deg: float = Field(5.0, gt=0, le=90, description="A point is kept when its yaw differs "
                                              "this much from the yaw interpolated between kept neighbours")

    @model_validator(mode="after")
    def _budget(self) -> "TrajectoryConfig":
        if self.simplify_tolerance_m >= self.max_deviation_m:
            raise ValueError("simplify_tolerance_m must be below max_deviation_m")
        return self

    @property
    def simplify_yaw_tolerance_rad(self) -> float:
        return math.radians(self.simplify_yaw_tolerance_deg)


def check_deviation_budget(trajectory: TrajectoryConfig, planner: object) -> None:
    """ValueError unless trajectory.max_deviation_m <= planner.inflation_m (a `PlannerConfig`), and the
    same for narrow passages (narrow_max_deviation_m <= narrow_inflation_m, when they are on).

    The planned path keeps footprint + inflation_m from obstacles and the trajectory stays within
    max_deviation_m of it, so only then does the trajectory keep the footprint's clearance even
    where it is not checked against the costmap."""
    inflation = float(getattr(planner, "inflation_m"))
    if trajectory.max_deviation_m > inflation + 1e-12:
        raise ValueError(f"trajectory.max_deviation_m ({trajectory.max_deviation_m:g} m) must not exceed "
                         f"planner.inflation_m ({inflation:g} m), or the smoothed trajectory may leave the "
                         "margin the planned path keeps beyond the footprint")
    narrow = float(getattr(planner, "narrow_inflation_m"))
    if narrow < inflation and trajectory.narrow_max_deviation_m > narrow + 1e-12:
        raise ValueError(f"trajectory.narrow_max_deviation_m ({trajectory.narrow_max_deviation_m:g} m) must not "
                         f"exceed planner.narrow_inflation_m ({narrow:g} m), or a trajectory through a narrow "
                         "passage may leave the margin its path keeps beyond the footprint")


class ControlConfig(BaseModel):
    """The trajectory follower: feedforward from the trajectory plus P(I) feedback on the pose error."""

    model_config = ConfigDict(extra="forbid")

    rate_hz: float = Field(50.0, gt=0, le=1000, description="Rate of geometry_msgs/Twist on the command topic")
    kp_xy: float = Field(1.5, ge=0, le=20, description="Position gain (1/s): m/s per m of error")
    ki_xy: float = Field(0.0, ge=0, le=20, description="Integral gain on the position error (1/s^2)")
    kp_yaw: float = Field(2.0, ge=0, le=20, description="Heading gain (1/s): rad/s per rad of error")
    ki_yaw: float = Field(0.0, ge=0, le=20, description="Integral gain on the heading error (1/s^2)")
    ky_diff: float = Field(4.0, ge=0, le=100, description="kind: diff only — lateral error gain (rad/m^2 per m/s) "
                           "of the unicycle tracking law (Kanayama)")
    integral_limit: float = Field(0.2, ge=0, le=10, description="Anti-windup bound on each integral (m*s or rad*s)")
    feedforward_lead_s: float = Field(0.0, ge=0, le=1.0, description="Sample the feedforward velocity this far "
                                      "ahead (compensates a known actuation latency)")
    position_tolerance_m: float = Field(0.05, gt=0, le=2.0, description="Arrived when this close at the end")
    yaw_tolerance_deg: float = Field(2.0, gt=0, le=180, description="... and the heading this close")
    settle_timeout_s: float = Field(5.0, gt=0, le=120, description="Time after the trajectory end to reach the "
                                    "tolerances before giving up (status diverged)")
    stale_after_s: float = Field(0.3, gt=0, le=10, description="Zero velocity when the pose is older than this")
    max_tracking_error_m: float = Field(0.5, gt=0, le=10, description="Zero velocity and status diverged when the "
                                        "robot is further than this from the reference")
    blocked_timeout_s: float = Field(8.0, gt=0, le=600, description="A safety layer below the follower (the "
                                     "collision monitor) holding the base at zero this long while the trajectory "
                                     "asks to move: the trajectory is cancelled and a replan is requested; also "
                                     "the least delay pace_by_lag may add to a trajectory before it gives up")
    held_arrival_m: float = Field(0.10, ge=0, le=1.0, description="A base the safety layer below the follower "
                                  "holds (or keeps below half speed) for held_arrival_s this close to the trajectory's "
                                  "end, heading within held_arrival_yaw_deg, has arrived (its reason says how far short "
                                  "and why) instead of waiting blocked_timeout_s to be cancelled; 0 = off")
    held_arrival_s: float = Field(1.0, gt=0, le=60, description="... for this long in all, less half the time it "
                                  "let the base go meanwhile (a zone flickering at its edge counts once it holds a "
                                  "third of the time)")
    held_arrival_yaw_deg: float = Field(10.0, gt=0, le=180, description="... and the heading this close")
    pace_by_lag: bool = Field(True, description="A base that executes less than it is asked (a payload, a slope, "
                              "a starved simulator) falls behind its reference along the motion: the reference "
                              "slows down from lag_slow_m and waits at lag_hold_m instead of running away to "
                              "max_tracking_error_m (status diverged once it has waited max(blocked_timeout_s, "
                              "the trajectory's duration) in all)")
    lag_slow_m: float = Field(0.10, gt=0, le=5, description="Lag (distance to the reference while the robot is behind it) at which the reference starts to slow")
    lag_hold_m: float = Field(0.20, gt=0, le=5, description="Lag at which the reference waits for the robot")

    @model_validator(mode="after")
    def _lag_order(self) -> "ControlConfig":
        if self.pace_by_lag and not self.lag_slow_m < self.lag_hold_m < self.max_tracking_error_m:
            raise ValueError(f"control.lag_slow_m ({self.lag_slow_m}) < lag_hold_m ({self.lag_hold_m}) < "
                             f"max_tracking_error_m ({self.max_tracking_error_m}) is needed with pace_by_lag")
        return self

    @property
    def yaw_tolerance_rad(self) -> float:
        return math.radians(self.yaw_tolerance_deg)
