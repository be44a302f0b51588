"""Settings of the whole MAPG grounding pipeline (`mapg ground`, `Grounder`).

`GroundingConfig` aggregates the agents' own configs (orchestrator, grounding_agent, spatial)
with the Verifier's thresholds and the map-source options. In a YAML config these are
top-level sections of the same names; `load_grounding_config` reads them (through `AppConfig`
when it carries them, otherwise straight from the YAML and the MAPG_<SECTION>__* environment)
and takes the base footprint radius from `robot.base.footprint_radius` unless `spatial` sets it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mapg_robot.config.grounding_agent import GroundingAgentConfig
from mapg_robot.config.motion import PlannerConfig
from mapg_robot.config.orchestrator import OrchestratorConfig
from mapg_robot.config.spatial import SpatialConfig

SECTIONS = ("orchestrator", "grounding_agent", "spatial", "verifier", "map_source", "planner")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class VerifierConfig(_Strict):
    """When a grounding counts as confident, satisfied and reachable, and how it retries."""

    # ---- anchor confidence (the Grounding Agent's belief B(o))
    min_top_prob: float = Field(0.6, ge=0, le=1, description="Best candidate's probability needed to pick it")
    min_margin: float = Field(0.3, ge=0, le=1, description="p1 - p2 needed to pick the best candidate")
    max_normalized_entropy: float = Field(0.8, ge=0, le=1, description="Entropy / log(#candidates) allowed")
    plausible_prob: float = Field(0.05, ge=0, le=1, description="Candidates at least this likely are listed")
    same_place_m: float = Field(0.5, ge=0, le=10, description="Candidates this close to the best count as one")
    relation_min: float = Field(0.05, ge=0, le=1, description="Relational-modifier score below which it fails")
    attribute_min: float = Field(0.2, ge=0, le=1, description="Attribute score below which it fails")
    # ---- the goal
    min_free_mass: float = Field(0.02, ge=0, le=1, description="Share of the kernels' mass in free space")
    metric_tol_m: float = Field(0.25, ge=0, le=10, description="|distance - d0| allowed (m) ...")
    metric_tol_frac: float = Field(0.15, ge=0, le=1, description="... or this fraction of d0, if larger")
    direction_tol_deg: float = Field(30.0, ge=0, le=180, description="Angle from the predicate's direction allowed")
    max_nav_distance_m: float = Field(3.0, gt=0, le=100, description="Farthest a nav pose may be from the goal")
    hedged_tol_factor: float = Field(2.0, ge=1, le=10, description="Tolerances times this for 'about', 'roughly'")
    # ---- retries and questions
    ask_on_frame_ambiguity: bool = Field(False, description="Ask when intrinsic and relative readings differ > "
                                         "spatial.ambiguity_deg and the command does not decide")
    max_retries: int = Field(4, ge=0, le=20, description="Corrective retries per command")
    retry_budget_ms: float = Field(250.0, gt=0, le=60000, description="No new retry once the densities took this long")
    wider_sigma_factor: float = Field(2.0, gt=1, le=10, description="Retry: metric / near sigmas times this")
    retry_min_prob: float = Field(0.05, ge=0, le=1, description="Next anchor hypothesis: only this likely or more")
    max_options: int = Field(4, ge=2, le=10, description="Candidates named in a clarification question")
    landmark_max_m: float = Field(2.5, gt=0, le=50, description="Farthest landmark used to tell candidates apart")


class MapSourceConfig(_Strict):
    """How `--map PATH` is read and its free space built."""

    hydra_up_axis: Literal["auto", "y", "z"] = Field("auto", description="Hydra JSON up axis (auto: guessed, else z)")
    rooms_margin_m: float | None = Field(
        0.25, ge=0, le=5, description="With an occupancy grid and rooms, free space is kept only within this "
        "distance of a room (drops free cells outside the building; room outlines stop at the walls, so a "
        "margin under half a wall + a cell cuts doorways); null keeps the grid as it is")
    open_margin_m: float = Field(1.0, gt=0, le=10, description="Without occupancy (Hydra): free space = within "
                                 "this distance of a room or an object, outside object footprints")


class GroundingConfig(_Strict):
    orchestrator: OrchestratorConfig = OrchestratorConfig()
    grounding_agent: GroundingAgentConfig = GroundingAgentConfig()
    spatial: SpatialConfig = SpatialConfig()
    verifier: VerifierConfig = VerifierConfig()
    map_source: MapSourceConfig = MapSourceConfig()
    # The planner's margins: nav poses keep the clearance the planner will require of them.
    planner: PlannerConfig = PlannerConfig()

    @property
    def footprint_radius(self) -> float:
        return self.spatial.footprint_radius

    @classmethod
    def from_sections(cls, data: Mapping[str, Any], robot_footprint: float | None = None) -> "GroundingConfig":
        """From a mapping of top-level config sections (other sections are ignored)."""
        picked = {k: data[k] for k in SECTIONS if isinstance(data.get(k), Mapping)}
        if robot_footprint is not None and "footprint_radius" not in picked.get("spatial", {}):
            picked["spatial"] = {**picked.get("spatial", {}), "footprint_radius": float(robot_footprint)}
        return cls.model_validate(picked)

    @classmethod
    def from_app(cls, app: Any) -> "GroundingConfig":
        """From a resolved AppConfig that carries (some of) the sections."""
        data = {k: getattr(app, k).model_dump(exclude_unset=True) for k in SECTIONS if hasattr(app, k)}
        return cls.from_sections(data, _robot_footprint(app))


def _robot_footprint(app: Any) -> float | None:
    """robot.base.footprint_radius of an AppConfig (None when it has none)."""
    base = getattr(getattr(app, "robot", None), "base", None)
    r = getattr(base, "footprint_radius", None)
    return None if r is None else float(r)


def _read_yaml(path: str | Path) -> dict[str, Any]:
    import yaml

    from mapg_robot.errors import ConfigError

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {p} does not exist" if not p.exists() else f"config path {p} is not a file")
    try:
        loaded = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        raise ConfigError(f"config file {p} cannot be read as UTF-8 text") from None
    except yaml.YAMLError:
        raise ConfigError(f"config file {p} is not valid YAML") from None
    if loaded is not None and not isinstance(loaded, dict):
        raise ConfigError(f"config file {p} must hold a mapping of sections (robot, bus, ...)")
    return loaded or {}


def load_grounding_config(path: str | Path | None = None, environ: Mapping[str, str] | None = None
                          ) -> GroundingConfig:
    """The grounding settings of a YAML config (None: defaults), MAPG_* environment applied; ConfigError."""
    from mapg_robot.config.app import AppConfig, _deep_merge, _explain, env_overrides, load_config
    from mapg_robot.errors import ConfigError

    env = os.environ if environ is None else environ
    if all(k in AppConfig.model_fields for k in SECTIONS):
        return GroundingConfig.from_app(load_config(path, env))
    # AppConfig does not carry (all) the sections yet: split them off before validating the rest.
    data = _deep_merge(_read_yaml(path) if path is not None else {}, env_overrides(env))
    where = f" in {path}" if path else ""
    for k in SECTIONS:
        if k in data and data[k] is not None and not isinstance(data[k], Mapping):
            raise ConfigError(f"invalid config: '{k}' must be a mapping of settings{where}")
    try:
        app = AppConfig.model_validate({k: v for k, v in data.items() if k not in SECTIONS})
    except ValidationError as exc:
        raise ConfigError(_explain(exc, where)) from None
    mine = {k: data[k] for k in SECTIONS if isinstance(data.get(k), Mapping)}
    for k in SECTIONS:  # sections AppConfig already validated win over the raw YAML
        if k in AppConfig.model_fields and k not in mine:
            mine[k] = getattr(app, k).model_dump()
    try:
        return GroundingConfig.from_sections(mine, _robot_footprint(app))
    except ValidationError as exc:
        raise ConfigError(_explain(exc, where)) from None
