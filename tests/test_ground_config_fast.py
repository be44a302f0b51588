"""`mapg ground` builds its config without the whole AppConfig when no file or MAPG_* override is given;
the result is the one `load_grounding_config` gives."""

from __future__ import annotations

from mapg_robot.cli.ground_cmd import grounding_config
from mapg_robot.config.grounding import load_grounding_config


def _clear_mapg_env(monkeypatch):
    import os

    for k in list(os.environ):
        if k.startswith("MAPG_"):
            monkeypatch.delenv(k)


def test_defaults_equal_the_full_config(monkeypatch):
    _clear_mapg_env(monkeypatch)
    assert grounding_config(None) == load_grounding_config(None)


def test_environment_overrides_still_apply(monkeypatch):
    _clear_mapg_env(monkeypatch)
    monkeypatch.setenv("MAPG_SPATIAL__KAPPA", "12.5")
    monkeypatch.setenv("MAPG_ROBOT__BASE__FOOTPRINT_RADIUS", "0.3")
    cfg = grounding_config(None)
    assert cfg.spatial.kappa == 12.5
    assert cfg.spatial.footprint_radius == 0.3
    assert cfg == load_grounding_config(None)


def test_a_config_file_is_read(monkeypatch, tmp_path):
    _clear_mapg_env(monkeypatch)
    p = tmp_path / "c.yaml"
    p.write_text("robot:\n  base:\n    footprint_radius: 0.35\nspatial:\n  kappa: 9.0\n", encoding="utf-8")
    cfg = grounding_config(p)
    assert cfg.spatial.footprint_radius == 0.35 and cfg.spatial.kappa == 9.0
    assert cfg == load_grounding_config(p)
