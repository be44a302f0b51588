"""Footprint and limits from a Nav2 params file (`navigation.yaml`), and how ours differ from them.

    lim = load_nav2_params("../shared/data/ai_worker/ffw_navigation/config/navigation.yaml")
    for sentence in compare(cfg, lim): print(sentence)
    print(overlay_yaml(lim))          # `mapg config from-nav2 PATH`: a -c overlay with Nav2's values

Read as Nav2 (Jazzy) reads its parameters: `<node>: ros__parameters: ...` (costmaps one level deeper,
`local_costmap: local_costmap: ros__parameters`):
- footprint: each costmap's `footprint` polygon (a string "[[x, y], ...]"; its circumscribed radius)
  or `robot_radius`; the global costmap's wins for the planner, both are reported;
- inflation: each costmap's `inflation_layer` plugin (`inflation_radius`, `cost_scaling_factor`);
- velocity and acceleration limits: `velocity_smoother` `max_velocity` / `max_accel` ([x, y, theta],
  the last clamp before the base), else the controller plugin's own (RPP `desired_linear_vel`,
  `rotate_to_heading_angular_vel`, `max_angular_accel`; DWB `max_vel_x/y/theta`, `acc_lim_x/y/theta`;
  MPPI `vx_max`, `vy_max`, `wz_max`).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mapg_robot.errors import ConfigError


@dataclass
class Nav2Limits:
    path: str
    footprint_radius_m: dict[str, float] = field(default_factory=dict)  # costmap -> radius
    footprint_source: dict[str, str] = field(default_factory=dict)
    inflation_radius_m: dict[str, float] = field(default_factory=dict)
    cost_scaling_factor: dict[str, float] = field(default_factory=dict)
    max_velocity: tuple[float, float, float] | None = None  # x, y, theta
    max_accel: tuple[float, float, float] | None = None
    limits_source: str = ""
    controller: dict[str, Any] = field(default_factory=dict)
    frames: dict[str, str] = field(default_factory=dict)  # global_frame, robot_base_frame, odom_topic, local frame
    scan_topics: list[str] = field(default_factory=list)

    @property
    def footprint(self) -> float | None:
        return self.footprint_radius_m.get("global_costmap", self.footprint_radius_m.get("local_costmap"))


def _params(doc: dict[str, Any], *path: str) -> dict[str, Any]:
    node: Any = doc
    for p in path:
        node = node.get(p) if isinstance(node, dict) else None
    params = node.get("ros__parameters") if isinstance(node, dict) else None
    return params if isinstance(params, dict) else {}


def _radius(costmap: dict[str, Any], where: str) -> tuple[float, str] | None:
    fp = costmap.get("footprint")
    if fp not in (None, "", "[]"):
        try:
            pts = ast.literal_eval(fp) if isinstance(fp, str) else fp
            return max(math.hypot(float(x), float(y)) for x, y in pts), "footprint polygon"
        except (ValueError, SyntaxError, TypeError) as exc:
            raise ConfigError(f"the {where} footprint {fp!r} is not a list of [x, y] points") from exc
    if "robot_radius" in costmap:
        return float(costmap["robot_radius"]), "robot_radius"
    return None


def _triple(v: Any, what: str, path: str) -> tuple[float, float, float]:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ConfigError(f"velocity_smoother {what} in {path} is not [x, y, theta] (got {v!r})")
    return tuple(float(x) for x in v)  # type: ignore[return-value]


def load_nav2_params(path: str | Path) -> Nav2Limits:
    """The footprint, inflation and limits of a Nav2 params YAML; ConfigError (one sentence) otherwise."""
    import yaml

    p = Path(path)
    try:
        doc = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read the Nav2 params file {p}: {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"the Nav2 params file {p} is not valid YAML: {str(exc).splitlines()[0]}") from exc
    if not isinstance(doc, dict) or not any(isinstance(v, dict) for v in doc.values()):
        raise ConfigError(f"{p} holds no Nav2 node parameters (<node>: ros__parameters: ...)")
    lim = Nav2Limits(str(p))
    for cm in ("local_costmap", "global_costmap"):
        c = _params(doc, cm, cm) or _params(doc, cm)
        if not c:
            continue
        r = _radius(c, cm)
        if r is not None:
            lim.footprint_radius_m[cm], lim.footprint_source[cm] = r
        for name in c.get("plugins") or []:
            layer = c.get(name) or {}
            if isinstance(layer, dict) and str(layer.get("plugin", "")).endswith("InflationLayer"):
                lim.inflation_radius_m[cm] = float(layer.get("inflation_radius", 0.55))  # Nav2's default
                lim.cost_scaling_factor[cm] = float(layer.get("cost_scaling_factor", 10.0))
            if isinstance(layer, dict) and str(layer.get("plugin", "")).endswith("ObstacleLayer"):
                for src in str(layer.get("observation_sources", "")).split():
                    t = (layer.get(src) or {}).get("topic")
                    if t and t not in lim.scan_topics:
                        lim.scan_topics.append(t)
        if cm == "local_costmap" and c.get("global_frame"):
            lim.frames["local_frame"] = str(c["global_frame"])
    bt = _params(doc, "bt_navigator")
    for k in ("global_frame", "robot_base_frame", "odom_topic"):
        if bt.get(k):
            lim.frames[k] = str(bt[k])
    ctrl = _params(doc, "controller_server")
    plugin = next(iter(ctrl.get("controller_plugins") or []), None)
    lim.controller = dict(ctrl.get(plugin) or {}) if plugin else {}
    vs = _params(doc, "velocity_smoother")
    if "max_velocity" in vs:
        lim.max_velocity = _triple(vs["max_velocity"], "max_velocity", str(p))
        lim.max_accel = _triple(vs.get("max_accel", [2.5, 0.0, 3.2]), "max_accel", str(p))
        lim.limits_source = "velocity_smoother"
    elif lim.controller:
        c = lim.controller
        vx = c.get("max_vel_x", c.get("vx_max", c.get("desired_linear_vel")))
        vy = c.get("max_vel_y", c.get("vy_max", 0.0))
        wz = c.get("max_vel_theta", c.get("wz_max", c.get("rotate_to_heading_angular_vel")))
        ax, ay, aw = c.get("acc_lim_x"), c.get("acc_lim_y", 0.0), c.get("acc_lim_theta", c.get("max_angular_accel"))
        if vx is not None and wz is not None:
            lim.max_velocity = (float(vx), float(vy), float(wz))
        if ax is not None and aw is not None:
            lim.max_accel = (float(ax), float(ay), float(aw))
        lim.limits_source = f"controller_server {plugin} ({c.get('plugin', '?')})"
    return lim


def _grouped(by_costmap: dict[str, Any]) -> list[tuple[Any, str]]:
    """[(value, 'global_costmap and local_costmap'), ...]: costmaps that agree, named once."""
    groups: dict[Any, list[str]] = {}
    for cm, v in sorted(by_costmap.items()):
        groups.setdefault(v, []).append(cm)
    return [(v, " and ".join(cms)) for v, cms in groups.items()]


def _differ(a: float, b: float, tol: float = 1e-6) -> bool:
    return abs(a - b) > tol


def compare(cfg: Any, lim: Nav2Limits) -> list[str]:
    """One sentence per difference between our config and the Nav2 params (empty: they agree)."""
    out: list[str] = []
    base, src = cfg.robot.base, Path(lim.path).name
    for (r, how), cms in _grouped({cm: (r, lim.footprint_source[cm]) for cm, r in lim.footprint_radius_m.items()}):
        if _differ(r, base.footprint_radius):
            out.append(f"footprint: ours is a {base.footprint_radius:.2f} m radius (robot.base.footprint_radius), "
                       f"Nav2's {cms} use {how} {r:.2f} m ({src})")
    keep = base.footprint_radius + cfg.planner.inflation_m
    for (infl, k), cms in _grouped({cm: (v, lim.cost_scaling_factor[cm]) for cm, v in lim.inflation_radius_m.items()}):
        if _differ(infl, keep):
            out.append(f"inflation: our planner keeps {keep:.2f} m from obstacles (footprint + planner.inflation_m "
                       f"{cfg.planner.inflation_m:.2f} m, a hard limit; "
                       f"{base.footprint_radius + min(cfg.planner.narrow_inflation_m, cfg.planner.inflation_m):.2f} m "
                       f"in narrow passages, at reduced speed), Nav2's {cms} inflate to {infl:.2f} m with "
                       f"cost_scaling_factor {k:g} (a cost that decays, lethal only inside the footprint)")
    if lim.max_velocity is not None:
        vx, vy, wz = lim.max_velocity
        lin, ang = base.linear, base.angular
        if _differ(vx, lin.velocity):
            out.append(f"max linear velocity: ours {lin.velocity:g} m/s (robot.base.linear.velocity), "
                       f"Nav2's {lim.limits_source} {vx:g} m/s along x")
        if base.kind == "swerve" and vy < lin.velocity - 1e-6:
            out.append(f"lateral velocity: our swerve base plans sideways motion up to {lin.velocity:g} m/s, "
                       f"Nav2's {lim.limits_source} allows {vy:g} m/s along y (it drives the base like a "
                       f"differential one)")
        if _differ(wz, ang.velocity):
            out.append(f"max angular velocity: ours {ang.velocity:g} rad/s (robot.base.angular.velocity), "
                       f"Nav2's {lim.limits_source} {wz:g} rad/s")
    if lim.max_accel is not None:
        ax, _ay, aw = lim.max_accel
        if _differ(ax, base.linear.acceleration):
            out.append(f"max linear acceleration: ours {base.linear.acceleration:g} m/s^2, Nav2's "
                       f"{lim.limits_source} {ax:g} m/s^2")
        if _differ(aw, base.angular.acceleration):
            out.append(f"max angular acceleration: ours {base.angular.acceleration:g} rad/s^2, Nav2's "
                       f"{lim.limits_source} {aw:g} rad/s^2")
    c = lim.controller
    if "rotate_to_heading_angular_vel" in c and _differ(float(c["rotate_to_heading_angular_vel"]), base.angular.velocity):
        w = float(c["rotate_to_heading_angular_vel"])
        capped = (f"; its velocity smoother caps that at {lim.max_velocity[2]:g} rad/s"
                  if lim.max_velocity is not None and lim.max_velocity[2] < w else "")
        out.append(f"rotation in place: Nav2's controller turns at {w:g} rad/s (rotate_to_heading_angular_vel), "
                   f"ours at most {base.angular.velocity:g} rad/s{capped}")
    f = cfg.robot.frames
    for key, ours, name in (("global_frame", f.map, "robot.frames.map"), ("robot_base_frame", f.base, "robot.frames.base"),
                            ("local_frame", f.odom, "robot.frames.odom"), ("odom_topic", cfg.robot.topics.odom,
                                                                           "robot.topics.odom")):
        theirs = lim.frames.get(key)
        if theirs is not None and theirs.lstrip("/") != ours.lstrip("/"):
            out.append(f"{key}: ours '{ours}' ({name}), Nav2's '{theirs}'")
    for t in lim.scan_topics:
        if t.lstrip("/") != cfg.robot.topics.scan.lstrip("/"):
            out.append(f"obstacle source: Nav2's costmaps read '{t}', ours names the merged scan "
                       f"'{cfg.robot.topics.scan}' (robot.topics.scan)")
    return out


def overlay_yaml(lim: Nav2Limits, cfg: Any = None) -> str:
    """A config overlay (`-c`) with Nav2's footprint and limits; jerk and our planner margin stay ours."""
    import yaml

    base: dict[str, Any] = {}
    if lim.footprint is not None:
        base["footprint_radius"] = round(lim.footprint, 4)
    if lim.max_velocity is not None:
        base["linear"] = {"velocity": lim.max_velocity[0]}
        base["angular"] = {"velocity": lim.max_velocity[2]}
    if lim.max_accel is not None:
        base.setdefault("linear", {})["acceleration"] = lim.max_accel[0]
        base.setdefault("angular", {})["acceleration"] = lim.max_accel[2]
    if cfg is not None:  # a complete axis (jerk has no Nav2 counterpart: ours)
        for axis in ("linear", "angular"):
            if axis in base:
                base[axis] = {**getattr(cfg.robot.base, axis).model_dump(), **base[axis]}
    head = (f"# robot.base from {lim.path} ({lim.limits_source or 'no limits found'}); merge into your config.\n"
            f"# Jerk and planner.inflation_m have no Nav2 counterpart and stay ours.\n")
    return head + yaml.safe_dump({"robot": {"base": base}}, sort_keys=False)
