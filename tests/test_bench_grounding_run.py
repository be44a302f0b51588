"""A tiny end-to-end run of `mapg bench grounding` (one simulated scene, 20 queries): the report
has every section and the files are written. The full benchmark is `mapg bench grounding`."""

from __future__ import annotations

import json
from pathlib import Path

from mapg_robot.bench.grounding.metrics import TARGETS, TARGETS_500
from mapg_robot.bench.grounding.queries import CATEGORIES
from mapg_robot.bench.grounding.run import run_benchmark

ROW_KEYS = ("n", "parse_acc", "anchor_pick_sr", "ow_median_m", "ow_mean_m", "oo_mean_m", "yaw_mean_deg",
            "pitch_mean_deg", "success_rate", "obj_sel_top1", "obj_sel_top2", "latency_p50_ms", "latency_p95_ms")


def test_tiny_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "out"
    rep = run_benchmark([100], 20, mode="gt", out_dir=out, cache_dir=tmp_path / "cache", latency_objects=120,
                        latency_commands=8)
    assert {"meta", "ours", "baseline", "paper", "targets", "failures", "failure_counts", "rows",
            "baseline_rows"} <= set(rep)
    assert rep["meta"]["queries"] == 20 and rep["meta"]["seeds"] == [100]
    assert rep["meta"]["distance_from"] == "surface" and rep["meta"]["config"] == "defaults"
    for table in (rep["ours"], rep["baseline"]):
        assert {"overall", "overall_object_to_world", "overall_object_to_object", "per_category", "by_tag"} <= set(table)
        assert set(ROW_KEYS) <= set(table["overall"])
        assert set(table["per_category"]) <= set(CATEGORIES)
    assert set(rep["targets"]) == set(TARGETS) | set(TARGETS_500)
    lat = rep["latency_500"]
    assert lat["objects"] == 120 and lat["commands"] == 8 and lat["latency_p95_ms"] > 0
    assert lat["anchor_hypotheses_per_clause_mean"] >= 3.0  # three instances of each clause's class
    assert rep["targets"]["latency_p95_ms_500_objects"]["value"] == lat["latency_p95_ms"]
    assert rep["targets"]["cpu_p95_ms_500_objects"]["value"] == lat["cpu_p95_ms"]
    assert lat["process_cpu_p95_ms"] > 0 and len(lat["load_average_end"]) == 3
    assert len(rep["rows"]) == 20 and all(r["latency_ms"] > 0 for r in rep["rows"])
    assert {r["method"] for r in rep["paper"]} >= {"MAPG (OpenAI GPT 5.2)", "GraphEQA"}
    for name in ("report.json", "queries.json", "summary.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0
    assert json.loads((out / "report.json").read_text())["meta"]["mode"] == "gt"
    assert len(json.loads((out / "queries.json").read_text())) == 20


def test_cli_prints_tables(tmp_path: Path) -> None:
    import typer
    from typer.testing import CliRunner

    from mapg_robot.cli.bench_grounding_cmd import grounding

    app = typer.Typer()
    app.command("grounding")(grounding)
    app.command("other")(lambda: None)
    res = CliRunner().invoke(app, ["grounding", "--seeds", "1", "--queries", "12", "--seed0", "100", "--no-baseline",
                                   "--out", str(tmp_path / "o"), "--cache", str(tmp_path / "c"),
                                   "--latency-objects", "100"], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert "per category" in res.output and "Table I" in res.output and "Targets" in res.output
    assert "latency on 100 objects" in res.output and "latency_p95_ms_500_objects" in res.output
    assert "distance convention: surface" in res.output
    assert CliRunner().invoke(app, ["grounding", "--distance-from", "middle"]).exit_code != 0
    bad = CliRunner().invoke(app, ["grounding", "--mode", "nope"])
    assert bad.exit_code != 0
    assert CliRunner().invoke(app, ["grounding", "--latency-objects", "-1"]).exit_code != 0


def test_cached_maps_are_keyed_on_the_code_and_config_that_made_them() -> None:
    from mapg_robot.bench.grounding.run import cache_key

    assert cache_key(("sim",), environ={}) == cache_key(("sim",), environ={})
    assert cache_key(("sim", "mapping"), environ={}) != cache_key(("sim",), environ={})
    changed = {"MAPG_MAPPING__MAPS__OCCUPANCY__DEPTH__ENABLED": "false"}
    assert cache_key(("sim", "mapping"), environ=changed) != cache_key(("sim", "mapping"), environ={})
    assert cache_key(("sim",), environ=changed) == cache_key(("sim",), environ={})  # the log does not depend on it
