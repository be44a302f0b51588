"""The explicit device registry: type name -> (config class, factory). No import side effects."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pydantic import BaseModel, ValidationError

from drivers.config import McapReplayConfig, ZenohBaseConfig
from mapg_robot.errors import ConfigError


def _zenoh_base(cfg: ZenohBaseConfig, *, bus, base, **_: Any):
    from drivers.zenoh_base import ZenohBaseDriver

    return ZenohBaseDriver(cfg, base, bus)


def _mcap_replay(cfg: McapReplayConfig, *, bus, **_: Any):
    from drivers.mcap_replay import McapReplaySource

    return McapReplaySource(cfg, bus)


REGISTRY: dict[str, tuple[type[BaseModel], Callable[..., Any]]] = {
    "zenoh_base": (ZenohBaseConfig, _zenoh_base),
    "mcap_replay": (McapReplayConfig, _mcap_replay),
}


def parse(data: dict[str, Any]) -> BaseModel:
    """Validate a device config dict by its `type`; ConfigError names the problem."""
    kind = data.get("type")
    if kind not in REGISTRY:
        raise ConfigError(f"unknown device type {kind!r} (known: {', '.join(sorted(REGISTRY))})")
    try:
        return REGISTRY[kind][0].model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise ConfigError(f"device '{kind}': '{'.'.join(map(str, err['loc']))}' {err['msg']}") from None


def make(cfg: BaseModel | dict[str, Any], **deps: Any):
    """Build a device from its config; `deps` are shared resources (bus, base limits)."""
    if isinstance(cfg, dict):
        cfg = parse(cfg)
    return REGISTRY[cfg.type][1](cfg, **deps)
