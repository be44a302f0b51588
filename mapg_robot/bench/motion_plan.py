"""Planner benchmark: plan time and path length over random start/goal pairs on one occupancy map.

Pairs are drawn (seeded) from the poses where the footprint fits in the largest connected free
region, at least `min_distance_m` apart, with random headings; every planner plans the same
pairs with the same config otherwise. Plan time is wall-clock of `Planner.plan` (the costmap is
built once beforehand and timed separately), with the planning thread's CPU time beside it.
Lengths are planar (m), also relative to the straight line and to the 8-connected grid
shortest path through the same clearance. Wall-clock timings on a shared machine include
other processes' load (the load average is reported).
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.bench.stats import percentile
from mapg_robot.config.motion import PLANNERS, PlannerConfig
from mapg_robot.config.robot import BaseConfig
from mapg_robot.errors import MapgError

DEFAULT_MAP = "logs/default.gt.yaml"


def sample_pairs(planner: Any, n: int, seed: int = 0, min_distance_m: float = 2.0) -> list[tuple[tuple, tuple]]:
    """n (start, goal) (x, y, yaw) pairs: cell centres in the largest component of `planner`'s valid poses."""
    cm = planner.costmap
    labels = cm.components(planner.check_radius_m)
    counts = np.bincount(labels.ravel())
    counts[0] = 0
    if counts.max() == 0:
        raise MapgError("the map has no place where the footprint fits")
    rows, cols = np.nonzero(labels == int(np.argmax(counts)))
    xs, ys = cm.origin_xy[0] + (cols + 0.5) * cm.resolution, cm.origin_xy[1] + (rows + 0.5) * cm.resolution
    rng = np.random.default_rng(seed)
    pairs: list[tuple[tuple, tuple]] = []
    for _ in range(200 * n):
        if len(pairs) == n:
            break
        i, j = rng.integers(0, len(rows), size=2)
        s = (float(xs[i]), float(ys[i]), float(rng.uniform(-math.pi, math.pi)))
        g = (float(xs[j]), float(ys[j]), float(rng.uniform(-math.pi, math.pi)))
        if math.hypot(g[0] - s[0], g[1] - s[1]) >= min_distance_m:
            pairs.append((s, g))
    if len(pairs) < n:
        raise MapgError(f"only {len(pairs)} start/goal pairs at least {min_distance_m} m apart were found")
    return pairs


def bench_motion_plan(map_path: str | Path = DEFAULT_MAP, planners: tuple[str, ...] = PLANNERS, pairs: int = 50,
                      seed: int = 0, cfg: PlannerConfig | None = None, base: BaseConfig | None = None,
                      min_distance_m: float = 2.0) -> dict[str, Any]:
    """Plan the same random pairs with each planner; a JSON-ready report with p50/p95 time and lengths."""
    from mapg_robot.motion.costmap import Costmap
    from mapg_robot.motion.planner import Planner, PlanningError

    cfg = cfg or PlannerConfig()
    base = base or BaseConfig()
    t0 = time.perf_counter()
    cm = Costmap.from_map(map_path, **cfg.costmap_kwargs())
    costmap_s = time.perf_counter() - t0
    ref = Planner(cm, cfg, base)
    jobs = sample_pairs(ref, pairs, seed, min_distance_m)
    grid_m = [grid_shortest_m(cm, ref.check_radius_m, s, g) for s, g in jobs]
    rows: dict[str, Any] = {}
    for name in planners:
        pl = Planner(cm, cfg.model_copy(update={"planner": name, "seed": seed}), base)
        try:  # warm-up: OMPL import and first allocations
            pl.plan(jobs[0][0], [jobs[0][1]])
        except PlanningError:
            pass
        times, cpu, lengths, ratios, grid_ratios, fails = [], [], [], [], [], []
        for (s, g), ref_m in zip(jobs, grid_m):
            t, c = time.perf_counter(), time.thread_time()
            try:
                r = pl.plan(s, [g])
            except PlanningError as e:
                fails.append(str(e))
                continue
            times.append(time.perf_counter() - t)
            cpu.append(time.thread_time() - c)
            lengths.append(r.length_m)
            ratios.append(r.length_m / math.hypot(g[0] - s[0], g[1] - s[1]))
            grid_ratios.append(r.length_m / ref_m)
        t_ms, c_ms = np.array(times) * 1e3, np.array(cpu) * 1e3
        _pct = lambda v, q: percentile(v, q, 3)  # noqa: E731
        rows[name] = {"solved": len(times), "pairs": len(jobs), "failures": fails[:5],
                      "time_ms_p50": _pct(t_ms, 50), "time_ms_p95": _pct(t_ms, 95), "time_ms_max": _pct(t_ms, 100),
                      "cpu_ms_p50": _pct(c_ms, 50), "cpu_ms_p95": _pct(c_ms, 95),
                      "length_m_mean": _mean(lengths), "length_ratio_mean": _mean(ratios),
                      "length_ratio_p95": _pct(np.array(ratios), 95), "grid_ratio_mean": _mean(grid_ratios),
                      "grid_ratio_p95": _pct(np.array(grid_ratios), 95)}
    return {"map": str(map_path), "shape": list(cm.shape), "resolution": cm.resolution, "pairs": len(jobs),
            "seed": seed, "base_kind": base.kind, "footprint_radius": base.footprint_radius,
            "config": cfg.model_dump(mode="json"), "costmap_build_ms": round(costmap_s * 1e3, 2),
            "load_average": list(os.getloadavg()), "cpus": os.cpu_count(), "planners": rows}


def grid_shortest_m(cm: Any, radius: float, start: tuple, goal: tuple) -> float:
    """Shortest 8-connected path (m) between the cells of start and goal through cell centres with
    clearance >= radius (skimage MCP_Geometric); a reference, up to ~8 % above the true shortest."""
    from skimage.graph import MCP_Geometric

    cost = np.where(cm.clearance_grid >= radius, 1.0, np.inf)
    (r0, r1), (c0, c1) = cm.cells_of([start[:2], goal[:2]])
    cum, _ = MCP_Geometric(cost).find_costs([(int(r0), int(c0))], [(int(r1), int(c1))])
    return float(cum[r1, c1]) * cm.resolution


def _mean(v: list[float]) -> float | None:
    return None if not v else round(float(np.mean(v)), 4)


def format_table(report: dict[str, Any]) -> str:
    """A plain-text table of a `bench_motion_plan` report."""
    head = f"{'planner':<18}{'solved':>8}{'p50 ms':>9}{'p95 ms':>9}{'max ms':>9}{'cpu p95':>9}{'len m':>8}{'len/straight':>14}{'len/grid':>10}"
    lines = [f"map {report['map']} {report['shape']} @ {report['resolution']} m, {report['pairs']} pairs, "
             f"base {report['base_kind']} r={report['footprint_radius']} m, load {report['load_average'][0]:.2f}", head]
    for name, r in report["planners"].items():
        f = lambda v, d=1: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
        lines.append(f"{name:<18}{r['solved']:>5}/{r['pairs']:<2}{f(r['time_ms_p50']):>9}{f(r['time_ms_p95']):>9}"
                     f"{f(r['time_ms_max']):>9}{f(r['cpu_ms_p95']):>9}{f(r['length_m_mean'], 2):>8}"
                     f"{f(r['length_ratio_mean'], 3):>14}{f(r['grid_ratio_mean'], 3):>10}")
    return "\n".join(lines)
