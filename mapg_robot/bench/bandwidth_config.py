"""The configs of `mapg bench bandwidth`'s two sides: the compress section set for a mode, and the edge's camera."""

from __future__ import annotations


def with_compress(cfg, overrides: dict | None):
    """`cfg` with the compress section updated by `overrides` (validated as the config file would be)."""
    from mapg_robot.config.app import AppConfig

    data = cfg.model_dump()
    data["compress"] = {**data["compress"], **(overrides or {})}
    return AppConfig.model_validate(data)


def edge_config(cfg):
    """What the edge's mapping node runs with: the camera read from the republisher's names."""
    c, cam = cfg.compress, cfg.robot.camera
    if cam is None or not c.edge_prefix:
        return cfg
    camera = cam.model_copy(update={"rgb_topic": c.edge_prefix + cam.rgb_topic if cam.rgb_topic in c.colour_topics
                                    else cam.rgb_topic,
                                    "depth_topic": c.edge_prefix + cam.depth_topic if cam.depth_topic in c.depth_topics
                                    else cam.depth_topic})
    return cfg.model_copy(update={"robot": cfg.robot.model_copy(update={"camera": camera})})
