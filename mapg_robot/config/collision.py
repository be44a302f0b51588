"""The collision monitor (`collision_monitor` section): zones around the base and the sensors that fill them.

Between the trajectory follower and the base (drivers/monitored_base.py), independent of the map:
the latest points of every source, in base_link, are checked against each zone at every command
(mapg_robot/safety/). Modelled on Nav2's collision_monitor: `stop` zeroes the command, `slowdown`
scales it by `slowdown_ratio`, `approach` projects the zone (the footprint, padded) along the commanded
twist for `time_before_collision_s` and scales the command so the first contact stays that far ahead
in time. A zone is a polygon (`points`, m in base_link) or a circle about base_link (`radius`); with
`frame: travel` its +x axis is turned to the commanded planar velocity (a holonomic base drives any
way; a zone that does not translate is inactive). The defaults are sized from the AI Worker's
footprint (`robot.base.footprint_radius` 0.44 m); a robot with another footprint sets its own zones.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from mapg_robot.config.robot import BaseConfig, CameraConfig

_R = BaseConfig().footprint_radius  # the AI Worker's Nav2 footprint radius (m)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _bad(message: str) -> PydanticCustomError:
    """A validation error that reads as one sentence (no 'Value error,' prefix)."""
    return PydanticCustomError("collision_monitor", message)


class CollisionPolygonConfig(_Strict):
    """One zone of the collision monitor (Nav2: a polygon with its action_type)."""

    name: str = Field(min_length=1)
    action: Literal["stop", "slowdown", "approach"]
    enabled: bool = True
    points: list[tuple[float, float]] | None = Field(None, description="Polygon corners (x, y) in m, base_link "
                                                     "(or the travel frame); >= 3")
    radius: float | None = Field(None, gt=0, le=10, description="A circle about base_link (m) instead of points")
    frame: Literal["base_link", "travel"] = Field("base_link", description="travel: +x turned to the commanded "
                                                  "planar velocity (inactive while the base does not translate)")
    min_points: int = Field(3, ge=1, le=1000, description="Points needed inside before the zone acts (noise)")
    slowdown_ratio: float = Field(0.5, gt=0, lt=1, description="slowdown: the command is multiplied by this")
    time_before_collision_s: float = Field(1.2, gt=0, le=10, description="approach: keep the first contact at "
                                           "least this far ahead in time")
    simulation_time_step_s: float = Field(0.02, gt=0, le=1, description="approach: projection step")
    inside_tolerance_m: float = Field(0.005, ge=0, le=0.5, description="approach: a point already inside the "
                                      "zone counts only once the motion brings it this much closer to base_link "
                                      "(so the base can always drive away or along)")

    @model_validator(mode="after")
    def _shape(self) -> "CollisionPolygonConfig":
        if (self.points is None) == (self.radius is None):
            raise _bad(f"polygon '{self.name}' needs either points or radius, not both or neither")
        if self.points is not None and len(self.points) < 3:
            raise _bad(f"polygon '{self.name}' needs at least 3 points")
        if self.action == "approach" and self.frame != "base_link":
            raise _bad(f"approach polygon '{self.name}' is the footprint projected along the twist: "
                       "its frame is base_link")
        return self


class CollisionSourceConfig(_Strict):
    """A sensor whose latest points fill the zones. Its frame comes from the message header and the
    robot's calibration (calibration/<robot.id>.yaml, as the mapping uses it)."""

    name: str = Field(min_length=1)
    type: Literal["scan", "depth"] = Field(description="scan: sensor_msgs/LaserScan; depth: a depth Image + "
                                           "its CameraInfo")
    topic: str = Field(min_length=1)
    info_topic: str | None = Field(None, description="depth: the CameraInfo topic")
    enabled: bool = True
    timeout_s: float = Field(0.5, gt=0, le=30, description="No sample for this long -> stop (a quiet sensor stops "
                             "the base)")
    min_height_m: float = Field(0.10, ge=-1, le=5, description="depth: points below floor + this are floor")
    max_height_m: float = Field(1.8, gt=0, le=5, description="depth: points above this are above the robot")
    max_range_m: float = Field(3.0, gt=0, le=50, description="depth: farther returns are dropped (noise)")
    target_points: int = Field(2000, ge=50, le=100_000, description="depth: pixels sampled (a regular stride)")

    @model_validator(mode="after")
    def _depth(self) -> "CollisionSourceConfig":
        if self.type == "depth" and not self.info_topic:
            raise _bad(f"depth source '{self.name}' needs an info_topic (its CameraInfo)")
        if not self.min_height_m < self.max_height_m:
            raise _bad(f"source '{self.name}': min_height_m must be below max_height_m")
        return self


def _travel_box(length_beyond_m: float, half_width_m: float) -> list[tuple[float, float]]:
    x = _R + length_beyond_m
    return [(0.0, -half_width_m), (x, -half_width_m), (x, half_width_m), (0.0, half_width_m)]


def default_polygons() -> list[CollisionPolygonConfig]:
    """stop: 8 cm ahead of the footprint along the travel direction, as wide as the footprint (what
    the base would hit); slowdown: 40 cm ahead, 10 cm wider each side, half speed; approach: the
    footprint + 2 cm, 1.2 s (a trajectory through a narrow passage keeps footprint + 3 cm - 1 cm of
    deviation, `trajectory.narrow_max_deviation_m`, so it stays outside and passable)."""
    return [CollisionPolygonConfig(name="stop", action="stop", frame="travel", points=_travel_box(0.08, _R)),
            CollisionPolygonConfig(name="slowdown", action="slowdown", frame="travel", slowdown_ratio=0.5,
                                points=_travel_box(0.40, _R + 0.10)),
            CollisionPolygonConfig(name="approach", action="approach", radius=round(_R + 0.02, 4),
                                time_before_collision_s=1.2)]


def default_sources() -> list[CollisionSourceConfig]:
    cam = CameraConfig()
    return [CollisionSourceConfig(name="scan_left", type="scan", topic="/scan_left"),
            CollisionSourceConfig(name="scan_right", type="scan", topic="/scan_right"),
            CollisionSourceConfig(name="head_depth", type="depth", topic=cam.depth_topic, info_topic=cam.info_topic,
                                  timeout_s=1.5)]


class CollisionMonitorConfig(_Strict):
    """See the module docstring."""

    enabled: bool = Field(False, description="Run the monitor between the follower and the base (configs/"
                          "ai_worker.yaml turns it on; off in code: a control node without sensors would never move)")
    footprint_radius_m: float | None = Field(None, gt=0, le=5, description="Points inside this circle are the "
                                             "robot's own body and ignored; null = robot.base.footprint_radius")
    polygons: list[CollisionPolygonConfig] = Field(default_factory=default_polygons)
    sources: list[CollisionSourceConfig] = Field(default_factory=default_sources)
    motion_compensation: bool = Field(True, description="Carry each source's points from their stamp to now "
                                      "with the last command sent")
    clock_tolerance_s: float = Field(0.5, gt=0, le=60, description="Header stamps within this of the wall clock "
                                     "date the points; otherwise the receipt time does (a replayed log)")
    joint_states: Literal["auto", "on", "off"] = Field(
        "auto", description="A source on a moving joint (the head camera) from the URDF at the newest /joint_states: "
        "on = required (no or stale joint states: its samples are not used); auto = the calibrated reference pose "
        "until the first JointState with its joints, required from then on; off = always the calibrated pose")
    joint_states_topic: str = Field("/joint_states", min_length=1, description="Where those joint positions come from")
    joint_state_max_age_s: float = Field(0.2, gt=0, le=10, description="A sample of a source on a moving joint is "
                                         "not used when its joints' newest positions are further than this from it")

    @model_validator(mode="after")
    def _unique(self) -> "CollisionMonitorConfig":
        for what, items in (("polygon", self.polygons), ("source", self.sources)):
            names = [i.name for i in items]
            dup = next((n for n in names if names.count(n) > 1), None)
            if dup is not None:
                raise _bad(f"two collision monitor {what}s are named '{dup}'")
        if self.enabled and not any(s.enabled for s in self.sources):
            raise _bad("the collision monitor is enabled but has no enabled source")
        return self
