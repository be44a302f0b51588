"""`mapg bench grounding`: the MAPG-Bench-style grounding benchmark on simulated apartments.

Register with `app.command("grounding")(bench_grounding_cmd.grounding)` on the `bench` typer.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.markup import escape

from mapg_robot.cli.common import ConfigOpt, console

#: (column, key in a metric row, format); a tuple of keys is printed as "a/b"
COLUMNS = (("n", "n", "{:d}"), ("parse", "parse_acc", "{:.2f}"), ("anchor", "anchor_pick_sr", "{:.2f}"),
           ("O–W med/mean m", ("ow_median_m", "ow_mean_m"), "{:.3f}"), ("O–O m", "oo_mean_m", "{:.3f}"),
           ("yaw °", "yaw_mean_deg", "{:.2f}"), ("pitch °", "pitch_mean_deg", "{:.2f}"),
           ("success", "success_rate", "{:.2f}"), ("answered", "answered_rate", "{:.2f}"),
           ("sel @1/@2", ("obj_sel_top1", "obj_sel_top2"), "{:.2f}"), ("nav SR", "nav_sr", "{:.2f}"),
           ("clarify", "clarify_rate", "{:.2f}"), ("p50/p95 ms", ("latency_p50_ms", "latency_p95_ms"), "{:.0f}"))


def _cell(r: dict, key, fmt: str) -> str:
    keys = key if isinstance(key, tuple) else (key,)
    vals = [r.get(k) for k in keys]
    if all(v is None for v in vals):
        return "-"
    return "/".join("-" if v is None else fmt.format(v) for v in vals)


def metric_table(title: str, rows: dict[str, dict], caption: str | None = None):
    from rich.table import Table

    t = Table(title=title, caption=caption)
    t.add_column("rows", no_wrap=True)
    for name, _, _ in COLUMNS:
        t.add_column(name, justify="right")
    for name, r in rows.items():
        t.add_row(name, *(_cell(r, k, f) for _, k, f in COLUMNS))
    return t


def paper_table(report: dict):
    from rich.table import Table

    t = Table(title="Beside the paper (Table I, MAPG-Bench on HM3D; ours: this benchmark)",
              caption="ours: O–O over all queries with a point goal, O–W over object-to-world queries, obj. sel. = best of "
                      "top-1/top-2; TSR needs a closed-loop run, ours shows the nav-pose SR (within 0.25 m of the "
                      "reference pose) instead")
    for c in ("method", "O–O (m)", "O–W (m)", "yaw (°)", "pitch (°)", "obj. sel.", "TSR", "anchor pick"):
        t.add_column(c, justify="left" if c == "method" else "right")
    f = lambda v, nd=2: "-" if v is None else f"{v:.{nd}f}"  # noqa: E731
    for r in report["paper"]:
        t.add_row(r["method"], f(r["oo_m"]), f(r["ow_m"]), f(r["yaw_deg"], 1), f(r["pitch_deg"], 1), f(r["obj_sel"]),
                  f(r["tsr"]), f(r["anchor_pick_sr"]))
    for name, key in (("MAPG (ours, embedded)", "ours"), ("nearest-object baseline (ours)", "baseline")):
        tab = report.get(key)
        if not tab:
            continue
        o, ow = tab["overall"], tab["overall_object_to_world"]
        t.add_row(f"[bold]{name}[/]", f(o["oo_mean_m"]), f(ow["ow_mean_m"]),
                  f(o["yaw_mean_deg"], 1), f(o["pitch_mean_deg"], 1), f(o["obj_sel_top2"]), f(o["nav_sr"]),
                  f(o["anchor_pick_sr"]))
    return t


def print_report(report: dict) -> None:
    from rich.table import Table

    ours = report["ours"]
    conv = convention_line(report["meta"])
    console.print(metric_table("MAPG (ours) per category", ours["per_category"], caption=conv))
    console.print(metric_table(f"MAPG (ours) overall — {report['meta']['mode']} graphs, distances from the anchor's "
                               f"{report['meta'].get('distance_from', 'center')}", {"all (no ambiguous)": ours["overall"],
                                                        "object-to-world": ours["overall_object_to_world"],
                                                        "object-to-object": ours["overall_object_to_object"]},
                               caption=report["meta"]["scoring"]))
    if report.get("baseline"):
        b = report["baseline"]
        console.print(metric_table("Nearest-object baseline (GraphEQA-like)",
                                   {**b["per_category"], "overall": b["overall"]}))
    console.print(paper_table(report))
    mode = report["meta"]["mode"]
    t = Table(title="Targets (set for ground-truth scene graphs)" + ("" if mode == "gt" else f"; this run: {mode} graphs"))
    for c in ("metric", "value", "target", "pass"):
        t.add_column(c, justify="left" if c == "metric" else "right")
    for k, v in report["targets"].items():
        ok = v["pass"]
        t.add_row(k, _cell(v, "value", "{:.3f}"), v["target"], "-" if ok is None else ("[green]yes[/]" if ok else "[red]no[/]"))
    console.print(t)
    lat = report.get("latency_500")
    if lat:
        console.print(f"latency on {lat['objects']} objects ({lat['commands']} three-clause commands, "
                      f"{lat['anchor_hypotheses_per_clause_mean']:.1f} anchor hypotheses per clause, "
                      f"e.g. \"{lat['example']}\"): p50/p95 {lat['latency_p50_ms']:.0f}/{lat['latency_p95_ms']:.0f} ms "
                      f"wall, {lat['cpu_p50_ms']:.0f}/{lat['cpu_p95_ms']:.0f} ms thread CPU, "
                      f"{lat.get('process_cpu_p50_ms', float('nan')):.0f}/{lat.get('process_cpu_p95_ms', float('nan')):.0f} ms "
                      f"process CPU (load {lat['load_average'][0]:.1f})",
                      highlight=False, soft_wrap=True)
    for cat, causes in report["failures"].items():
        console.print(f"[bold]{cat}[/] failures: " + "; ".join(f"{c['count']}/{c['of']} {c['cause']} "
                                                                 f"(e.g. \"{c['examples'][0]['text']}\")" for c in causes[:3]),
                      highlight=False, soft_wrap=True, markup=True)
    for k, h in (report.get("hydra") or {}).items():
        what = "anchors the only one of their coarse label" if k == "coarse_unique" else "anchors sharing a coarse label"
        rate = "-" if h["success_rate"] is None else f"{h['success_rate']:.2f}"
        console.print(f"hydra, {what}: {h['n']} queries, success {rate}; failures: " +
                      ("; ".join(f"{n} {c}" for c, n in h["failure_counts"].items()) or "none"),
                      highlight=False, soft_wrap=True)
    ov = report["ours"]["overall"]
    if ov.get("success_after_answer_rate") is not None:
        asked = "-" if ov.get("asked_with_truth_rate") is None else f"{ov['asked_with_truth_rate']:.2f}"
        console.print(f"success once a question is answered with the object the query meant: "
                      f"{ov['success_after_answer_rate']:.3f} (success counts every question as a failure); "
                      f"questions whose options hold it: {asked}", highlight=False, soft_wrap=True)
    counts = report.get("failure_counts") or {}
    if counts:
        console.print(f"failures by cause ({sum(counts.values())}): " + "; ".join(f"{n} {c}" for c, n in counts.items()),
                      highlight=False, soft_wrap=True)
    for n in report["meta"]["notes"]:
        console.print(f"[yellow]note:[/] {escape(str(n))}", highlight=False, soft_wrap=True, markup=True)
    console.print(conv, highlight=False, soft_wrap=True)


def convention_line(meta: dict) -> str:
    if meta.get("distance_from", "center") == "surface":
        return "distance convention: surface (from the anchor's box, design.md §3; --distance-from center: the paper's)"
    return "distance convention: center (the MAPG paper's ‖x − t_o‖; the default is surface, design.md §3)"


def grounding(
    seeds: Annotated[int, typer.Option(help="Number of simulated scenes (seeds seed0, seed0+1, ...).")] = 10,
    queries: Annotated[int, typer.Option(help="Number of generated queries (all categories).")] = 300,
    mode: Annotated[str, typer.Option(help="'gt': ground-truth scene graphs; 'mapped': graphs built by 'mapg map'; "
                                      "'hydra': Hydra-style exports of the ground truth (coarse labels, noisy "
                                      "axis-aligned boxes, 2D places, no rooms, no grid).")] = "gt",
    distance_from: Annotated[Optional[str], typer.Option("--distance-from", help="Distance convention of the ground "
                             "truth and the grounder: 'surface' (from the anchor's box, design.md §3) or 'center' "
                             "(the MAPG paper's protocol). Default: the config's, surface unless changed.")] = None,
    maps: Annotated[Optional[list[Path]], typer.Option("--maps", help="Map folders from 'mapg map' (mode mapped; repeatable). "
                                                        "Default: simulate and map the seeds into cache/bench_grounding.")] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Report folder (report.json, queries.json, summary.png).")] = Path("out/bench_grounding"),
    seed0: Annotated[int, typer.Option(help="First scene seed.")] = 100,
    no_baseline: Annotated[bool, typer.Option("--no-baseline", help="Skip the nearest-object baseline.")] = False,
    cache: Annotated[Path, typer.Option("--cache", help="Where scene sidecars (and, for --mode mapped, logs and maps) are kept.")] = Path("cache/bench_grounding"),
    latency_objects: Annotated[int, typer.Option("--latency-objects", help="Also time 3-clause, 3-anchor-mixture commands "
                                                 "on the first scene grown to this many objects (0: skip).")] = 500,
    config: ConfigOpt = None,
) -> None:
    """Generate spatial queries with ground truth on simulated apartments, ground them with MAPG and a
    nearest-object baseline, and report the paper's Table I metrics per category.

    Examples:

      mapg bench grounding --seeds 10 --queries 300

      mapg bench grounding --mode mapped --maps maps/s100 --maps maps/s101

      mapg bench grounding --mode hydra --seeds 10 --queries 360

      mapg bench grounding --distance-from center
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from mapg_robot.bench.grounding.run import run_benchmark
    from mapg_robot.errors import MapgError

    if mode not in ("gt", "mapped", "hydra"):
        raise MapgError(f"--mode must be 'gt', 'mapped' or 'hydra' (got '{mode}')")
    if distance_from not in (None, "surface", "center"):
        raise MapgError(f"--distance-from must be 'surface' or 'center' (got '{distance_from}')")
    if seeds < 1 or queries < 1:
        raise MapgError("--seeds and --queries must be at least 1")
    if latency_objects < 0:
        raise MapgError("--latency-objects must be 0 (skip) or a number of objects")
    cfg = None
    if config is not None:
        from mapg_robot.config.grounding import load_grounding_config

        cfg = load_grounding_config(config)
    with Progress(TextColumn("[bold]{task.description}[/]"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task("preparing scenes", total=None)

        def progress(stage: str, done: int, total: int) -> None:
            bar.update(task, description=stage, completed=done, total=total)
        try:
            report = run_benchmark(seeds, queries, mode, maps, out, seed0=seed0, baseline=not no_baseline, config=cfg,
                                   progress=progress, cache_dir=cache, log=lambda s: bar.update(task, description=s),
                                   latency_objects=latency_objects, distance_from=distance_from)
        except ValueError as e:
            raise MapgError(str(e)) from None
    print_report(report)
    console.print(f"report: {out / 'report.json'}  summary: {out / 'summary.png'}  queries: {out / 'queries.json'}  "
                  f"({report['meta']['wall_s']:.0f} s)")
