"""`mapg sim` command function: bad input -> MapgError, a short run writes a log and prints a summary."""

from __future__ import annotations

import pytest

from mapg_robot.cli.sim_cmd import default_out, sim
from mapg_robot.errors import MapgError


def test_unknown_profile_is_a_mapg_error(tmp_path):
    with pytest.raises(MapgError, match="unknown sim profile 'fast'"):
        sim(seed=1, out=tmp_path / "x.mcap", profile="fast", duration=1.0, config=None)


def test_bad_duration_and_unwritable_path(tmp_path):
    with pytest.raises(MapgError, match="duration"):
        sim(seed=1, out=tmp_path / "x.mcap", profile=None, duration=-2.0, config=None)
    blocker = tmp_path / "f"
    blocker.write_text("")
    with pytest.raises(MapgError):
        sim(seed=1, out=blocker / "x.mcap", profile=None, duration=1.0, config=None)


def test_short_run_writes_log_and_summary(tmp_path, capsys):
    out = tmp_path / "short.mcap"
    sim(seed=2, out=out, profile="default", duration=1.0, config=None)
    assert out.is_file() and (tmp_path / "short.gt.json").is_file() and (tmp_path / "short.gt.pgm").is_file()
    text = capsys.readouterr().out
    assert "/scan_left" in text and "objects" in text and "rooms" in text


def test_default_output_goes_to_the_cache():
    assert str(default_out(7, "full")) == "cache/logs/apartment_s7_full.mcap"
