"""`run_benchmark`: generate the queries, ground them with MAPG and the baseline, score, report.

    report = run_benchmark(10, 300, mode="gt")            # scenes 100..109, ground-truth graphs
    report = run_benchmark(10, 300, mode="mapped", map_dirs=[...])   # graphs built by `mapg map`
    report = run_benchmark(10, 300, mode="hydra")         # Hydra-style exports (scenegraph.hydra_export)
    report = run_benchmark(10, 300, distance_from="center")   # the MAPG paper's distance protocol

Distances follow one convention in the ground truth and the grounder alike: `distance_from`
"surface" (design.md section 3, the default) or "center" (the paper); the report's meta says which.
Mode "hydra" grounds each scene on its Hydra-style export (coarse labels, noisy axis-aligned
boxes, 2D places, no rooms, no grid) and scores it against the original ground truth, anchors
through the export's node -> ground-truth id mapping.

Writes <out>/report.json (metrics per category and overall, targets, paper rows, failure
causes, every query with its result), <out>/queries.json and <out>/summary.png.
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.bench.grounding import metrics as M
from mapg_robot.bench.grounding import truth as T
from mapg_robot.bench.grounding.generate import generate_queries, load_scenes
from mapg_robot.bench.grounding.queries import CATEGORIES, Query
from mapg_robot.bench.grounding.report import PAPER_ROWS, failure_causes, failure_counts, write_png
from mapg_robot.bench.grounding.scene import GtScene
from mapg_robot.bench.grounding.system import Alignment, OursSystem, Prediction, align_map, hydra_alignment

WARMUP = 3


def score_query(q: Query, pred: Prediction, parse: dict, scene: GtScene) -> dict[str, Any]:
    """One query's record: parse components, anchor pick, the four errors, success, selection."""
    row: dict[str, Any] = {"id": q.id, "category": q.category, "seed": q.seed, "text": q.text, "qtype": q.qtype,
                           "status": pred.status, "clarification": pred.clarification,
                           "clarification_kind": pred.clarification_kind, "error": pred.error,
                           "latency_ms": pred.latency_ms, "cpu_ms": pred.cpu_ms, "parse_ok": parse["ok"], "parse_failed": parse["failed"],
                           "relation_ok": parse.get("relation"), "frame_pred": pred.frame, "frame_gt": q.frame,
                           "goal_pred": None if pred.goal is None else [round(v, 4) for v in pred.goal],
                           "goal_gt": q.goal, "anchor_pred": pred.anchor_id, "anchor_gt": q.anchor_id,
                           "selected": pred.selected, "target": q.target_id, "tags": q.tags,
                           "retries": pred.retries}
    if q.expect_clarification:
        row["clarified"] = pred.goal is None and (pred.status == "clarification" or
                                                   (q.tags.get("probe") == "absent" and pred.status == "error"))
        return row
    row["answered"] = pred.goal is not None
    if pred.status == "clarification":  # the question, and the query once the user answered it (other modes alike)
        truth = {c.anchor_id for c in q.clauses} | {q.anchor_id, q.anchor2_id, q.target_id}
        row["asked_with_truth"] = bool(truth & set(pred.options_gt))
        after = score_query(q, pred.answered, parse, scene) if pred.answered is not None else None
        row["success_after_answer"] = bool(after and after.get("success"))
        row["after_answer_status"] = None if pred.answered is None else pred.answered.status
        if after is not None and not after.get("success"):
            from mapg_robot.bench.grounding.report import cause

            row["after_answer_cause"] = cause(after)
    row["anchor_ok"] = None if q.anchor_id is None else pred.anchor_id == _first_anchor(q, parse)
    anchor = scene.object(q.anchor_id) if q.anchor_id else None
    p = None if pred.goal is None else np.asarray(pred.goal[:3], float)
    if q.qtype == "object_to_object":
        top1, top2 = M.selection(pred.selected, q.target_id)
        names = scene.object(q.target_id).names
        row.update(sel_top1=top1, sel_top2=top2,
                   sel_label_top2=any(lab.lower() in names for lab in pred.selected_labels[:2]))
        if pred.selected and pred.selected[0] is not None:
            p = scene.object(pred.selected[0]).center
    if p is not None and q.region is not None:
        row["ow"] = T.region_error(q.region, anchor, p)
        if q.region["kind"] == "ring":
            row["oo"] = abs(T.ring_distance(q.region, anchor, p) - q.region["radius"])
    elif p is not None and q.goal is not None:
        g, t = np.asarray(q.goal, float), anchor.center
        row.update(ow=M.ow_error(p, g), oo=M.oo_error(p, g, t), yaw=M.yaw_error_deg(p, g, t),
                   pitch=M.pitch_error_deg(p, g, t))
    row["success"] = row.get("ow") is not None and row["ow"] <= M.SUCCESS_M
    row.setdefault("success_after_answer", row["success"])
    if q.qtype == "object_to_world" and p is not None:
        row["goal_free"] = scene.free3d(p) if q.category == "above_below" else bool(scene.floor_free[scene.cell(p)]) \
            if scene.inside(scene.cell(p)) else False
    if q.nav_pose is not None:
        row["nav_ok"] = pred.nav_pose is not None and \
            float(np.hypot(pred.nav_pose[0] - q.nav_pose[0], pred.nav_pose[1] - q.nav_pose[1])) <= M.SUCCESS_M
    return row


def _first_anchor(q: Query, parse: dict) -> str | None:
    """The ground-truth anchor of the clause the parse put first (the pipeline reports that clause's anchor)."""
    perm = parse.get("perm") or []
    for i, j in enumerate(perm):
        if j == 0 and i < len(q.clauses) and q.clauses[i].anchor_id is not None:
            return q.clauses[i].anchor_id
    return q.anchor_id


def _tables(rows: list[dict]) -> dict[str, Any]:
    main = [r for r in rows if r["category"] != "ambiguous"]
    out = {"overall": M.summarize(main),
           "overall_object_to_world": M.summarize([r for r in main if r["qtype"] == "object_to_world"]),
           "overall_object_to_object": M.summarize([r for r in main if r["qtype"] == "object_to_object"]),
           "per_category": {c: M.summarize([r for r in rows if r["category"] == c]) for c in CATEGORIES
                            if any(r["category"] == c for r in rows)}}
    by: dict[str, dict] = {}
    for key in ("unit", "form", "cue", "frames_disagree", "modifier", "probe"):
        vals = sorted({str(r["tags"].get(key)) for r in rows if key in r["tags"]})
        if len(vals) > 1 or key in ("cue", "probe"):
            by[key] = {v: M.summarize([r for r in rows if str(r["tags"].get(key)) == v]) for v in vals}
    out["by_tag"] = by
    return out


def _sidecar_of_map(map_dir: Path) -> Path | None:
    try:
        src = Path(json.loads((map_dir / "summary.json").read_text())["source"])
    except (OSError, KeyError, ValueError):
        return None
    base = src.with_suffix("")
    gt = base.with_name(base.name + ".gt.json")
    return gt if gt.is_file() else None


def cache_key(parts: Sequence[str], environ: dict[str, str] | None = None) -> str:
    """Fingerprint of what a cached log or map was made by: the source of `mapg_robot/<part>/` and
    the resolved config section `<part>` (defaults + MAPG_* environment) for each part."""
    import hashlib

    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ=environ)
    pkg = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for part in parts:
        for f in sorted((pkg / part).rglob("*.py")):
            h.update(f.relative_to(pkg).as_posix().encode() + b"\0" + f.read_bytes())
        h.update(getattr(cfg, part).model_dump_json().encode())
    return h.hexdigest()[:20]


def build_maps(seeds: Sequence[int], root: Path, log=print) -> list[Path]:
    """Simulate and map each seed with the CLI (`mapg sim`, `mapg map`) into root/logs, root/maps.
    A cached log or map is reused only while the simulator's (and, for maps, the mapping stack's)
    code and config are the ones that made it (`cache_key`, kept in a `.key` file next to it)."""
    log_key, map_key = cache_key(("sim",)), cache_key(("sim", "mapping"))
    out = []
    for s in seeds:
        mcap, mdir = root / "logs" / f"s{s}.mcap", root / "maps" / f"s{s}"
        mcap_key, mdir_key = mcap.with_suffix(".key"), mdir.with_suffix(".key")
        fresh_log = mcap.is_file() and mcap_key.is_file() and mcap_key.read_text() == log_key
        steps = [] if fresh_log else [(f"simulating seed {s} -> {mcap}", ["sim", "--seed", str(s), "--out", str(mcap)],
                                       mcap_key, log_key)]
        if not (fresh_log and (mdir / "scene_graph.json").is_file() and mdir_key.is_file()
                and mdir_key.read_text() == map_key):
            steps.append((f"mapping {mcap} -> {mdir}", ["map", str(mcap), "--out", str(mdir)], mdir_key, map_key))
        for what, args, key_file, key in steps:
            log(what)
            key_file.unlink(missing_ok=True)
            res = subprocess.run([sys.executable, "-m", "mapg_robot", *args], capture_output=True, text=True)
            if res.returncode != 0:
                tail = (res.stderr or res.stdout).strip().splitlines()[-1:] or ["no output"]
                raise ValueError(f"'mapg {' '.join(args)}' failed: {tail[0]}")
            key_file.write_text(key)
        out.append(mdir)
    return out


MODES = ("gt", "mapped", "hydra")
Aligner = Callable[[Any], Alignment]


def _scenes_for(mode: str, seeds: list[int], map_dirs: Sequence[Path] | None, cache: Path, notes: list[str],
                log) -> list[tuple[GtScene, Path, Aligner | None]]:
    """(scene, source to ground on, graph -> Alignment to the ground truth or None for the identity) per scene."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if mode in ("gt", "hydra"):
        scenes = load_scenes(seeds, cache / "scenes")
        if mode == "gt":
            return [(s, s.path, None) for s in scenes]
        from mapg_robot.scenegraph.hydra_export import write_hydra

        out = []
        for s in scenes:  # a folder of its own: no grid, mesh or sidecar next to the export
            log(f"exporting seed {s.seed} as a Hydra graph")
            exp = write_hydra(s.path, cache / "hydra" / f"s{s.seed}.hydra.json", seed=s.seed)
            out.append((s, cache / "hydra" / f"s{s.seed}.hydra.json", lambda g, ids=exp.ids, s=s: hydra_alignment(g, ids, s)))
        return out
    dirs = [Path(d) for d in map_dirs] if map_dirs else build_maps(seeds, cache, log)
    out = []
    for d in dirs:
        gt = _sidecar_of_map(d)
        if gt is None:
            notes.append(f"{d}: skipped (no summary.json source log with a .gt.json sidecar next to it)")
            continue
        sc = GtScene.load(gt)
        out.append((sc, d, lambda g, d=d, sc=sc: align_map(d, sc, g)))
    return out


def _tag_coarse(scenes: list[GtScene], queries: list[Query]) -> None:
    """tags.coarse_unique: every object anchor of the query is the only one of its coarse Hydra label in its
    scene (the Hydra graph can tell it apart by label alone)."""
    from collections import Counter

    from mapg_robot.scenegraph.hydra_export import coarse_label

    for s in scenes:
        coarse = {o.id: coarse_label(o.label) for o in s.objects}
        count = Counter(coarse.values())
        for q in queries:
            if q.seed == s.seed and not q.expect_clarification:
                ids = [c.anchor_id for c in q.clauses if c.anchor_id in coarse] + \
                    [i for i in (q.anchor_id, q.anchor2_id) if i in coarse]
                q.tags["coarse_unique"] = bool(ids) and all(count[coarse[i]] == 1 for i in ids)


def _tag_identifiable(entries: list, queries: list[Query]) -> dict[str, dict]:
    """tags.identifiable: every object anchor can be told apart in principle on the export (hydra_oracle, the
    true size spread with the query's words and the rooms); returns the oracle's verdicts by query id."""
    from mapg_robot.bench.grounding.hydra_oracle import identifiability

    out: dict[str, dict] = {}
    for scene, source, _ in entries:
        out.update(identifiability(scene, source, queries))
    for q in queries:
        if q.id in out:
            q.tags["identifiable"] = out[q.id]["true"]["room"]
    return out


def _identifiable_report(rows: list[dict], queries: list[Query], oracle: dict[str, dict]) -> dict[str, Any]:
    """The oracle's upper bound per category and, over the identifiable queries, how ours did."""
    from mapg_robot.bench.grounding.hydra_oracle import bound_table

    part = [r for r in rows if r["tags"].get("identifiable") is True]
    return {"bound": bound_table(queries, oracle), "identifiable": {**M.summarize(part),
                                                                     "failure_counts": failure_counts(part)}}


def _config(config, distance_from: str | None):
    """The grounder's config with the run's distance convention (None: the config's own, default surface)."""
    from mapg_robot.config.grounding import GroundingConfig

    cfg = config if config is not None else GroundingConfig()
    if distance_from is None or distance_from == cfg.spatial.distance_from:
        return config, cfg.spatial.distance_from
    T.check_convention(distance_from)
    return cfg.model_copy(update={"spatial": cfg.spatial.model_copy(update={"distance_from": distance_from})}), \
        distance_from


def run_benchmark(seeds: int | Sequence[int] = 10, n_queries: int = 300, mode: str = "gt",
                  map_dirs: Sequence[str | Path] | None = None, out_dir: str | Path = "out/bench_grounding",
                  seed0: int = 100, baseline: bool = True, config=None, progress: Callable[[str, int, int], None] | None = None,
                  cache_dir: str | Path = "cache/bench_grounding", log=lambda s: None,
                  latency_objects: int = 500, latency_commands: int = 60,
                  distance_from: str | None = None, summary_png: bool = True) -> dict[str, Any]:
    """Run the grounding benchmark and write its report (see the module docstring); returns the report.

    `latency_objects` > 0 also times three-anchor-mixture commands on the first scene grown to that
    many objects (`latency.latency_500`; the issue's 500-object latency target). `summary_png=False`
    skips the PNG (matplotlib takes seconds)."""
    from mapg_robot.bench.grounding.baseline import NearestObjectBaseline
    from mapg_robot.grounding.orchestrator import Orchestrator

    t_start, load_start = time.perf_counter(), _load()
    seed_list = list(range(seed0, seed0 + seeds)) if isinstance(seeds, int) else [int(s) for s in seeds]
    notes: list[str] = []
    config, convention = _config(config, distance_from)
    entries = _scenes_for(mode, seed_list, map_dirs, Path(cache_dir), notes, log)
    if not entries:
        raise ValueError("no scene to run the benchmark on: " + "; ".join(notes))
    scenes = [e[0] for e in entries]
    queries = generate_queries(scenes, n_queries, distance_from=convention)
    if mode == "hydra":
        _tag_coarse(scenes, queries)
        oracle = _tag_identifiable(entries, queries)
    if progress:
        progress("generated", len(queries), len(queries))
    ours, base, orch = OursSystem(config), NearestObjectBaseline() if baseline else None, Orchestrator()
    rows, brows, align_notes = [], [], {}
    done = 0
    for scene, source, aligner in entries:
        qs = [q for q in queries if q.seed == scene.seed]
        ours.load(scene, source, None)
        al = None
        if aligner is not None:
            al = ours.align = aligner(ours.src.graph)
            align_notes[str(source)] = {"yaw_rad": round(al.yaw, 5), "t": [round(float(v), 4) for v in al.t],
                                        "objects": len(al.ids),
                                        "associated": sum(v is not None for v in al.ids.values())}
        if mode == "hydra":
            notes.append(f"{source}: {ours.src.freespace.source if ours.src.freespace else 'no free space'}")
        if base is not None:
            base.load(scene, source, al, graph=ours.src.graph)
        for q in qs[:WARMUP]:  # per-map caches and lazy imports, not timed
            ours.ground(q)
        for q in qs:
            try:
                parsed = orch.parse(q.text).to_json()
            except Exception:  # noqa: BLE001 - an unparsed command scores as a parse failure
                parsed = None
            pm = M.parse_match(q.qtype, q.clauses, parsed)
            rows.append(score_query(q, ours.ground(q), pm, scene))
            if base is not None:
                brows.append(score_query(q, base.ground(q), pm, scene))
            done += 1
            if progress:
                progress("grounding", done, len(queries))
    report: dict[str, Any] = {
        "meta": {"mode": mode, "distance_from": convention, "seeds": [s.seed for s in scenes], "queries": len(queries),
                 "per_category": {c: sum(q.category == c for q in queries) for c in CATEGORIES},
                 "system": ours.name, "baseline": None if base is None else base.name,
                 "python": platform.python_version(), "machine": platform.machine(),
                 "objects_per_scene": [len(s.objects) for s in scenes], "notes": notes, "alignment": align_notes,
                 "config": "defaults" if config is None else config.model_dump(exclude_defaults=True),
                 "wall_s": None, "scoring": _SCORING, "load_average_start": load_start},
        "ours": _tables(rows), "baseline": _tables(brows) if brows else None, "paper": PAPER_ROWS,
    }
    if latency_objects > 0:
        from mapg_robot.bench.grounding.latency import latency_500

        if progress:
            progress(f"timing {latency_objects} objects", 0, 1)
        gt = scenes[0].path
        report["latency_500"] = latency_500(gt, latency_objects, latency_commands, config=config)
    lat = report.get("latency_500") or {}
    report["targets"] = M.check_targets(report["ours"]["overall"] | {
        k: report["ours"]["overall_object_to_world"][k] for k in ("ow_median_m", "ow_mean_m")} | {
        "latency_p95_ms_500_objects": lat.get("latency_p95_ms"), "cpu_p95_ms_500_objects": lat.get("cpu_p95_ms")},
        M.TARGETS | M.TARGETS_500)
    report["failures"] = failure_causes(rows, queries)
    report["failure_counts"] = failure_counts(rows)
    if mode == "hydra":
        report["hydra"] = {}
        for k, v in (("coarse_unique", True), ("coarse_shared", False)):
            part = [r for r in rows if r["tags"].get("coarse_unique") is v]
            report["hydra"][k] = {**M.summarize(part), "failure_counts": failure_counts(part)}
        report["hydra_oracle"] = _identifiable_report(rows, queries, oracle)
    report["meta"]["wall_s"] = round(time.perf_counter() - t_start, 2)
    report["meta"]["load_average_end"] = _load()
    report["rows"] = rows
    report["baseline_rows"] = brows
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "queries.json").write_text(json.dumps([q.to_json() for q in queries], indent=1))
    (out / "report.json").write_text(json.dumps(report, indent=1, default=_json))
    if summary_png:
        write_png(report, out / "summary.png")
    return report


def _load() -> list[float] | None:
    try:
        import os

        return [round(v, 2) for v in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def _json(v: Any) -> Any:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


_SCORING = ("distances follow meta.distance_from (surface: from the anchor's box, design.md section 3; center: the "
            "MAPG paper's ||x - t_o||), in the ground truth and the grounder alike; errors (O-W, O-O, yaw, pitch) over answered queries (answered_rate says how many); success = O-W "
            "error <= 0.25 m, an unanswered query fails; O-W = distance to the region for near (0.5-1.0 m beyond "
            "the box) and at_distance (ring about the box or, center convention, about the center); object-to-object: p = the top-1 selected object's "
            "center, g = the target's center; targets: O-W median/mean over object-to-world queries, the rest "
            "over all non-ambiguous queries; ambiguous probes score clarify_rate only; nav_sr = nav pose within "
            "0.25 m of the reference pose (a proxy for TSR, no closed-loop run)")
