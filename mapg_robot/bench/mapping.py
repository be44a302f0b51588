"""Mapping benchmark: trajectory error and object-map quality per front end, seed and loop-closure mode.

    run = map_run(Path("logs/default.mcap"), "scan2d", closures=True)          # one run, in-process
    report = run_bench(("scan2d", "lidar3d", "rgbd"), (7, 1, 2, 3))            # the grid (one process per run)

For every run: the full `mapg map` stack (Mapper over the log, the preset
`configs/mapping_<frontend>.yaml`, loop closures on or switched off with
`mapping.pose_graph.loop_closure.enabled`), then against the simulator's sidecar `<log>.gt.json`:
- ATE RMSE (SE(3) Umeyama alignment, no scale, evo) and RPE over 1 m of travel of the optimised
  keyframe poses; for reference the same ATE of the raw front-end poses and of wheel odometry
  at the keyframe stamps;
- keyframes, loop closures accepted / rejected;
- real-time factor = log duration / wall time of read + decode + mapping (and per CPU second);
- object precision / recall / F1, median center error, median front error, label accuracy
  (`mapg_robot.eval.objects`, map aligned with the ATE's transform, 3D centers within 0.3 m).
The 2D-scan front end runs on the normal-profile logs (seed 7 = logs/default.mcap), the 3D
lidar and RGB-D ones on full-profile logs (`mapg sim --profile full`), simulated into
`cache_dir` when missing.
"""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError

FRONTENDS = ("scan2d", "lidar3d", "rgbd")
PROFILE = {"scan2d": "default", "lidar3d": "full", "rgbd": "full"}
DEFAULT_SEEDS = (7, 1, 2, 3)
MODES = ("odom", "closures")  # odom: loop closures disabled through config
#: issue 11: ATE with loop closures <= 1 cm for the 2D scans and <= 2 cm for the 3D lidar in the simulated
#: apartment, every seed (issue 3 asked 3 cm for both)
TARGET_ATE_M = {"scan2d": 0.01, "lidar3d": 0.02}
DEFAULT_LOG = Path("logs/default.mcap")
Progress = Callable[[str, float], None]  # (description, fraction done 0..1)


def sidecar(log: Path) -> Path:
    """`<log>.gt.json` next to a log (`x.mcap` -> `x.gt.json`)."""
    return log.with_suffix(".gt.json")


def log_for(seed: int, frontend: str, cache_dir: Path = Path("cache/logs"), default_log: Path = DEFAULT_LOG) -> Path:
    """The log a front end is measured on: seed 7's normal-profile log is the project's default log."""
    profile = PROFILE[frontend]
    if profile == "default" and seed == 7 and default_log.is_file():
        return default_log
    return Path(cache_dir) / f"apartment_s{seed}_{profile}.mcap"


def ensure_log(path: Path, seed: int, profile: str, progress: Progress | None = None) -> bool:
    """Simulate `path` (and its sidecar) with the default config unless both exist; True if simulated."""
    if path.is_file() and sidecar(path).is_file():
        return False
    from mapg_robot.config.app import load_config
    from mapg_robot.config.sim import SimConfig
    from mapg_robot.sim.record import simulate

    app = load_config(None)
    cfg = SimConfig.model_validate({**app.sim.model_dump(), "seed": seed, "profile": profile})
    path.parent.mkdir(parents=True, exist_ok=True)
    what = f"simulating seed {seed} ({profile}) -> {path}"
    simulate(cfg, app.robot, path, progress=(lambda f: progress(what, f)) if progress else None)
    return True


def load_preset(frontend: str, closures: bool, presets_dir: Path = Path("configs")):
    """AppConfig from `configs/mapping_<frontend>.yaml` (+ MAPG_* env), closures on or off."""
    from mapg_robot.config.app import load_config

    if frontend not in FRONTENDS:
        raise MapgError(f"unknown front end '{frontend}'; choose from {', '.join(FRONTENDS)}")
    cfg = load_config(Path(presets_dir) / f"mapping_{frontend}.yaml")
    cfg.mapping.odom.frontend = frontend
    cfg.mapping.pose_graph.loop_closure.enabled = closures
    return cfg


def _tum(kfs, attr: str) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    kfs = [k for k in kfs if getattr(k, attr) is not None]
    rows = np.zeros((len(kfs), 8))
    for r, kf in zip(rows, kfs):
        T = getattr(kf, attr)
        r[0], r[1:4], r[4:8] = kf.stamp_ns * 1e-9, T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()
    return rows


def _ate(est: np.ndarray, ref: np.ndarray) -> float | None:
    from mapg_robot.eval.trajectory import trajectory_errors

    if len(est) < 3:
        return None
    try:
        return trajectory_errors(est, ref, max_dt_s=0.05).ate_rmse_m
    except MapgError:
        return None


def map_run(log: Path, frontend: str, closures: bool, presets_dir: Path = Path("configs"),
            progress: Progress | None = None, max_duration_s: float | None = None) -> dict[str, Any]:
    """Map `log` with one front end (closures on/off) and score it against `<log>.gt.json`.

    `max_duration_s` maps only the first seconds of the log (a short window for tests)."""
    from mapg_robot.calibration import load_calibration
    from mapg_robot.eval.objects import aligned_object_quality
    from mapg_robot.eval.trajectory import load_tum, trajectory_errors
    from mapg_robot.logio.reader import read_messages, summary_counts
    from mapg_robot.mapping.pipeline import Mapper
    from mapg_robot.msgs.typestore import deserialize
    from mapg_robot.scenegraph.groundtruth import from_groundtruth

    gt_path = sidecar(Path(log))
    if not gt_path.is_file():
        raise MapgError(f"{log} has no ground-truth sidecar {gt_path}; the benchmark needs simulated logs")
    cfg = load_preset(frontend, closures, presets_dir)
    mapper = Mapper(cfg, load_calibration(cfg.robot.id))
    total = sum((summary_counts(log) or {}).values()) or None
    what = f"{frontend} {'closures' if closures else 'odometry only'}: {Path(log).name}"
    t0, c0 = time.perf_counter(), time.process_time()
    first = last = None
    for n, m in enumerate(read_messages(log), 1):
        first = m.log_time_ns if first is None else first
        if max_duration_s is not None and (m.log_time_ns - first) * 1e-9 > max_duration_s:
            break
        last = m.log_time_ns
        if not mapper.ignores(m.topic):
            mapper.feed(m.topic, deserialize(m.cdr, m.msgtype), m.log_time_ns)
        if progress and total and n % 500 == 0:
            progress(what, n / total)
    graph = mapper.finish()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    span = ((last or 0) - (first or 0)) * 1e-9

    ref, truth = load_tum(gt_path), json.loads(gt_path.read_text())
    est = mapper.keyframes_tum()  # keyframe ATE, the number this bench has always reported
    e = trajectory_errors(est, ref, max_dt_s=0.05)
    objects = aligned_object_quality(graph.objects.values(), est, from_groundtruth(truth, derive=False).objects.values(), ref)
    kfs, lcs = mapper.keyframes, mapper.pose_graph.loop_closures
    return {
        "frontend": frontend, "mode": "closures" if closures else "odom", "log": str(log),
        "seed": truth.get("seed"),
        "log_duration_s": span, "wall_s": wall, "cpu_s": cpu,
        "real_time_factor": span / wall if wall > 0 else None, "real_time_factor_cpu": span / cpu if cpu > 0 else None,
        "keyframes": len(kfs), "closures_accepted": sum(lc.accepted for lc in lcs),
        "closures_rejected": sum(not lc.accepted for lc in lcs),
        "ate_rmse_m": e.ate_rmse_m, "ate_max_m": e.ate_max_m, "rpe_trans_rmse_m": e.rpe_trans_rmse_m,
        "rpe_rot_rmse_deg": e.rpe_rot_rmse_deg, "matched_poses": e.matched_poses,
        "frontend_ate_rmse_m": _ate(_tum(kfs, "T_odom_base"), ref),
        "wheel_ate_rmse_m": _ate(_tum(kfs, "T_odom_base_wheel"), ref),
        "wheel_cal_ate_rmse_m": _ate(_tum(kfs, "T_odom_base_wheel_cal"), ref),  # after wheel_calibration.py
        "objects": objects.summary(),
        "frontend_stats": {k: v for k, v in vars(mapper.frontend.stats).items() if isinstance(v, (int, float))},
    }



# ---------------------------------------------------------------- the grid


def _worker(job: tuple[str, str, bool, str], q) -> None:
    """Spawned process: one map_run, its progress and result (or error text) through `q`."""
    log, frontend, closures, presets_dir = job
    try:
        q.put(("result", map_run(Path(log), frontend, closures, Path(presets_dir),
                                 progress=lambda d, f: q.put(("progress", d, f)))))
    except MapgError as exc:
        q.put(("error", str(exc)))
    except Exception as exc:  # noqa: BLE001 — reported to the parent as an internal error
        q.put(("internal", f"{exc.__class__.__name__}: {exc}"))


def map_run_isolated(log: Path, frontend: str, closures: bool, presets_dir: Path = Path("configs"),
                     progress: Progress | None = None) -> dict[str, Any]:
    """`map_run` in a fresh process: KISS-ICP's thread count is process-global (the first KissICP
    wins) and each front end's preset sets its own, so runs must not share a process to be timed."""
    import multiprocessing as mp
    import queue

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_worker, args=((str(log), frontend, closures, str(presets_dir)), q), daemon=True)
    p.start()
    try:
        while True:
            try:
                msg = q.get(timeout=1.0)
            except queue.Empty:
                if not p.is_alive():
                    raise RuntimeError(f"the mapping process for {log} ({frontend}) died with exit code {p.exitcode}")
                continue
            if msg[0] == "progress":
                if progress:
                    progress(msg[1], msg[2])
            elif msg[0] == "result":
                return msg[1]
            elif msg[0] == "error":
                raise MapgError(msg[1])
            else:
                raise RuntimeError(f"mapping {log} ({frontend}) failed: {msg[1]}")
    finally:
        p.join(timeout=30)
        if p.is_alive():
            p.terminate()


def _mean(vals) -> float | None:
    v = [x for x in vals if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


def summarize(runs: Sequence[dict]) -> list[dict[str, Any]]:
    """Per (front end, mode): means over seeds (max ATE too), closure totals, object means."""
    out = []
    for fe in FRONTENDS:
        for mode in MODES:
            rs = [r for r in runs if r["frontend"] == fe and r["mode"] == mode]
            if not rs:
                continue
            ob = [r["objects"] for r in rs]
            ates = [r["ate_rmse_m"] for r in rs]
            out.append({
                "frontend": fe, "mode": mode, "seeds": [r["seed"] for r in rs],
                "ate_rmse_m_mean": _mean(ates), "ate_rmse_m_max": max(ates),
                "rpe_trans_rmse_m_mean": _mean(r["rpe_trans_rmse_m"] for r in rs),
                "rpe_rot_rmse_deg_mean": _mean(r["rpe_rot_rmse_deg"] for r in rs),
                "frontend_ate_rmse_m_mean": _mean(r["frontend_ate_rmse_m"] for r in rs),
                "wheel_ate_rmse_m_mean": _mean(r["wheel_ate_rmse_m"] for r in rs),
                "keyframes": sum(r["keyframes"] for r in rs),
                "closures_accepted": sum(r["closures_accepted"] for r in rs),
                "closures_rejected": sum(r["closures_rejected"] for r in rs),
                "real_time_factor_mean": _mean(r["real_time_factor"] for r in rs),
                "real_time_factor_cpu_mean": _mean(r["real_time_factor_cpu"] for r in rs),
                **{f"object_{k}_mean": _mean(o[k] for o in ob) for k in
                   ("precision", "recall", "f1", "median_center_error_m", "median_front_error_deg", "label_accuracy")},
            })
    return out


def check_targets(runs: Sequence[dict]) -> list[dict[str, Any]]:
    """ATE with loop closures against TARGET_ATE_M, per front end: every seed must meet it."""
    out = []
    for fe, target in TARGET_ATE_M.items():
        rs = [r for r in runs if r["frontend"] == fe and r["mode"] == "closures"]
        if rs:
            worst = max(r["ate_rmse_m"] for r in rs)
            out.append({"frontend": fe, "metric": "ATE RMSE with loop closures, every seed", "target_m": target,
                        "worst_m": worst, "failed_seeds": [r["seed"] for r in rs if r["ate_rmse_m"] > target],
                        "pass": worst <= target})
    return out


def jobs(frontends: Sequence[str], seeds: Sequence[int], cache_dir: Path = Path("cache/logs"),
         default_log: Path = DEFAULT_LOG) -> list[tuple[str, int, Path]]:
    """(front end, seed, log) for the grid, in run order (front end, then seed)."""
    bad = [f for f in frontends if f not in FRONTENDS]
    if bad:
        raise MapgError(f"unknown front end '{bad[0]}'; choose from {', '.join(FRONTENDS)}")
    if not seeds:
        raise MapgError("give at least one seed")
    return [(fe, int(s), log_for(int(s), fe, cache_dir, default_log)) for fe in frontends for s in seeds]


def run_bench(frontends: Sequence[str] = FRONTENDS, seeds: Sequence[int] = DEFAULT_SEEDS,
              presets_dir: Path = Path("configs"), cache_dir: Path = Path("cache/logs"),
              progress: Progress | None = None, isolate: bool = True, default_log: Path = DEFAULT_LOG,
              on_run: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """Simulate missing logs, then map every (front end, seed) odometry-only and with closures;
    `on_run` sees each run's result as soon as it is there."""
    todo = jobs(frontends, seeds, cache_dir, default_log)
    t0 = time.perf_counter()
    simulated = []
    for fe, seed, log in todo:
        if ensure_log(log, seed, PROFILE[fe], progress):
            simulated.append(str(log))
    run = map_run_isolated if isolate else map_run
    runs, n = [], len(todo) * len(MODES)
    for fe, seed, log in todo:
        for mode in MODES:
            k = len(runs) + 1
            tagged = (lambda d, f, k=k: progress(f"[{k}/{n}] {d}", f)) if progress else None
            runs.append(run(log, fe, mode == "closures", presets_dir, progress=tagged))
            if on_run:
                on_run(runs[-1])
    return {
        "meta": {"frontends": list(frontends), "seeds": [int(s) for s in seeds], "presets": str(presets_dir),
                 "logs_simulated": simulated, "wall_s": time.perf_counter() - t0, "cpu_count": os.cpu_count(),
                 "load_average_end": list(os.getloadavg()), "python": platform.python_version(),
                 "ate": "RMSE of keyframe positions after SE(3) Umeyama alignment (no scale, evo), stamps within 50 ms",
                 "rpe": "translation / rotation RMSE over 1 m of travel (evo, aligned)",
                 "objects": "Hungarian matching, same label or synonym (grounding lexicon), 3D centers within 0.3 m "
                            "after the ATE alignment; label accuracy over geometry-only pairs",
                 "modes": "odom = loop closures disabled (mapping.pose_graph.loop_closure.enabled: false); "
                          "closures = the preset as is"},
        "runs": runs, "summary": summarize(runs), "targets": check_targets(runs),
    }


#: (header, key, scale, format) of the per-run table; objects.* keys are read from run["objects"]
COLUMNS = (("front end", "frontend", None, "{}"), ("seed", "seed", None, "{}"), ("mode", "mode", None, "{}"),
           ("ATE cm", "ate_rmse_m", 100, "{:.2f}"), ("RPE cm/1m", "rpe_trans_rmse_m", 100, "{:.2f}"),
           ("RPE °/1m", "rpe_rot_rmse_deg", 1, "{:.2f}"), ("FE-only ATE cm", "frontend_ate_rmse_m", 100, "{:.2f}"),
           ("wheel ATE cm raw/cal", ("wheel_ate_rmse_m", "wheel_cal_ate_rmse_m"), 100, "{:.1f}"),
           ("KF", "keyframes", None, "{}"),
           ("LC acc/rej", ("closures_accepted", "closures_rejected"), None, "{}"),
           ("RTF wall/CPU", ("real_time_factor", "real_time_factor_cpu"), 1, "{:.1f}"),
           ("obj P", "objects.precision", 1, "{:.2f}"),
           ("obj R", "objects.recall", 1, "{:.2f}"), ("obj F1", "objects.f1", 1, "{:.2f}"),
           ("ctr err cm", "objects.median_center_error_m", 100, "{:.1f}"),
           ("front err °", "objects.median_front_error_deg", 1, "{:.1f}"), ("label acc", "objects.label_accuracy", 1, "{:.2f}"))


def _get(run: dict, key: str):
    if key.startswith("objects."):
        return run["objects"].get(key.split(".", 1)[1])
    return run.get(key)


#: (header, summary key, scale, format) of the per-(front end, mode) table
SUMMARY_COLUMNS = (("front end", "frontend", None, "{}"), ("mode", "mode", None, "{}"),
                   ("ATE cm mean/max", ("ate_rmse_m_mean", "ate_rmse_m_max"), 100, "{:.2f}"),
                   ("RPE cm", "rpe_trans_rmse_m_mean", 100, "{:.2f}"), ("RPE °", "rpe_rot_rmse_deg_mean", 1, "{:.2f}"),
                   ("FE-only ATE cm", "frontend_ate_rmse_m_mean", 100, "{:.2f}"),
                   ("wheel ATE cm", "wheel_ate_rmse_m_mean", 100, "{:.1f}"),
                   ("LC acc/rej", ("closures_accepted", "closures_rejected"), None, "{}"),
                   ("RTF wall/CPU", ("real_time_factor_mean", "real_time_factor_cpu_mean"), 1, "{:.1f}"),
                   ("obj P", "object_precision_mean", 1, "{:.2f}"),
                   ("obj R", "object_recall_mean", 1, "{:.2f}"), ("obj F1", "object_f1_mean", 1, "{:.2f}"),
                   ("ctr err cm", "object_median_center_error_m_mean", 100, "{:.1f}"),
                   ("front err °", "object_median_front_error_deg_mean", 1, "{:.1f}"),
                   ("label acc", "object_label_accuracy_mean", 1, "{:.2f}"))


def _cells(row: dict, columns) -> list[str]:
    cells = []
    for _, key, scale, fmt in columns:
        vals = [_get(row, k) for k in (key if isinstance(key, tuple) else (key,))]
        cells.append("/".join("-" if v is None or (isinstance(v, float) and not np.isfinite(v))
                              else fmt.format(v * scale if scale else v) for v in vals))
    return cells


def table_rows(rows: Sequence[dict], columns=COLUMNS) -> tuple[list[str], list[list[str]]]:
    """(headers, rows of strings) for a rich or markdown table: per run (COLUMNS) or the
    summary (SUMMARY_COLUMNS)."""
    return [c[0] for c in columns], [_cells(r, columns) for r in rows]
