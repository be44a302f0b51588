"""`mapg bench bandwidth`: bytes/s per topic across the robot -> edge link, raw vs compressed, and the mapping
quality with compressed inputs (bench/bandwidth.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from mapg_robot.cli.bench_report import ReportOpt, write_report
from mapg_robot.cli.common import console, load


def _base(topic: str, suffix: str) -> str:
    for end in ("/compressedDepth", "/compressed", suffix):
        if topic.endswith(end):
            return topic[: -len(end)]
    return topic


def bandwidth(
    log: Annotated[Path, typer.Argument(help="The MCAP log (with its .gt.json for the mapping quality).")] = Path(
        "logs/default.mcap"),
    rate: Annotated[float, typer.Option("--rate", help="Replay speed (bytes/s are per second of log time).")] = 2.0,
    duration: Annotated[Optional[float], typer.Option("--duration", help="Replay only this many seconds of the "
                                                      "log (default: all of it).", show_default=False)] = None,
    decimate: Annotated[Optional[list[str]], typer.Option("--decimate", help="TOPIC=N: also measure compressed with "
                                                          "this topic at 1 in N (repeatable).", show_default=False)] = None,
    quality: Annotated[bool, typer.Option("--quality/--no-quality", help="Also map the log offline with each "
                                          "mode's inputs (ATE, objects).")] = True,
    live: Annotated[bool, typer.Option("--live", help="Also run the live mapping node on the edge router during "
                                       "each replay and score its map.")] = False,
    config: Annotated[Optional[Path], typer.Option("--config", "-c", help="YAML config (its compress section is "
                                                   "the compressed mode's).")] = None,
    report: ReportOpt = Path("out/bench_bandwidth.json"),
) -> None:
    """Bytes/s per topic across a relayed robot router -> edge router link while the log is replayed (raw, then
    through `mapg node compress` / `mapg node republish`), and keyframe ATE / objects mapped from each.

    The edge subscribes to what its mapping node reads; the link total is counted by a TCP relay between the
    two routers (Zenoh framing included).

    Examples:

      mapg bench bandwidth --decimate /zed/zed_node/depth/depth_registered=2

      mapg bench bandwidth --duration 20 --no-quality

      mapg bench bandwidth --live
    """
    from rich.table import Table

    from mapg_robot.bench.bandwidth import default_modes, run_bench
    from mapg_robot.errors import MapgError

    dec: dict[str, int] = {}
    for item in decimate or []:
        topic, sep, n = item.partition("=")
        if not sep or not n.strip().isdigit() or int(n) < 1:
            raise MapgError(f"--decimate takes TOPIC=N with a whole N >= 1 (got '{item}')")
        dec[topic.strip()] = int(n)
    if rate <= 0 or (duration is not None and duration <= 0):
        raise MapgError("--rate and --duration must be positive")
    cfg = load(config)
    res = run_bench(log, cfg, default_modes(dec), rate, duration, quality, live,
                    progress=lambda s: console.print(s, highlight=False))
    modes = res["modes"]
    suffix = cfg.compress.throttle_suffix
    rows: dict[str, dict[str, str]] = {}
    for name, run in modes.items():
        for topic, v in run["topics"].items():
            if v["on_link"]:
                rows.setdefault(_base(topic, suffix), {})[name] = f"{v['bytes_per_s'] / 1e3:.1f} kB/s, {v['hz']:.1f} Hz"
    t = Table(title=f"Across the link: {log} replayed at {rate:g}x (per second of log time)",
              caption=f"load average {res['load_average'][0]:.1f} on {res['cpus']} CPUs; kB = 1000 bytes")
    t.add_column("topic")
    for name in modes:
        t.add_column(name, justify="right")
    for topic in sorted(rows, key=lambda k: -max(modes[m]["topics"].get(k, {}).get("bytes_per_s", 0) for m in modes)):
        t.add_row(topic, *(rows[topic].get(m, "-") for m in modes))
    t.add_row("payload, all topics", *(f"{r['payload_bytes_per_s'] / 1e3:.1f} kB/s" for r in modes.values()))
    t.add_row("link (relay, robot -> edge)", *(f"{r['link_down_bytes_per_s'] / 1e3:.1f} kB/s = "
                                                f"{r['link_down_bytes_per_s'] * 8 / 1e6:.2f} Mbit/s" for r in modes.values()))
    t.add_row("link (relay, edge -> robot)", *(f"{r['link_up_bytes_per_s'] / 1e3:.2f} kB/s" for r in modes.values()))
    console.print(t)
    for name, r in modes.items():
        if not r["settled"]:
            console.print(f"[yellow]{name}: not every message had arrived {30:g} s after the replay[/]")
    for key, title, last in (("quality", "offline, configs/mapping_scan2d.yaml", "codec ms / frame (p50)"),
                             ("live_quality", "the live mapping node on the edge router", "processed / dropped")):
        if not all(key in r for r in modes.values()):
            continue
        q = Table(title=f"Mapping with the edge's inputs ({title})")
        for c in ("mode", "keyframe ATE (cm)", "keyframes", "objects", "matched", "precision", "recall",
                  "colour agrees", "depth obstacle cells", last):
            q.add_column(c, justify="left" if c == "mode" else "right")
        for name, r in modes.items():
            v = r[key]
            ca = "-" if v["colour_agreement"] is None else f"{v['colour_agreement']:.2f} of {v['colour_rated']}"
            tail = (", ".join(f"{ms:.1f}" for ms in v["codec_ms_p50"].values()) or "-") if key == "quality" else \
                f"{v['processed']} / {v['dropped']}"
            q.add_row(name, f"{v['ate_rmse_m'] * 100:.2f}", str(v["keyframes"]), str(v["objects"]),
                      str(v["objects_matched"]), f"{v['precision']:.2f}", f"{v['recall']:.2f}", ca,
                      str(v["depth_obstacle_cells"]), tail)
        console.print(q)
    write_report(report, res)
