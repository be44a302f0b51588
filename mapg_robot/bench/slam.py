"""SLAM benchmark on real logs: every log under a folder mapped exactly as a user maps it.

    report = run_bench(Path("../shared/data/radish"), Path("cache/bench_slam"))
    headers, cells = table_rows(report["logs"])

For each log (CARMEN .clf / .clf.bz2 / .clf.gz / .log, ROS 1 .bag, ROS 2 bag directories or .db3,
and .mcap files used as they are):
1. conversion into `CACHE/NAME.mcap` (`mapg_robot.convert`, the code of `mapg convert`), skipped
   when that MCAP is newer than its source;
2. `mapg map CACHE/NAME.mcap --out CACHE/maps/NAME [-c CONFIG]` as a subprocess (`map_run`; the command a
   user runs; with a terminal its own progress is shown on a pseudo-terminal, and its output is
   kept in `CACHE/NAME.map.log`);
3. the folder read back: scans, keyframes, loop closures accepted / rejected, log duration, mapping
   wall time and real-time factor (summary.json), the ground-truth-free map consistency of
   `mapg_robot.eval.map_quality` (pose_graph.npz), and the Freiburg relations error
   (`mapg_robot.eval.relations`) when a relations file sits next to the log (`NAME.relations`,
   `NAME.clf.relations` or `NAME.relations.txt`).
A log that fails (conversion or `mapg map` exits non-zero) is a row with its one-sentence error;
the others still run.

With a drift model (`run_bench(drift=DriftModel(...))`, `mapg bench slam --drift-yaw-deg-s 0.5`), each
log that mapped is followed by a second row, NAME+drift-...: a copy of its MCAP whose wheel odometry
carries the drift (`bench/slam_drift.py`, cached as `CACHE/NAME.drift-....mcap`), mapped the same way,
with how far its keyframes are from the clean row's trajectory after a rigid alignment (mean / max, m).
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

from mapg_robot.bench.map_run import map_command, run_map
from mapg_robot.errors import MapgError

REPO = Path(__file__).resolve().parents[2]
DEFAULT_LOGS = REPO.parent / "shared" / "data" / "radish"
DEFAULT_CACHE = Path("cache/bench_slam")
RELATIONS_NAMES = ("{name}.relations", "{name}.clf.relations", "{name}.relations.txt")
CARMEN_SUFFIXES = (".clf", ".clf.bz2", ".clf.gz", ".carmen", ".carmen.bz2", ".carmen.gz", ".log", ".log.bz2", ".log.gz")


class ConvertProgress(Protocol):
    """A conversion's progress display: called with (done, total) as mapg_robot.convert reports it,
    closed when the conversion ends."""

    def __call__(self, done: int, total: int | None) -> None: ...

    def close(self) -> None: ...



@dataclass(frozen=True)
class LogSource:
    name: str   # row name, also the cached MCAP's and the map folder's name
    path: Path  # the file or ROS 2 bag directory
    kind: str   # "carmen" | "ros1" | "ros2" | "mcap"


def _kind_of(path: Path) -> str | None:
    """What a folder entry is as a bench input, None when it is not a log (README, LICENSE, relations ...)."""
    low = path.name.lower()
    if path.is_dir():
        return "ros2" if (path / "metadata.yaml").is_file() else None
    if low.endswith(".mcap"):
        from mapg_robot.convert.detect import _ros2_dir_of

        return None if _ros2_dir_of(path) is not None else "mcap"  # a bag's storage file: the bag is the log
    if low.endswith(".bag"):
        return "ros1"
    if low.endswith(".db3"):
        from mapg_robot.convert.detect import _ros2_dir_of

        return None if _ros2_dir_of(path) is not None else "ros2"
    if low.endswith(CARMEN_SUFFIXES):
        if low.endswith((".log", ".log.bz2", ".log.gz")):  # .log is a common name: only CARMEN content counts
            return "carmen" if _carmen_content(path) else None
        return "carmen"
    return None


def _carmen_content(path: Path) -> bool:
    """True when the first lines of a (possibly bzip2/gzip-compressed) file are CARMEN records."""
    import bz2
    import gzip

    from mapg_robot.convert.detect import _looks_like_carmen

    low = path.name.lower()
    opener = bz2.open if low.endswith(".bz2") else gzip.open if low.endswith(".gz") else open
    try:
        with opener(path, "rb") as fh:
            return _looks_like_carmen(fh.read(4096))
    except (OSError, EOFError, ValueError):
        return False


def discover_logs(logs_dir: Path, only: Sequence[str] | None = None) -> list[LogSource]:
    """The logs directly under `logs_dir` (sorted by name), or only those named in `only`."""
    from mapg_robot.convert.detect import output_stem

    logs_dir = Path(logs_dir)
    if not logs_dir.is_dir():
        raise MapgError(f"logs folder {logs_dir} does not exist")
    found: dict[str, LogSource] = {}
    for entry in sorted(logs_dir.iterdir()):
        kind = _kind_of(entry)
        if kind is None:
            continue
        name = output_stem(entry)
        if name in found:  # intel.clf next to intel.clf.bz2: keep both, apart
            name = entry.name
        found[name] = LogSource(name, entry, kind)
    if only:
        missing = [n for n in only if n not in found]
        if missing:
            raise MapgError(f"no log named {', '.join(missing)} under {logs_dir} "
                            f"(found: {', '.join(found) or 'none'})")
        return [found[n] for n in only]
    if not found:
        raise MapgError(f"{logs_dir} holds no logs (CARMEN .clf, ROS 1 .bag, ROS 2 bag or .mcap)")
    return list(found.values())


def relations_for(src: LogSource) -> Path | None:
    """The relations file next to a log, if any."""
    for pattern in RELATIONS_NAMES:
        p = src.path.parent / pattern.format(name=src.name)
        if p.is_file():
            return p
    return None


def _mtime(path: Path) -> float:
    if path.is_dir():
        return max([p.stat().st_mtime for p in path.rglob("*") if p.is_file()] + [path.stat().st_mtime])
    return path.stat().st_mtime


def ensure_mcap(src: LogSource, cache_dir: Path,
                progress: ConvertProgress | None = None) -> tuple[Path, bool, str | None]:
    """(MCAP to map, converted now?, warning): .mcap as is, others converted into `cache_dir/NAME.mcap`
    unless that file is newer than the source. MapgError with one sentence when the conversion fails;
    a truncated source converts what came before the damage, with a warning."""
    if src.kind == "mcap":
        return src.path, False, None
    out = Path(cache_dir) / f"{src.name}.mcap"
    if out.is_file() and out.stat().st_mtime > _mtime(src.path):
        return out, False, None
    from mapg_robot.convert import TruncatedInputError, convert

    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        convert(src.path, out, progress=progress)
    except TruncatedInputError as exc:  # what came before the damage is converted and usable
        if not out.is_file():
            raise
        return out, True, str(exc)
    return out, True, None


def relations_result(map_dir: Path, relations_path: Path) -> dict[str, Any]:
    """The relations error of the folder's trajectory.tum ({'error': sentence} when it cannot be scored)."""
    from mapg_robot.eval.relations import load_relations, relations_error
    from mapg_robot.eval.trajectory import load_tum

    try:
        res = relations_error(load_tum(map_dir / "trajectory.tum"), load_relations(relations_path))
    except MapgError as exc:
        return {"file": str(relations_path), "error": str(exc)}
    return {"file": str(relations_path), **res.to_dict()}


def read_map_dir(map_dir: Path, relations_path: Path | None = None) -> dict[str, Any]:
    """The row numbers of a `mapg map` folder: summary.json, map consistency, relations error."""
    from mapg_robot.eval.map_quality import quality_from_map_dir

    map_dir = Path(map_dir)
    try:
        summary = json.loads((map_dir / "summary.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise MapgError(f"{map_dir} has no readable summary.json ({exc.__class__.__name__})") from None
    fs = summary.get("frontend_stats") or {}
    mapper = summary.get("mapper") or {}
    t0 = time.perf_counter()
    quality = quality_from_map_dir(map_dir)
    row = {
        "scans": fs.get("scans", fs.get("frames", mapper.get("steps"))),
        "keyframes": summary.get("keyframes"),
        "closures_accepted": summary.get("loop_closures_accepted"),
        "closures_rejected": summary.get("loop_closures_rejected"),
        "log_duration_s": summary.get("log_duration_s"),
        "wall_s": summary.get("wall_s"),
        "real_time_factor": summary.get("real_time_factor"),
        "frontend": summary.get("frontend"),
        "quality": quality.summary(),
        "quality_s": time.perf_counter() - t0,
        "worst_keyframes": quality.worst_keyframes(5),
        "relations": relations_result(map_dir, relations_path) if relations_path is not None else None,
    }
    return row


def _map_and_read(row: dict[str, Any], mcap: Path, map_dir: Path, config: Path | None, log_path: Path, echo: bool,
                  relations: Path | None) -> bool:
    """`mapg map` of one MCAP into `map_dir` and the folder's numbers into `row`; False (and the row's
    error) when it failed."""
    cmd = map_command(mcap, map_dir, config)
    row["command"] = " ".join(["mapg", *cmd[3:]])
    run = run_map(cmd, log_path, echo=echo)
    row.update(process_wall_s=run.wall_s, map_log=str(run.log_path), returncode=run.returncode)
    if run.returncode != 0:
        row["error"] = run.error
        return False
    try:
        row.update(read_map_dir(map_dir, relations))
    except MapgError as exc:
        row["error"] = str(exc)
        return False
    return True


def bench_log(src: LogSource, cache_dir: Path, config: Path | None = None, echo: bool = False,
              convert_progress: ConvertProgress | None = None, pictures: Path | None = None) -> dict[str, Any]:
    """One row: convert if needed, `mapg map` in a subprocess, read the folder. Never raises MapgError:
    a failure is the row's `error`."""
    cache_dir = Path(cache_dir)
    map_dir = cache_dir / "maps" / src.name
    row: dict[str, Any] = {"name": src.name, "source": str(src.path), "kind": src.kind, "status": "failed",
                           "error": None, "mcap": None, "converted": False, "map_dir": str(map_dir),
                           "config": str(config) if config is not None else None}
    rel = relations_for(src)
    row["relations_file"] = str(rel) if rel is not None else None
    try:
        t0 = time.perf_counter()
        mcap, converted, warning = ensure_mcap(src, cache_dir, convert_progress)
        row.update(mcap=str(mcap), converted=converted, convert_s=time.perf_counter() - t0 if converted else 0.0,
                   convert_warning=warning)
    except MapgError as exc:
        row["error"] = f"conversion failed: {exc}"
        return row
    finally:
        if convert_progress is not None:  # a progress display ends with the conversion
            convert_progress.close()
    if not _map_and_read(row, mcap, map_dir, config, cache_dir / f"{src.name}.map.log", echo, rel):
        return row
    if pictures is not None and (map_dir / "map.png").is_file():
        pictures.mkdir(parents=True, exist_ok=True)
        dst = pictures / f"{src.name}_map.png"
        shutil.copyfile(map_dir / "map.png", dst)
        row["picture"] = str(dst)
    row["status"] = "ok"
    return row


def bench_drift(clean: dict[str, Any], cache_dir: Path, drift, config: Path | None = None,
                echo: bool = False) -> dict[str, Any]:
    """The drift row of a clean row that mapped (module doc); never raises MapgError."""
    from mapg_robot.bench.slam_drift import compare_to_clean, drift_tag, drifted_copy

    cache_dir = Path(cache_dir)
    name = f"{clean['name']}+{drift_tag(drift)}"
    map_dir = cache_dir / "maps" / name
    row: dict[str, Any] = {"name": name, "source": clean["mcap"], "kind": "drift", "status": "failed", "error": None,
                           "map_dir": str(map_dir), "config": clean["config"], "relations_file": None,
                           "drift": {"model": asdict(drift), "clean": clean["name"]}}
    try:
        mcap, report = drifted_copy(Path(clean["mcap"]), cache_dir, drift)
    except MapgError as exc:
        row["error"] = f"drifted copy failed: {exc}"
        return row
    row["mcap"] = str(mcap)
    row["drift"].update(odom_topic=report["odom_topic"], odom_final_offset_m=report["final_offset_m"],
                        odom_final_offset_deg=report["final_offset_yaw_deg"])
    if not _map_and_read(row, mcap, map_dir, config, cache_dir / f"{name}.map.log", echo, None):
        return row
    try:
        err = compare_to_clean(map_dir / "keyframes.tum", Path(clean["map_dir"]) / "trajectory.tum")
    except MapgError as exc:
        row["error"] = str(exc)
        return row
    row["drift"].update(vs_clean_mean_m=err.ate_mean_m, vs_clean_max_m=err.ate_max_m, vs_clean_matched=err.matched_poses)
    row["status"] = "ok"
    return row


METRIC = ("map consistency without ground truth (mapg_robot/eval/map_quality.py): wall points (with a normal from "
          "their own scan) against the wall points of every keyframe more than {window:g} s away in time; match = "
          "nearest facing the same way, re-observed when within {cap:g} m; distance = point-to-wall; mean / median "
          "/ p90 over re-observed wall points, re-observed fraction of the wall points; crisp = the same against "
          "all other keyframes")


def run_bench(logs_dir: Path = DEFAULT_LOGS, cache_dir: Path = DEFAULT_CACHE, only: Sequence[str] | None = None,
              config: Path | None = None, pictures: Path | None = None, echo: bool = False,
              on_start: Callable[[int, int, LogSource], None] | None = None,
              on_row: Callable[[dict[str, Any]], None] | None = None,
              convert_progress: Callable[[LogSource], ConvertProgress | None] | None = None,
              drift=None) -> dict[str, Any]:
    """Every log under `logs_dir` (or `only` these names): the report {meta, logs: [row]}; `drift`: a
    `slam_drift.DriftModel`, each log that mapped gets its drift row too (module doc)."""
    from mapg_robot.eval.map_quality import CAP_M, WINDOW_S

    if config is not None and not Path(config).is_file():
        raise MapgError(f"config {config} does not exist")
    sources = discover_logs(logs_dir, only)
    t0 = time.perf_counter()
    rows = []
    for i, src in enumerate(sources):
        if on_start:
            on_start(i, len(sources), src)
        row = bench_log(src, cache_dir, config, echo=echo, pictures=pictures,
                        convert_progress=convert_progress(src) if convert_progress else None)
        rows.append(row)
        if on_row:
            on_row(row)
        if drift is not None and row["status"] == "ok":
            rows.append(bench_drift(row, cache_dir, drift, config, echo=echo))
            if on_row:
                on_row(rows[-1])
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    meta = {"logs_dir": str(logs_dir), "cache_dir": str(cache_dir), "config": str(config) if config else None,
            "metric": METRIC.format(window=WINDOW_S, cap=CAP_M), "wall_s": time.perf_counter() - t0,
            "cpus": os.cpu_count(), "load_average": list(load), "python": platform.python_version(),
            "machine": platform.machine(), "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "failed": [r["name"] for r in rows if r["status"] != "ok"],
            "drift": None if drift is None else asdict(drift)}
    return {"meta": meta, "logs": rows}


def _f(v: Any, fmt: str, scale: float = 1.0) -> str:
    if v is None:
        return "n/a"
    return format(int(v), fmt) if fmt == "d" else format(float(v) * scale, fmt)


COLUMNS = ("log", "scans", "keyframes", "closures acc/rej", "duration (s)", "wall (s)", "x real time",
           "revisit mean / median / p90 (cm)", "re-observed", "crisp (cm)", "relations (m, deg)",
           "vs clean mean / max (m)", "status")


def table_rows(rows: Sequence[dict[str, Any]]) -> tuple[tuple[str, ...], list[list[str]]]:
    """(headers, cells) of the per-log table; a failed log keeps its name, status 'failed' (its error
    is the row's `error`)."""
    cells = []
    for r in rows:
        q = r.get("quality") or {}
        rel = r.get("relations")
        rel_s = "n/a"
        if rel and "trans_mean_m" in rel:
            rel_s = f"{rel['trans_mean_m']:.3f}, {rel['rot_mean_deg']:.2f} ({rel['count_scored']})"
        acc, rej = r.get("closures_accepted"), r.get("closures_rejected")
        dr = r.get("drift") or {}
        vs_clean = "n/a" if dr.get("vs_clean_mean_m") is None else \
            f"{dr['vs_clean_mean_m']:.2f} / {dr['vs_clean_max_m']:.2f}"
        revisit = "n/a" if q.get("mean_m") is None else " / ".join(
            _f(q.get(k), ".2f", 100) for k in ("mean_m", "median_m", "p90_m"))
        cells.append([
            r["name"], _f(r.get("scans"), "d"), _f(r.get("keyframes"), "d"),
            "n/a" if acc is None else f"{acc}/{rej}", _f(r.get("log_duration_s"), ".0f"), _f(r.get("wall_s"), ".1f"),
            _f(r.get("real_time_factor"), ".1f"), revisit, _f(q.get("reobserved_fraction"), ".1%"),
            _f(q.get("crisp_mean_m"), ".2f", 100), rel_s, vs_clean, "ok" if r["status"] == "ok" else "failed",
        ])
    return COLUMNS, cells
