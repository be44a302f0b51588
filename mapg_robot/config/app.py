"""The resolved application config: defaults in code, overridden by YAML, then by environment.

Environment overrides use `MAPG_<SECTION>__<KEY>[__<KEY>...]=<yaml value>`, for example
`MAPG_BUS__DOMAIN_ID=30` or `MAPG_BUS__CONNECT='["tcp/10.0.0.2:7447"]'`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from mapg_robot.config import strict_yaml, value_checks
from mapg_robot.config.bus import BusConfig
from mapg_robot.config.collision import CollisionMonitorConfig
from mapg_robot.config.compress import CompressConfig, check_full_rate
from mapg_robot.config.console import ConsoleConfig
from mapg_robot.config.speech import SpeechConfig
from mapg_robot.config.grounding import MapSourceConfig, VerifierConfig
from mapg_robot.config.grounding_agent import GroundingAgentConfig
from mapg_robot.config.orchestrator import OrchestratorConfig
from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.config.mapping import MappingConfig
from mapg_robot.config.nodes import ControlNodeConfig, GroundingNodeConfig, MappingNodeConfig, PlannerNodeConfig
from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.nav2 import Nav2Config
from mapg_robot.config.robot import RobotConfig
from mapg_robot.config.sim import SimConfig
from mapg_robot.config.trajectory import ControlConfig, TrajectoryConfig, check_deviation_budget
from mapg_robot.errors import ConfigError

ENV_PREFIX = "MAPG_"


class ReplayConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    rate: float = Field(1.0, gt=0, le=1000, description="Playback speed factor (1 = recorded pacing)")
    publish_clock: bool = True
    clock_hz: float = Field(100.0, gt=0, le=1000)


class AppConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot: RobotConfig = RobotConfig()
    bus: BusConfig = BusConfig()
    replay: ReplayConfig = ReplayConfig()
    sim: SimConfig = SimConfig()
    mapping: MappingConfig = MappingConfig()
    mapping_node: MappingNodeConfig = MappingNodeConfig()
    grounding_node: GroundingNodeConfig = GroundingNodeConfig()
    planner_node: PlannerNodeConfig = PlannerNodeConfig()
    control_node: ControlNodeConfig = ControlNodeConfig()
    nav2: Nav2Config = Nav2Config()
    orchestrator: OrchestratorConfig = OrchestratorConfig()
    grounding_agent: GroundingAgentConfig = GroundingAgentConfig()
    spatial: SpatialConfig = SpatialConfig()
    verifier: VerifierConfig = VerifierConfig()
    map_source: MapSourceConfig = MapSourceConfig()
    planner: PlannerConfig = PlannerConfig()
    trajectory: TrajectoryConfig = TrajectoryConfig()
    control: ControlConfig = ControlConfig()
    collision_monitor: CollisionMonitorConfig = CollisionMonitorConfig()
    console: ConsoleConfig = ConsoleConfig()
    speech: SpeechConfig = SpeechConfig()
    compress: CompressConfig = CompressConfig()

    @model_validator(mode="after")
    def _cross_sections(self) -> "AppConfig":
        check_deviation_budget(self.trajectory, self.planner)
        check_sensors_for_frontend(self)
        check_full_rate(self)
        sync_namespace(self)
        if not self.control_node.deadline_hard_s < self.robot.base.cmd_timeout_s:
            raise ValueError(f"control_node.deadline_hard_s ({self.control_node.deadline_hard_s:g} s) must be below "
                             f"robot.base.cmd_timeout_s ({self.robot.base.cmd_timeout_s:g} s): the base's own stop "
                             "is the backstop of a late control loop")
        return self


def sync_namespace(cfg: "AppConfig") -> None:
    """robot.namespace and bus.namespace name one thing: either sets both; two different ones are an error."""
    r, b = cfg.robot.namespace, cfg.bus.namespace
    if r != "/" and b != "/" and r != b:
        raise ValueError(f"robot.namespace ({r}) and bus.namespace ({b}) differ: set robot.namespace only")
    ns = r if r != "/" else b
    cfg.robot.namespace = cfg.bus.namespace = ns


def check_sensors_for_frontend(cfg: "AppConfig") -> None:
    """The configured front end has its sensor, unless the mapping node picks them from the bus."""
    odom = cfg.mapping.odom
    if cfg.mapping_node.auto_sensors:
        return
    if odom.frontend == "scan2d" and not odom.scan2d.topics and not cfg.robot.lidars_2d:
        raise ValueError("the scan2d front end needs a LaserScan topic: robot.lidars_2d and "
                         "mapping.odom.scan2d.topics are both empty (and mapping_node.auto_sensors is off)")
    if odom.frontend == "lidar3d" and cfg.robot.lidar_3d is None:
        raise ValueError("the lidar3d front end needs robot.lidar_3d (and mapping_node.auto_sensors is off)")
    if odom.frontend == "rgbd" and cfg.robot.camera is None:
        raise ValueError("the rgbd front end needs robot.camera (and mapping_node.auto_sensors is off)")


def _deep_merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def env_overrides(environ: Mapping[str, str]) -> dict[str, Any]:
    """Nested dict from MAPG_A__B=value variables (values parsed as YAML scalars/lists)."""
    tree: dict[str, Any] = {}
    for name, raw in sorted(environ.items()):
        if not name.startswith(ENV_PREFIX) or "__" not in name:
            continue
        keys = [k.lower() for k in name[len(ENV_PREFIX):].split("__")]
        if not all(keys):
            raise ConfigError(f"environment variable {name} is not of the form MAPG_<SECTION>__<KEY>")
        try:
            value = yaml.safe_load(raw) if raw != "" else ""
        except yaml.YAMLError:
            raise ConfigError(f"environment variable {name} is not a valid YAML value") from None
        node = tree
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(f"environment variable {name} conflicts with another override")
        node[keys[-1]] = value
    return tree


def _explain(exc: ValidationError, source: str) -> str:
    err = exc.errors()[0]
    key = ".".join(str(p) for p in err["loc"] if not str(p).startswith("function-after"))
    msg = err["msg"]
    if msg.startswith("Input should"):
        msg = msg[len("Input "):]
    if err["type"] == "extra_forbidden":
        msg = "is not a known setting"
    elif "input" in err and not isinstance(err["input"], (dict, list)):
        msg = f"{msg[0].lower()}{msg[1:]} (got {err['input']!r})"
    if not key:  # a check across sections states the keys itself
        return f"invalid config: {msg.removeprefix('Value error, ')}{source}"
    return f"invalid config: '{key}' {msg}{source}"


def load_config(path: str | Path | None = None, environ: Mapping[str, str] | None = None) -> AppConfig:
    """Resolve the config; raises ConfigError naming the offending key in one sentence."""
    data: dict[str, Any] = {}
    source = ""
    if path is not None:
        p = Path(path)
        source = f" in {p}"
        if not p.exists():
            raise ConfigError(f"config file {p} does not exist")
        if not p.is_file():
            raise ConfigError(f"config path {p} is not a file")
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"config file {p} cannot be read as UTF-8 text ({exc.__class__.__name__})") from None
        try:
            loaded = strict_yaml.load(text)
        except ValueError as exc:
            raise ConfigError(f"config file {p} is not usable: {exc}") from None
        except yaml.YAMLError as exc:
            line = getattr(getattr(exc, "problem_mark", None), "line", None)
            where = f" at line {line + 1}" if line is not None else ""
            raise ConfigError(f"config file {p} is not valid YAML{where}") from None
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError(f"config file {p} must hold a mapping of sections (robot, bus, ...)")
        data = loaded or {}
    env = env_overrides(os.environ if environ is None else environ)
    if env:
        data = _deep_merge(data, env)
        source += " (with MAPG_* environment overrides)" if source else " (MAPG_* environment overrides)"
    try:
        cfg = AppConfig.model_validate(data)
        value_checks.check(cfg, data)
    except ValidationError as exc:
        raise ConfigError(_explain(exc, source)) from None
    except ValueError as exc:
        raise ConfigError(f"invalid config: {exc}{source}") from None
    return cfg


def dump_config(cfg: AppConfig) -> str:
    """The resolved config as YAML (what gets written next to every output)."""
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False)


def write_resolved_config(cfg: AppConfig, directory: str | Path, name: str = "config.resolved.yaml") -> Path:
    """Write the resolved config atomically next to an output."""
    from mapg_robot.fsutil import atomic_write_text

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(d / name, dump_config(cfg))
