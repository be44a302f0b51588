"""The config side of the choice: the values the user set (`explicit_paths`), what the configured
front end reads (`configured_inputs`) and the key that holds it (`_topic_key`), and the choice's
overrides built (`_put`) and merged into a new, validated config (`_merged`). What counts as set by
the user, and that it is never overridden: choose.py ("Explicit values win")."""

from __future__ import annotations

from typing import Any

from mapg_robot.errors import ConfigError
from mapg_robot.mapping.autoconfig.sensors import CLOUD, IMAGE, INFO, LASER


def explicit_paths(cfg: Any) -> set[str]:
    """Dotted paths of the values set by the user: in `model_fields_set` of every model along the path
    (what YAML and MAPG_* gave model_validate); a set sub-model also counts as a path of its own."""
    from pydantic import BaseModel

    out: set[str] = set()

    def walk(model: BaseModel, prefix: str) -> None:
        for name in model.model_fields_set:
            path = prefix + name
            out.add(path)
            value = getattr(model, name)
            if isinstance(value, BaseModel):
                walk(value, path + ".")

    walk(cfg, "")
    return out


def _is_set(explicit: set[str], path: str) -> bool:
    return any(p == path or p.startswith(path + ".") for p in explicit)


def configured_inputs(cfg: Any) -> list[tuple[str, str]]:
    """(topic, type) the configured front end reads (odometry and TF excluded)."""
    from mapg_robot.config.robot import CameraConfig, Lidar3DConfig

    kind = cfg.mapping.odom.frontend
    if kind == "scan2d":
        return [(t, LASER) for t in (cfg.mapping.odom.scan2d.topics or [l.topic for l in cfg.robot.lidars_2d])]
    if kind == "lidar3d":
        return [((cfg.robot.lidar_3d or Lidar3DConfig()).topic, CLOUD)]
    cam = cfg.robot.camera or CameraConfig()
    out = [(cam.depth_topic, IMAGE), (cam.info_topic, INFO)]
    if cfg.mapping.sensors.rgbd.use_color:
        out.append((cam.rgb_topic, IMAGE))
    return out


def _topic_key(cfg: Any, kind: str) -> str:
    """The config key holding `kind`'s input topics."""
    if kind == "scan2d":
        return "mapping.odom.scan2d.topics" if cfg.mapping.odom.scan2d.topics else "robot.lidars_2d"
    return "robot.lidar_3d" if kind == "lidar3d" else "robot.camera"


def _put(tree: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    for k in keys[:-1]:
        tree = tree.setdefault(k, {})
    tree[keys[-1]] = value


def _deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    from mapg_robot.config.app import _deep_merge as merge

    return merge(base, over)


def _merged(cfg: Any, overrides: dict[str, Any]) -> Any:
    """A new config: the caller's resolved values with `overrides` merged in, validated again."""
    from pydantic import ValidationError

    if not overrides:
        return cfg.model_copy(deep=True)
    try:
        return type(cfg).model_validate(_deep_merge(cfg.model_dump(), overrides))
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        raise ConfigError(f"the sensors chosen from the log give an invalid config: '{where}' {err['msg']}") from None
