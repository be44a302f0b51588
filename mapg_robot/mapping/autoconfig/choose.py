"""The choice of the mapping front end and its topics from a log's sensors: `choose_sensors`, pure
(the per-front-end planners are in plans.py, the config side in overrides.py).

Rules of `choose_sensors`:
1. The configured front end's inputs (`mapping.odom.scan2d.topics` or `robot.lidars_2d`,
   `robot.lidar_3d.topic`, `robot.camera`) are all in the log: the config is kept as it is, so the
   AI Worker default log and every explicit preset map exactly as without self-configuration.
2. Otherwise the log decides, in this order: 2D LaserScan topics -> `scan2d` (every scan whose frame
   reaches the base frame through /tf_static or the calibration, merged like the AI Worker's two;
   `rate_hz` measured from the header stamps, the pairing tolerance follows it), else PointCloud2
   -> `lidar3d` (the cloud with most points), else a depth Image with a CameraInfo -> `rgbd`.
   Sensors whose samples hold no finite return are used only when nothing else has one (a note).
3. Wheel odometry: the configured topic (`robot.topics.odom`), else the Odometry topic in the log
   (the one whose child frame is the base frame first); none -> a note, the front end then
   registers without a motion prior.
4. Data-implied defaults for the chosen lasers: KISS-ICP's `max_range` and the grid's
   `max_range_m` stay below the lasers' `range_max` (beams at range_max are no-returns, they clear
   space but are not points), capped by the configured values (20 m indoors). Pose-graph and
   loop-closure settings are never touched.
5. A laser frame that reaches no base frame: the calibration's mount is used when it has one;
   otherwise the scan is taken as mounted at the base frame (identity) and a note says so. That is
   exact when the base frame is the laser's own (a log without odometry, CARMEN-style robots with
   the laser at the centre) and a lever-arm error of the mount's offset otherwise, which the
   registration-vs-wheel gates bound; refusing would leave such logs unmappable. With several
   unmounted lasers only one is used (two identity mounts would overlay two views). A depth
   camera without a mount is refused (an optical frame, z forward, is never the base frame).
6. No usable range sensor -> MapgError "topics: /odom (Odometry), /imu (Imu): no range sensor".

Explicit values win. A value counts as set by the user when pydantic recorded it as set along its
whole path (`model_fields_set` of every model from the root down: what the YAML file and the MAPG_*
variables gave `AppConfig.model_validate`), plus what the caller names in `explicit` (`mapg map
--frontend`). Defaults of nested models built with arguments in code (e.g. the 3D lidar's own
KissIcpConfig) are not user values, because their parent field is not in its model's fields set.
User values are never overridden: when the configured front end's topics were set by the user
and are missing, the choice stops with one sentence instead of guessing; a front end the user
named (`--frontend`, `mapping.odom.frontend`) is the only kind considered, its topics filled in.
The chosen config is a new, fully resolved AppConfig (defaults <- YAML <- env <- the choice); the
caller's object is not modified.
"""

from __future__ import annotations

from typing import Any

from mapg_robot.errors import MapgError
from mapg_robot.mapping.autoconfig.choice import SensorChoice
from mapg_robot.mapping.autoconfig.overrides import (
    _deep_merge,
    _merged,
    _put,
    _topic_key,
    configured_inputs,
    explicit_paths,
)
from mapg_robot.mapping.autoconfig.plans import _Planner
from mapg_robot.mapping.autoconfig.sensors import ODOM, RANGE_TYPES, LogSensors


class _Chooser(_Planner):
    """The decision (rules 1, 3 and 6): the configured front end kept, or the best plan of the front ends
    allowed, with the base frame and the wheel odometry."""

    # -- the base frame and the wheel odometry ---------------------------------------------------
    def base_frame(self, apply: bool, overrides: dict) -> str:
        base = self.cfg.robot.frames.base
        frames = self.s.frames()
        if not apply or not frames or base in frames or self.is_set("robot.frames.base"):
            return base
        children = [o.child_frame_id for o in self.s.odometry if o.child_frame_id in frames]
        if children:
            _put(overrides, "robot.frames.base", children[0])
            self.notes.append(f"the log's frames have no '{base}': the base frame is '{children[0]}', the child "
                              f"frame of its odometry")
            return children[0]
        return base

    def odometry(self, apply: bool, base: str, overrides: dict) -> str | None:
        configured = self.cfg.mapping.odom.scan2d.odom_topic or self.cfg.robot.topics.odom
        present = self.s.of_type(ODOM)
        if configured in present:
            return configured
        explicit = self.is_set("robot.topics.odom") or self.is_set("mapping.odom.scan2d.odom_topic")
        if present and apply and not explicit:
            by_child = [o.topic for o in self.s.odometry if o.child_frame_id == base]
            pick = by_child[0] if by_child else present[0]
            _put(overrides, "robot.topics.odom", pick)
            if self.cfg.mapping.odom.scan2d.odom_topic is not None:
                _put(overrides, "mapping.odom.scan2d.odom_topic", None)
            if len(present) > 1:
                self.notes.append(f"several odometry topics ({', '.join(present)}): {pick} is used")
            return pick
        if present:
            why = "set in the config" if explicit else "kept with the configured front end"
            self.notes.append(f"the configured odometry {configured} ({why}) is not in the log, which has "
                              f"{', '.join(present)}: no wheel odometry is used")
        else:
            self.notes.append(f"no wheel odometry (nav_msgs/Odometry) in the log ({configured} is absent): the front "
                              "end registers without a motion prior or wheel deskew")
        return None

    # -- the decision -----------------------------------------------------------------------------
    def run(self) -> SensorChoice:
        cfg, s = self.cfg, self.s
        kind = cfg.mapping.odom.frontend
        wanted = configured_inputs(cfg)
        missing = [t for t, ty in wanted if s.topics.get(t) != ty]
        verb = "is" if len(missing) == 1 else "are"
        if wanted and not missing:
            base = cfg.robot.frames.base
            odom = self.odometry(False, base, {})
            topics = [t for t, _ in wanted]
            for l in s.lasers:
                if l.topic in topics and not l.valid_samples:
                    self.notes.append(f"the first {l.samples} scans on {l.topic} hold no finite return (all inf/NaN)")
            summary = f"auto: configured {kind} on {', '.join(topics)} (all in the log), {_odometry_text(odom)}"
            return SensorChoice(True, kind, topics, odom, cfg, {}, summary, self.notes, sensors=s)
        key = _topic_key(cfg, kind)
        if self.is_set(key):
            what = "input" if len(missing) == 1 else "inputs"
            raise MapgError(f"the configured {kind} {what} {', '.join(missing)} ({key}, set in the config) {verb} not "
                            f"in the log, which has {s.describe_topics()}; remove {key} from the config to let mapg "
                            "choose the sensors")
        overrides: dict[str, Any] = {}
        base = self.base_frame(True, overrides)
        allowed = [kind] if self.is_set("mapping.odom.frontend") else ["scan2d", "lidar3d", "rgbd"]
        plans = []
        for k in allowed:
            if k != kind and self.is_set(_topic_key(cfg, k)):
                continue  # the user's settings of another front end stand; it is not chosen behind them
            plan = {"scan2d": self.plan_scan2d, "lidar3d": self.plan_lidar3d, "rgbd": self.plan_rgbd}[k](base)
            if plan is not None:
                plans.append(plan)
        if not plans:
            if allowed == [kind] and any(ty in RANGE_TYPES for ty in s.topics.values()):
                need = {"scan2d": "LaserScan", "lidar3d": "PointCloud2", "rgbd": "depth Image with a CameraInfo"}[kind]
                raise MapgError(f"topics: {s.describe_topics()}: no {need} for the {kind} front end asked for "
                                "(drop mapping.odom.frontend / --frontend to let mapg choose)")
            if self.unmounted is not None:
                raise MapgError(f"topics: {s.describe_topics()}: {self.unmounted}")
            raise MapgError(f"topics: {s.describe_topics()}: no range sensor")
        plan = next((p for p in plans if p.valid), plans[0])
        self.notes = plan.notes + self.notes
        overrides = _deep_merge(overrides, plan.overrides)
        if self.is_set("mapping.odom.frontend"):
            overrides.get("mapping", {}).get("odom", {}).pop("frontend", None)
        odom = self.odometry(True, base, overrides)
        if plan.kind != "rgbd":
            self.side_camera(plan.kind, base, overrides)
        config = _merged(cfg, overrides)
        summary = (f"auto: {plan.kind} on {plan.text}, {_odometry_text(odom)}; configured {', '.join(missing)} {verb} "
                   "not in the log")
        return SensorChoice(False, plan.kind, plan.topics, odom, config, overrides, summary, self.notes,
                            assumed_mounts=plan.assumed, sensors=s)


def _odometry_text(odom: str | None) -> str:
    return f"wheel odometry {odom}" if odom else "no wheel odometry"


def choose_sensors(sensors: LogSensors, cfg: Any, *, explicit: set[str] | None = None,
                   calibration: Any = None) -> SensorChoice:
    """Pick the front end and its topics for `sensors` (see the module docstring); pure.

    `explicit`: the dotted config paths the user set (default: `explicit_paths(cfg)`; a CLI adds
    its own options, e.g. 'mapping.odom.frontend' for --frontend). `calibration`: the robot's
    (mounts of frames the log's /tf_static lacks). MapgError when nothing can be mapped."""
    explicit = explicit_paths(cfg) if explicit is None else set(explicit)
    return _Chooser(sensors, cfg, explicit, calibration).run()
