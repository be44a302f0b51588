"""Settings of the OMPL path planner (`planner` section of the app config).

The footprint radius and the base kind (swerve = holonomic SE(2), diff = Reeds-Shepp or
Dubins curves) come from `robot.base`; this section adds the margins, the map semantics and
the planner's budget. Times are wall-clock seconds, distances metres.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

PLANNERS = ("rrtstar", "informed_rrtstar", "bitstar")


class PlannerConfig(BaseModel):
    """How goals are planned to: OMPL planner, time budget, costmap semantics and margins."""

    model_config = ConfigDict(extra="forbid")

    planner: Literal["rrtstar", "informed_rrtstar", "bitstar"] = Field(
        "rrtstar", description="OMPL planner: RRT*, Informed RRT* or BIT* (all asymptotically optimal)")
    time_budget_s: float = Field(0.12, gt=0, le=30, description="Planning time per goal once a solution exists "
                                 "(the planner stops at this time or refine_s after its first solution); "
                                 "these times are CPU time of the planning thread, so a loaded machine does "
                                 "not cut the search short (wall time capped at 20 x max_time_s)")
    refine_s: float = Field(0.03, ge=0, le=30, description="Optimisation time kept after the first solution")
    max_time_s: float = Field(0.5, gt=0, le=60, description="Without any solution at time_budget_s, keep "
                              "searching up to this long before the goal counts as unreachable")
    range_m: float = Field(0.75, gt=0, le=20, description="RRT* / Informed RRT* extension length (BIT* has none)")
    simplify: bool = Field(True, description="Shortcut and smooth the solution (og.PathSimplifier)")
    simplify_s: float = Field(0.03, ge=0, le=10, description="Time for the simplifier (0 = one pass)")
    densify_step_m: float = Field(0.05, gt=0, le=1.0, description="Spacing of the returned path's points")
    unknown_is_free: bool = Field(False, description="Plan through unknown cells (-1) as if they were free")
    occupied_threshold: int = Field(65, ge=1, le=100, description="Occupancy values >= this are obstacles")
    free_threshold: int = Field(25, ge=0, le=99, description="Occupancy values <= this are free; "
                                "between the two thresholds a cell counts as unknown")
    inflation_m: float = Field(0.08, ge=0, le=2.0, description="Margin the planned path keeps beyond the footprint "
                               "radius; the smoothed trajectory may use trajectory.max_deviation_m of it, the "
                               "rest is left for localisation, tracking and map error")
    narrow_inflation_m: float = Field(0.03, gt=0, le=2.0, description="A goal the footprint + inflation_m cannot "
                                      "reach (a gap between furniture or a doorway narrower than that) is planned "
                                      "again keeping only this margin; the trajectory's deviation budget shrinks in "
                                      "the same proportion and the base drives it at narrow_speed_scale of its "
                                      "speed limit. The grounding's nav poses follow the same rule. At or "
                                      "above inflation_m: no narrow passages")
    narrow_speed_scale: float = Field(0.5, gt=0, le=1.0, description="Share of robot.base.linear.velocity a "
                                      "trajectory through a narrow passage may reach")
    max_goals: int = Field(5, ge=1, le=50, description="Goals of a grounding tried (nav pose, then top-k)")
    diff_space: Literal["reeds_shepp", "dubins"] = Field(
        "reeds_shepp", description="Curves for kind: diff (Reeds-Shepp may reverse, Dubins only drives forward)")
    turning_radius_m: float = Field(0.3, gt=0, le=10, description="Minimum turning radius for kind: diff")
    seed: int | None = Field(None, ge=0, description="Seed OMPL's RNG before every plan (None = random)")
    start_escape_m: float = Field(0.3, ge=0, le=3.0, description="A start in collision moves to the nearest "
                                  "valid pose within this distance (0 = refuse)")
    goal_snap_m: float = Field(0.15, ge=0, le=2.0, description="A goal in collision moves to the nearest valid "
                               "pose reachable from the start within this distance (0 = skip the goal)")

    def costmap_kwargs(self) -> dict[str, object]:
        """Keyword arguments of the `Costmap` constructors that this config decides."""
        return {"occupied_threshold": self.occupied_threshold, "free_threshold": self.free_threshold,
                "unknown_is_free": self.unknown_is_free}

    @model_validator(mode="after")
    def _consistent(self) -> "PlannerConfig":
        if self.free_threshold >= self.occupied_threshold:
            raise ValueError("free_threshold must be below occupied_threshold")
        if self.max_time_s < self.time_budget_s:
            raise ValueError("max_time_s must be at least time_budget_s")
        return self

    def narrowed(self) -> "PlannerConfig | None":
        """This config for narrow passages, None when they are off: `inflation_m` = `narrow_inflation_m`, and
        no goal snapping (a goal the full margin could not reach is taken where it stands, not moved closer
        to an obstacle)."""
        if self.narrow_inflation_m >= self.inflation_m:
            return None
        return self.model_copy(update={"inflation_m": self.narrow_inflation_m, "goal_snap_m": 0.0})
