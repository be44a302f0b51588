"""`mapg bench ...`: measured numbers for the README (benchmarks, never timed unit tests)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.text import Text

from mapg_robot.cli import bench_fuzz_cmd, bench_grounding_cmd, bench_phrasing_cmd, bench_safety_cmd
from mapg_robot.cli.bench_report import ReportOpt, write_report
from mapg_robot.cli.common import console, load

app = typer.Typer(help="Benchmarks that print the README's numbers.", no_args_is_help=True)
app.command("grounding")(bench_grounding_cmd.grounding)
app.command("phrasing")(bench_phrasing_cmd.phrasing)
app.command("fuzz")(bench_fuzz_cmd.fuzz)
app.command("deploy")(__import__("mapg_robot.cli.bench_deploy_cmd", fromlist=["deploy"]).deploy)
app.command("stop")(bench_safety_cmd.stop)
app.command("collision")(bench_safety_cmd.collision)
app.command("bandwidth")(__import__("mapg_robot.cli.bench_bandwidth_cmd", fromlist=["bandwidth"]).bandwidth)
app.command("console")(__import__("mapg_robot.cli.bench_console_cmd", fromlist=["console_latency"]).console_latency)
app.command("robots")(__import__("mapg_robot.cli.bench_robots_cmd", fromlist=["robots"]).robots)

@app.command("bus")
def bus(n: Annotated[int, typer.Option(help="Round trips per payload size.")] = 2000, report: ReportOpt = None) -> None:
    """Zenoh loopback latency p50/p99 for a 64 B and a 1 MB message (ping-pong, one-way = RTT/2).

    Example:

      mapg bench bus --n 2000
    """
    from rich.table import Table

    from mapg_robot.bench.bus import bench_bus_latency

    res = bench_bus_latency(n)
    table = Table(title="Zenoh loopback latency", caption=res["method"])
    for c in ("payload", "n", "lost", "RTT p50 (ms)", "RTT p99 (ms)", "one-way p50 (ms)", "one-way p99 (ms)"):
        table.add_column(c, justify="right")
    for name, r in res["results"].items():
        table.add_row(name, str(r["n"]), str(r["lost"]), f"{r['rtt_p50_us'] / 1e3:.3f}", f"{r['rtt_p99_us'] / 1e3:.3f}",
                      f"{r['one_way_p50_us'] / 1e3:.3f}", f"{r['one_way_p99_us'] / 1e3:.3f}")
    console.print(table)
    write_report(report, res)


@app.command("replay")
def replay(
    log: Annotated[Path, typer.Argument(help="The MCAP log.")] = Path("logs/default.mcap"),
    report: ReportOpt = None,
) -> None:
    """Replay throughput at --max over loopback Zenoh into a decoding subscriber (messages/s, MB/s).

    Example:

      mapg bench replay logs/default.mcap
    """
    from rich.table import Table

    from mapg_robot.bench.replay import bench_replay

    res = bench_replay(log)
    table = Table(title=Text(f"Replay --max of {log}"))
    for k in ("messages", "mb", "wall_s", "messages_per_s", "mb_per_s", "received", "log_duration_s", "log_size_mb"):
        table.add_column(k, justify="right")
    table.add_row(*(f"{res[k]:.2f}" if isinstance(res[k], float) else str(res[k]) for k in
                    ("messages", "mb", "wall_s", "messages_per_s", "mb_per_s", "received", "log_duration_s", "log_size_mb")))
    console.print(table)
    write_report(report, res)


@app.command("mapping")
def mapping(
    frontends: Annotated[str, typer.Option("--frontends", help="Comma-separated: scan2d, lidar3d, rgbd (default all; "
                                           "with --quick scan2d).", show_default=False)] = "",
    seeds: Annotated[str, typer.Option("--seeds", help="Comma-separated simulator seeds (7 = the default log).")] = "7,1,2,3",
    quick: Annotated[bool, typer.Option("--quick", help="Seed 7 only (the default log for scan2d).")] = False,
    json_out: Annotated[Optional[Path], typer.Option("--json", help="Also write the report as JSON here.")] = None,
    presets: Annotated[Path, typer.Option("--presets", help="Folder of mapping_<frontend>.yaml presets.")] = Path("configs"),
    cache: Annotated[Path, typer.Option("--cache", help="Where missing logs are simulated.")] = Path("cache/logs"),
) -> None:
    """ATE/RPE, loop closures, real-time factor and object precision/recall for each front end and seed,
    odometry only (loop closures disabled) vs with loop closures. Missing logs are simulated
    (2D scans: normal profile; 3D lidar and RGB-D: full profile, ~500 MB each).

    Examples:

      mapg bench mapping --quick

      mapg bench mapping --frontends scan2d,lidar3d --seeds 7,1,2,3 --json out/bench_mapping.json
    """
    from rich.progress import BarColumn, Progress, TaskProgressColumn, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from mapg_robot.bench.mapping import SUMMARY_COLUMNS, run_bench, table_rows
    from mapg_robot.errors import MapgError

    fes = [f.strip() for f in frontends.split(",") if f.strip()] or (["scan2d"] if quick else ["scan2d", "lidar3d", "rgbd"])
    try:
        seed_list = [7] if quick else [int(s) for s in seeds.split(",") if s.strip()]
    except ValueError:
        raise MapgError(f"--seeds must be comma-separated integers (got '{seeds}')") from None
    with Progress(TextColumn("{task.description}"), BarColumn(), TaskProgressColumn(), TimeElapsedColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task("preparing", total=1.0)
        report = run_bench(fes, seed_list, presets, cache,
                           progress=lambda d, f: bar.update(task, description=d, completed=f),
                           on_run=lambda r: bar.console.print(
                               f"{r['frontend']} seed {r['seed']} {r['mode']}: ATE {r['ate_rmse_m'] * 100:.2f} cm, "
                               f"{r['closures_accepted']}/{r['closures_rejected']} closures, object recall "
                               f"{r['objects']['recall']:.2f}, x{r['real_time_factor']:.1f} real time", highlight=False))
    for title, rows, cols in (("Mapping per run", report["runs"], None),
                              ("Mapping, mean over seeds", report["summary"], SUMMARY_COLUMNS)):
        headers, cells = table_rows(rows) if cols is None else table_rows(rows, cols)
        table = Table(title=title, caption=report["meta"]["ate"] if cols is None else report["meta"]["objects"])
        for h in headers:
            table.add_column(h, justify="left" if h in ("front end", "mode") else "right")
        for row in cells:
            table.add_row(*row)
        console.print(table)
    for t in report["targets"]:
        verdict = "[green]met[/]" if t["pass"] else f"[red]missed[/] on seeds {t['failed_seeds']}"
        console.print(f"target {t['frontend']}: {t['metric']} <= {t['target_m'] * 100:.0f} cm: worst "
                      f"{t['worst_m'] * 100:.2f} cm, {verdict}")
    console.print(f"{len(report['runs'])} runs in {report['meta']['wall_s']:.0f} s")
    write_report(json_out, report)


@app.command("motion")
def motion(
    queries: Annotated[int, typer.Option("--queries", help="Object-to-world queries of the grounding benchmark run "
                                         "through the closed loop (0 = skip the TSR).")] = 20,
    pairs: Annotated[int, typer.Option("--pairs", help="Random start/goal pairs for plan + smooth times.")] = 50,
    latency: Annotated[bool, typer.Option("--latency/--no-latency", help="Also measure command -> first trajectory "
                                          "(default log replayed into the runtime, 20 commands).")] = True,
    localisation: Annotated[str, typer.Option("--localisation", help="tour: the mapping node maps during an operator's "
                                              "tour of each world, then every query (the real pipeline); turn: a fresh "
                                              "map per query after one turn in place; gt: GT map and pose, faster.")] = "tour",
    runs: Annotated[int, typer.Option("--runs", help="Independent closed-loop runs of the same queries: TSR per run, "
                                      "mean and min-max.")] = 1,
    realistic: Annotated[bool, typer.Option("--realistic", help="The simulator's lidar range noise and wheel slip at "
                                            "real-robot values (config/sim.py REALISTIC_NOISE).")] = False,
    seed: Annotated[Optional[list[int]], typer.Option("--seed", help="Run only the picked queries of this world "
                                                      "(repeatable; 100, 101 or 102): the same queries as in the "
                                                      "whole run.")] = None,
    config: Annotated[Optional[Path], typer.Option("--config", "-c", help="YAML config.")] = None,
    report: ReportOpt = Path("out/bench_motion.json"),
) -> None:
    """Closed-loop TSR, trajectory length, plan + smooth p50/p95, command -> trajectory latency, limit violations.

    TSR: each query's text drives the simulated robot (mapg sim --live world of its seed) from the
    query's pose through the mapping, grounding, planner and control nodes; success = within 0.25 m
    of the ground-truth nav pose, no collision. The map comes from an operator's teleop tour of the
    world (--localisation tour), or from one turn in place at the query's pose (turn); gt uses the
    GT map and pose instead of the mapping node (see bench/motion.py). The tour's live maps are
    saved next to the report (REPORT_maps/sSEED.pgm + .yaml), the worlds' GT maps in cache/bench_motion.

    Examples:

      mapg bench motion --queries 20

      mapg bench motion --runs 3 --queries 20 --realistic

      mapg bench motion --queries 0 --no-latency --pairs 100

      mapg bench motion --seed 100 --no-latency --pairs 5   # one world's queries again
    """
    from rich.table import Table

    from mapg_robot.bench.motion import run_bench, summary_rows
    from mapg_robot.bench.motion_diag import cause, miss_table
    from mapg_robot.cli.common import load

    rows_path = None if report is None else report.with_suffix(".rows.jsonl")  # each row as it comes (long runs)
    if rows_path is not None:
        rows_path.parent.mkdir(parents=True, exist_ok=True)
        rows_path.write_text("")

    def on_run(r: dict) -> None:
        if rows_path is not None:
            with rows_path.open("a") as fh:
                fh.write(json.dumps(r, default=str) + "\n")
        ok = "[green]ok[/]" if r["success"] else f"[red]fail[/] ({cause(r)})"
        console.print(f"{ok} run {r.get('run', 0)} {r['id']}: {r['text']!r} -> {r['status']}, GT error "
                      f"{r.get('error_gt_m', float('nan')):.2f} m, {r.get('collisions', 0)} collisions", highlight=False)

    from mapg_robot.errors import MapgError

    from mapg_robot.bench.motion import PROTOCOLS

    if localisation not in PROTOCOLS:
        raise MapgError(f"--localisation must be one of {', '.join(PROTOCOLS)} (got '{localisation}')")
    cfg = load(config)
    if realistic:
        from mapg_robot.config.sim import realistic_noise

        cfg = cfg.model_copy(update={"sim": cfg.sim.model_copy(update={"noise": realistic_noise(cfg.sim.noise)})})
    res = run_bench(cfg, n_queries=queries, pairs=pairs, latency=latency, localisation=localisation,
                    on_run=on_run, maps_dir=report.with_name(report.stem + "_maps"), runs=runs,
                    only_seeds=tuple(seed or ()))
    res["meta"]["noise"] = cfg.sim.noise.model_dump()
    table = Table(title="Motion: closed loop and trajectories", caption=f"load average {res['meta']['load_average'][0]:.1f} "
                  f"on {res['meta']['cpus']} CPUs; {res['meta']['wall_s']:.0f} s")
    for c in ("metric", "value", "target"):
        table.add_column(c, justify="left" if c == "metric" else "right")
    for row in summary_rows(res):
        table.add_row(*row)
    console.print(table)
    stages = (res.get("latency") or {}).get("stages_ms") or {}
    if stages:  # bench/motion_live.stages: where the command's time went
        st = Table(title="Command -> first trajectory by stage (ms; a stage's p95 is its own, they do not add up)")
        for c in ("stage", "p50", "p95", "max"):
            st.add_column(c, justify="left" if c == "stage" else "right")
        for name, v in stages.items():
            st.add_row(name.replace("_", " "), *("-" if v[k] is None else f"{v[k]:.1f}" for k in ("p50", "p95", "max")))
        console.print(st)
    skipped = (res.get("tsr") or {}).get("skipped_unreachable_start") or []
    if skipped:
        console.print(f"left out (start pose unreachable from the world's start with the footprint + "
                      f"operator margin): {', '.join(skipped)}", highlight=False)
    misses = miss_table((res.get("tsr") or {}).get("runs") or [])
    if misses:
        mt = Table(title="Misses (details per row in the report's tsr.runs[*].diag)")
        for c in ("run", "query", "text", "status", "GT error (m)", "likeliest cause"):
            mt.add_column(c)
        for row in misses:
            mt.add_row(*row)
        console.print(mt)
    write_report(report, res)


@app.command("speech")
def speech(
    half: Annotated[str, typer.Option("--half", help="Corpus half (tests/data/speech_corpus): test (held out) or "
                                      "tune (what --calibrate fits on).")] = "test",
    voices: Annotated[Optional[str], typer.Option("--voices", help="espeak-ng voices, comma-separated (default: "
                                                  "conditions.json, 6 voices with en-gb).", show_default=False)] = None,
    speeds: Annotated[Optional[str], typer.Option("--speeds", help="Words per minute, comma-separated (default "
                                                  "130,160,190).", show_default=False)] = None,
    snr: Annotated[Optional[str], typer.Option("--snr", help="Noise conditions KIND:DB comma-separated, e.g. "
                                               "white:20,pink:10 (the default); 'none' for clean only.",
                                               show_default=False)] = None,
    per_condition: Annotated[Optional[int], typer.Option("--per-condition", help="Commands per condition, rotating "
                                                         "through the half (default: all).", show_default=False)] = None,
    calibrate: Annotated[bool, typer.Option("--calibrate", help="Fit the accept/confirm/reject decision on these "
                                            "rows (use --half tune) and print the speech.* settings.")] = False,
    rows: Annotated[Optional[Path], typer.Option("--rows", help="Score the rows (JSON lines) of an earlier run "
                                                 "instead of decoding (REPORT.rows.jsonl).", show_default=False)] = None,
    cache: Annotated[Path, typer.Option("--cache", help="Folder for the synthesised WAVs.")] = Path("cache/speech"),
    report: ReportOpt = Path("out/bench_speech.json"),
) -> None:
    """Offline speech on espeak-ng voices, speeds and noise: accuracy, false rejects / accepts per condition.

    Accuracy counts a command whose transcript parses like the reference and is accepted or confirmed;
    a false reject is an in-grammar command rejected; a false accept an out-of-grammar sentence sent
    unasked. Rows are written as they come to REPORT.rows.jsonl.

    Examples:

      mapg bench speech --per-condition 8
      mapg bench speech --half tune --calibrate
      mapg bench speech --voices en-gb,en-us --speeds 160 --snr none
    """

    from rich.table import Table

    from mapg_robot.bench.speech import bench_speech

    noise = None if snr is None else [] if snr.strip().lower() == "none" else [
        (k, float(v)) for k, v in (part.split(":") for part in snr.split(","))]
    rows_out = report.with_suffix(".rows.jsonl") if report is not None and rows is None else None
    fh = rows_out.open("w") if rows_out is not None else None
    if rows_out is not None:
        rows_out.parent.mkdir(parents=True, exist_ok=True)
    try:
        res = bench_speech(cache, half=half, voices=voices.split(",") if voices else None,
                           speeds=[int(s) for s in speeds.split(",")] if speeds else None, noise=noise,
                           per_condition=per_condition, calibrate=calibrate, rows_path=rows,
                           on_row=(lambda r: (fh.write(json.dumps(r) + "\n"), fh.flush())) if fh else None)
    finally:
        if fh is not None:
            fh.close()
    sc = res["score"]
    t = Table(title=f"speech, {half} half")
    for col in ("condition", "n", "accuracy", "confirm", "false rej", "wrong sent", "WER", "oog n", "false acc"):
        t.add_column(col, justify="left" if col == "condition" else "right")
    for r in sc["per_condition"] + [dict(sc["overall"], condition="all")]:
        cmd = [f"{r[k]:.3f}" if r["n"] else "" for k in ("accuracy", "confirm", "false_rejects", "wrong_sent", "wer")]
        t.add_row(r["condition"], str(r["n"]), *cmd, str(r["oog_n"] or ""),
                  f"{r['false_accepts']:.3f}" if r["oog_n"] else "")
    console.print(t)
    for v in sc["per_voice"]:
        console.print(f"{v['voice']}: accuracy {v['accuracy']:.3f}, false rejects {v['false_rejects']:.3f}, "
                      f"false accepts {v['false_accepts']:.3f} ({v['n']} + {v['oog_n']} utterances)", highlight=False)
    console.print(f"latency p50 {sc['latency_p50_s']:.2f} s p95 {sc['latency_p95_s']:.2f} s wall, CPU p50 "
                  f"{sc['cpu_p50_s']:.2f} s p95 {sc['cpu_p95_s']:.2f} s per utterance", highlight=False)
    if "calibration" in res:
        c = res["calibration"]
        console.print(f"calibration on {c['good']} right, {c['oog']} out-of-grammar, {c['wrong']} misrecognised "
                      f"utterances ({c['engine']}): speech.{c['prefix']}decision_weights "
                      f"{[round(w, 4) for w in c['decision_weights']]}, {c['prefix']}accept_confidence "
                      f"{c['accept_confidence']:.4f}, {c['prefix']}reject_confidence {c['reject_confidence']:.4f}",
                      highlight=False)
    write_report(report, res)


@app.command("slam")
def slam(
    logs: Annotated[Optional[Path], typer.Option("--logs", help="Folder of real logs: CARMEN .clf/.clf.bz2, ROS 1 "
                                                 ".bag, ROS 2 bags, .mcap (default ../shared/data/radish of the repo).",
                                                 show_default=False)] = None,
    only: Annotated[Optional[str], typer.Option("--only", help="Only these logs (comma-separated names, e.g. intel).")] = None,
    config: Annotated[Optional[Path], typer.Option("--config", "-c", help="Passed to every `mapg map` as -c (default: "
                                                   "none, mapg map configures itself).")] = None,
    cache: Annotated[Path, typer.Option("--cache", help="Converted logs, map folders (maps/NAME) and mapg map output "
                                        "(NAME.map.log).")] = Path("cache/bench_slam"),
    pictures: Annotated[Optional[Path], typer.Option("--pictures", help="Copy each map.png to DIR/NAME_map.png.")] = None,
    drift_yaw_deg_s: Annotated[Optional[float], typer.Option(
        "--drift-yaw-deg-s", help="Also map a copy of each log whose wheel odometry turns this much more per second "
                                  "(bench/slam_drift.py) and say how far its keyframes are from the clean map's.",
        show_default=False)] = None,
    drift_scale: Annotated[float, typer.Option("--drift-scale", help="... and travels this much farther per metre "
                                               "(with --drift-yaw-deg-s).")] = 0.03,
    report: ReportOpt = Path("out/bench_slam.json"),
) -> None:
    """Map every real log of a folder with `mapg map` (a subprocess, as a user runs it) and score the maps.

    Per log: scans, keyframes, loop closures accepted/rejected, log duration,
    mapping wall time, real-time factor; map consistency without ground truth
    (wall points against those of keyframes more than 30 s away, facing the
    same way: point-to-wall distance of re-observed points, mean / median /
    p90, and the re-observed fraction; crisp = against all other keyframes);
    the relations error where NAME.relations, NAME.clf.relations or
    NAME.relations.txt sits next to the log. Logs other than .mcap are
    converted into the cache first (again only when the source is newer). A
    failed log is a row with its error; the exit code is then 1. With
    --drift-yaw-deg-s each log gets a second row, NAME+drift-...: the same
    scans with drifting wheel odometry, and its keyframes' mean / max distance
    from the clean row's trajectory after a rigid alignment.

    Examples:

      mapg bench slam

      mapg bench slam --only intel -c configs/mapping_intel.yaml --pictures out

      mapg bench slam --only fr-clinic_robotlaser --drift-yaw-deg-s 0.5
    """
    from rich.markup import escape
    from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from mapg_robot.bench.slam import DEFAULT_LOGS, run_bench, table_rows
    from mapg_robot.errors import MapgError

    from mapg_robot.bench.slam_drift import DriftModel

    if config is not None:
        load(config)  # a bad config is one sentence now, not one per log after converting them all
    drift = None if drift_yaw_deg_s is None else DriftModel(yaw_bias_deg_s=drift_yaw_deg_s, scale_error=drift_scale)
    names = [n.strip() for n in only.split(",") if n.strip()] if only else None

    def on_start(i: int, n: int, src) -> None:  # noqa: ANN001 - LogSource
        console.rule(f"[bold][{i + 1}/{n}] {escape(src.name)}[/] ({escape(str(src.path))})")

    class _ConvertBar:  # a transient bar while one log converts
        def __init__(self, src) -> None:  # noqa: ANN001
            self.bar, self.task, self.name = None, None, src.name

        def __call__(self, done: int, total: int | None) -> None:
            if self.bar is None:
                self.bar = Progress(TextColumn(f"converting {escape(self.name)}"), BarColumn(), DownloadColumn(),
                                    TimeElapsedColumn(), console=console, transient=True)
                self.bar.start()
                self.task = self.bar.add_task("convert", total=total)
            self.bar.update(self.task, completed=done, total=total)

        def close(self) -> None:
            if self.bar is not None:
                self.bar.stop()

    def on_row(r: dict) -> None:
        if r["status"] == "ok":
            heads, (cells,) = table_rows([r])
            c = dict(zip(heads, cells))
            console.print(f"{r['name']}: {c['keyframes']} keyframes, {c['closures acc/rej']} closures, "
                          f"x{c['x real time']} real time, revisit mean / median / p90 "
                          f"{c['revisit mean / median / p90 (cm)']} cm over {c['re-observed']} re-observed"
                          + (f", keyframes {c['vs clean mean / max (m)']} m mean / max from the clean map"
                             if r.get("drift") else ""), highlight=False)
        else:
            console.print(f"[red]{escape(r['name'])} failed:[/] {escape(str(r['error']))}", highlight=False)

    res = run_bench(logs or DEFAULT_LOGS, cache, names, config, pictures, echo=True, on_start=on_start,
                    on_row=on_row, convert_progress=_ConvertBar, drift=drift)
    headers, cells = table_rows(res["logs"])
    table = Table(title="SLAM on real logs", caption=res["meta"]["metric"])
    for h in headers:
        table.add_column(h, justify="left" if h in ("log", "status") else "right", overflow="fold")
    for row in cells:
        table.add_row(*(escape(c) for c in row))
    console.print(table)
    for r in res["logs"]:
        if r["status"] != "ok":
            console.print(f"[red]{escape(r['name'])} failed:[/] {escape(str(r['error']))}", highlight=False)
    write_report(report, res)
    failed = res["meta"]["failed"]
    if failed:
        raise MapgError(f"{len(failed)} of {len(res['logs'])} logs failed: "
                        + "; ".join(f"{r['name']} ({r['error']})" for r in res["logs"] if r["status"] != "ok"))
