"""`mapg bench grounding --mode hydra` on one simulated scene (the default log's, seed 7, put where the
benchmark caches its sidecars, so nothing is simulated) with a few queries: each scene is
grounded on its Hydra-style export (scenegraph/hydra_export.py: coarse labels, noisy axis-aligned
boxes, 2D places, no rooms, no grid) and scored against the original ground truth, anchors through
the export's node -> ground-truth id mapping. Success is not asserted: it is what the report measures."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from mapg_robot.bench.grounding.run import run_benchmark
from tests.conftest import REPO


def test_hydra_mode_grounds_on_the_export_and_scores_on_the_ground_truth(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    (cache / "scenes").mkdir(parents=True)
    shutil.copy(REPO / "logs" / "default.gt.json", cache / "scenes" / "s7.gt.json")
    shutil.copy(REPO / "logs" / "default.gt.pgm", cache / "scenes" / "default.gt.pgm")
    rep = run_benchmark([7], 12, mode="hydra", out_dir=tmp_path / "out", cache_dir=cache, baseline=False,
                        latency_objects=0, summary_png=False)
    meta = rep["meta"]
    assert meta["mode"] == "hydra" and meta["distance_from"] == "surface" and meta["seeds"] == [7]
    export = cache / "hydra" / "s7.hydra.json"
    assert sorted(p.name for p in export.parent.iterdir()) == ["s7.hydra.ids.json", "s7.hydra.json"]
    doc = json.loads(export.read_text())
    assert "SPARK_DSG_header" in doc and "occupancy" not in doc
    al = meta["alignment"][str(export)]
    assert al["objects"] == al["associated"] == meta["objects_per_scene"][0]  # every node maps to its instance
    assert any("2D places" in n or "free" in n for n in meta["notes"])  # the free space the grounding used
    doc_gt = json.loads((cache / "scenes" / "s7.gt.json").read_text())
    gt_ids = {o["id"] for o in doc_gt["objects"]} | {r["id"] for r in doc_gt.get("rooms", [])}  # a room-first clause
    rows = rep["rows"]
    assert len(rows) == 12 and all(r["anchor_pred"] is None or r["anchor_pred"] in gt_ids for r in rows)
    assert all(r["tags"].get("coarse_unique") in (True, False) for r in rows if r["category"] != "ambiguous")
    hyd = rep["hydra"]
    assert hyd["coarse_unique"]["n"] + hyd["coarse_shared"]["n"] == rep["ours"]["overall"]["n"]
    ident = rep["hydra_oracle"]  # the oracle's bound, and ours on the queries it calls identifiable
    assert ident["bound"]["overall"]["n"] == rep["ours"]["overall"]["n"]
    assert 0.0 <= ident["bound"]["overall"]["true_size"] <= ident["bound"]["overall"]["true_room"] <= 1.0
    assert ident["identifiable"]["n"] == sum(r["tags"].get("identifiable") is True for r in rows)
    unsolved = sum(1 for r in rows if r["category"] != "ambiguous" and not r.get("success"))
    assert sum(rep["failure_counts"].values()) >= unsolved  # every failure is counted by its cause
    assert json.loads((tmp_path / "out" / "report.json").read_text())["meta"]["mode"] == "hydra"


def test_the_cli_prints_a_hydra_run(tmp_path: Path) -> None:
    import typer
    from typer.testing import CliRunner

    from mapg_robot.cli.bench_grounding_cmd import grounding

    cache = tmp_path / "cache"
    (cache / "scenes").mkdir(parents=True)
    shutil.copy(REPO / "logs" / "default.gt.json", cache / "scenes" / "s7.gt.json")
    shutil.copy(REPO / "logs" / "default.gt.pgm", cache / "scenes" / "default.gt.pgm")
    app = typer.Typer()
    app.command("grounding")(grounding)
    app.command("other")(lambda: None)
    res = CliRunner().invoke(app, ["grounding", "--mode", "hydra", "--seeds", "1", "--seed0", "7", "--queries", "12",
                                   "--no-baseline", "--latency-objects", "0", "--out", str(tmp_path / "o"),
                                   "--cache", str(cache)], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert "hydra, anchors sharing a coarse label" in res.output
    assert "hydra_oracle" in json.loads((tmp_path / "o" / "report.json").read_text())


def test_segmented_rooms_are_scored_as_the_rooms_they_lie_in(tmp_path: Path) -> None:
    """The export holds no rooms; the grounder segments them from the places. "in the kitchen, go ..." reports
    that room as the first clause's anchor, so the alignment maps each segmented room to the ground-truth room
    holding its floor (here: the one holding its area centroid, for rooms whose centroid lies in one)."""
    from mapg_robot.bench.grounding.scene import GtRoom, GtScene
    from mapg_robot.bench.grounding.system import hydra_alignment
    from mapg_robot.grounding.sources import load_source
    from mapg_robot.scenegraph.hydra_export import write_hydra

    exp = write_hydra(REPO / "logs" / "default.gt.json", tmp_path / "s7.hydra.json", seed=7)
    src = load_source(tmp_path / "s7.hydra.json")
    scene = GtScene.load(REPO / "logs" / "default.gt.json")
    al = hydra_alignment(src.graph, exp.ids, scene)
    assert src.graph.rooms and set(al.ids) == set(src.graph.objects)  # objects as before
    checked = 0
    for r in src.graph.rooms.values():
        c = GtRoom(r.id, r.label, np.asarray(r.polygon, float)).centroid
        holder = scene.room_at(c)
        if holder is not None:
            assert al.gt_id(r.id) == holder.id
            checked += 1
    assert checked >= len(src.graph.rooms) // 2
