"""Spatial Agent latency: a 20 m x 20 m area at 5 cm (160 000 cells) with three clauses.

Two windows are timed: "local" (the agent's default, the union of the kernels' supports)
and "full" (the whole 20 m x 20 m forced with `bounds`, the worst case). Each is timed
for the density alone and for density + goal selection (peak, top-5, nav pose). A second
query mixes over three anchor candidates per clause. Timings are wall-clock on this
machine (plus the thread's CPU time, which other processes inflate far less); the load
average is reported because other processes inflate the wall-clock tail.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from mapg_robot.bench.stats import percentile
from mapg_robot.config.spatial import SpatialConfig
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.density import ResolvedClause, SpatialAgent
from mapg_robot.grounding.frames import AnchorGeom
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.goals import nav_pose, peak, top_k
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph

AREA_M = 20.0


def _scene(res: float) -> tuple[SceneGraph, FreeSpace]:
    """A deterministic 20 m x 20 m flat: outer and inner walls with doorways, 40 objects."""
    rng = np.random.default_rng(7)
    g = SceneGraph()
    labels = ["fridge", "sink", "microwave", "chair", "table", "sofa", "tv", "lamp", "bed", "cabinet"]
    for i in range(40):
        lab = labels[i % len(labels)]
        sx, sy, sz = rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.8)
        x, y = rng.uniform(1.5, AREA_M - 1.5), rng.uniform(1.5, AREA_M - 1.5)
        g.add_object(ObjectNode(f"{lab.replace(' ', '_')}_{i}", {lab: 1.0}, [x, y, sz / 2], [sx, sy, sz],
                                float(rng.uniform(-math.pi, math.pi)), True))
    n = int(round(AREA_M / res))
    occ = np.zeros((n, n), bool)
    occ[:3, :] = occ[-3:, :] = occ[:, :3] = occ[:, -3:] = True
    mid = n // 2
    occ[:, mid - 2:mid + 2] = True
    occ[int(0.3 * n):int(0.3 * n) + 24, mid - 2:mid + 2] = False  # doorways
    occ[int(0.75 * n):int(0.75 * n) + 24, mid - 2:mid + 2] = False
    objs = [AnchorGeom.from_object(o) for o in g.objects.values()]
    return g, FreeSpace.from_masks((0.0, 0.0), res, occ, np.ones_like(occ), objs)


def _query(g: SceneGraph, mixed: bool) -> list[ResolvedClause]:
    def belief(label: str) -> dict[str, float] | str:
        ids = [o.id for o in g.objects.values() if o.label == label]
        return {i: w for i, w in zip(ids, (0.6, 0.3, 0.1))} if mixed else ids[0]

    ref = lambda h: Referent(f"the {h}", h)  # noqa: E731
    return [ResolvedClause(Clause("right_of", ref("fridge"), distance_m=2.0), belief("fridge")),
            ResolvedClause(Clause("near", ref("sink")), belief("sink")),
            ResolvedClause(Clause("left_of", ref("microwave")), belief("microwave"))]


def _stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms)
    return {"p50_ms": percentile(a, 50, 3), "p95_ms": percentile(a, 95, 3),
            "min_ms": round(float(a.min()), 3), "mean_ms": round(float(a.mean()), 3), "n": int(a.size)}


def bench_spatial(n: int = 200, resolution: float = 0.05, warmup: int = 5) -> dict:
    """p50/p95 latency of the Spatial Agent (and goal selection) for the 20 m x 20 m, 5 cm, 3-clause case."""
    cfg = SpatialConfig(resolution=resolution)
    agent = SpatialAgent(cfg)
    g, fs = _scene(resolution)
    pose = (2.0, 2.0, 0.0)
    fs.components(cfg.footprint_radius)  # map-level caches are built once per map, not per query
    results: dict[str, dict] = {}
    for qname, mixed in (("3 clauses, 1 anchor each", False), ("3 clauses, 3 anchor candidates each", True)):
        q = _query(g, mixed)
        for wname, bounds in (("local", None), ("full", (0.0, AREA_M, 0.0, AREA_M))):
            dens_ms, all_ms, cpu_ms, cells = [], [], [], 0
            for i in range(n + warmup):
                c0 = time.thread_time()
                t0 = time.perf_counter()
                d = agent.density(q, g, fs, robot_pose=pose, bounds=bounds)
                t1 = time.perf_counter()
                c1 = time.thread_time()
                p = peak(d)
                top_k(d, cfg.top_k, cfg.top_k_separation_m)
                if p is not None:
                    nav_pose(p.xyz, fs, cfg.footprint_radius, pose, d.anchors[d.primary_anchor].xy)
                t2 = time.perf_counter()
                if i >= warmup:
                    dens_ms.append(1e3 * (t1 - t0))
                    all_ms.append(1e3 * (t2 - t0))
                    cpu_ms.append(1e3 * (c1 - c0))
                cells = d.shape[0] * d.shape[1]
            results[f"{qname} / {wname} window"] = {
                "cells": int(cells), "window_m2": round(cells * resolution ** 2, 2),
                "density": _stats(dens_ms), "density_cpu": _stats(cpu_ms), "density+goals": _stats(all_ms)}
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        cores = os.cpu_count() or 0
    return {"area_m": [AREA_M, AREA_M], "resolution_m": resolution, "target_p95_ms": 20.0, "cores": cores,
            "load_average": [round(v, 2) for v in os.getloadavg()], "results": results,
            "method": "wall-clock (and this thread's CPU time) per call after warm-up; 'full' forces the "
                      "400 x 400 window, 'local' is the agent's default window (union of kernel supports)"}
