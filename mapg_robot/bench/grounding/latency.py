"""Grounding latency on a 500-object scene with three-anchor mixtures (issue 12 target: p95 <= 20 ms).

    report = latency_500(scene_path, n_objects=500, n_commands=60)

The scene: a simulated apartment's ground truth (its objects, rooms and occupancy) plus two more
instances of three of its object classes (placed >= 3 m away on free floor) and small clutter
(books, cups, boxes, ...) up to `n_objects`. Each command has three clauses whose anchors are
three classes found within 3.5 m of each other (the first with a front), so each clause's
anchor belief has three instances (more where labels are related) and the Spatial Agent
mixes over all of them:  "go 1.6 m to the sofa's left, 2.1 m from the lamp and 1.4 m from the
fridge"  (consistent at one free point near the original instances). The Verifier is set to
mix instead of asking (min_top_prob 0, min_margin 0, entropy 1), so every command runs the whole
pipeline: parse, beliefs over 500 objects, 3 x 3-candidate densities, goals, checks. Wall-clock,
thread CPU and process CPU time (`time.process_time`: numpy's helper threads included) are reported
per command, with the load average: other processes on the machine inflate the wall clock.
`answers_sha256` fingerprints what the commands answered (status, goal, nav pose, anchor, retries; metres
to 0.1 mm): a speed change that keeps it kept every answer.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from mapg_robot.bench.stats import percentile

CLUTTER = ("book", "cup", "bottle", "box", "vase", "pillow", "shoe", "toy", "basket", "bag", "remote control",
           "plate", "bowl", "towel", "candle", "backpack", "laptop", "clock", "picture frame", "potted plant")
DIRECTIONS = (("in front of the {a}", 0.0), ("to the {a}'s left", math.pi / 2), ("behind the {a}", math.pi),
              ("to the {a}'s right", -math.pi / 2))


def _free_cells(fs, min_clear: float = 0.3) -> np.ndarray:
    rows, cols = np.nonzero(fs.free & (fs.clearance() >= min_clear))
    return np.column_stack([fs.origin[0] + (cols + 0.5) * fs.resolution, fs.origin[1] + (rows + 0.5) * fs.resolution])


def build_scene(path: str | Path, n_objects: int, rng: np.random.Generator, config=None):
    """(graph with n_objects objects, free space, the three tripled classes' original nodes)."""
    from mapg_robot.grounding.sources import load_source
    from mapg_robot.scenegraph.model import ObjectNode

    src = load_source(path, config)
    g, fs = src.graph, src.freespace
    cells = _free_cells(fs)
    by_label: dict[str, list] = {}
    for o in g.objects.values():
        by_label.setdefault(o.label, []).append(o)
    unique = [by_label[lab][0] for lab in sorted(by_label) if len(by_label[lab]) == 1 and lab != "door"]
    groups = [[a] + [b for b in unique if b is not a and np.hypot(*(b.center[:2] - a.center[:2])) <= 3.5]
              for a in unique if a.has_front]
    groups = [gr for gr in groups if len(gr) >= 3]
    if not groups:
        raise ValueError(f"{path}: no three single-instance object classes within 3.5 m of each other")
    grp = groups[rng.integers(len(groups))]
    picked = [grp[0], *(grp[1:][k] for k in rng.choice(len(grp) - 1, 2, replace=False))]
    for o in picked:
        far = cells[np.hypot(*(cells - o.center[:2]).T) >= 3.0]
        for k, xy in enumerate(far[rng.choice(len(far), 2, replace=False)]):
            g.add_object(ObjectNode(f"{o.id}_copy{k}", dict(o.labels), [xy[0], xy[1], o.center[2]], o.size.copy(),
                                    float(rng.uniform(-math.pi, math.pi)), o.has_front, synonyms=list(o.synonyms),
                                    observations=1))
    i = 0
    while len(g.objects) < n_objects:
        xy = cells[rng.integers(len(cells))]
        s = rng.uniform(0.1, 0.4, 3)
        g.add_object(ObjectNode(f"clutter_{i}", {str(CLUTTER[i % len(CLUTTER)]): 1.0}, [xy[0], xy[1], s[2] / 2], s,
                                float(rng.uniform(-math.pi, math.pi)), False, observations=1))
        i += 1
    return g, fs, picked


def commands(picked, fs, rng: np.random.Generator, n: int) -> list[tuple[str, tuple[float, float, float]]]:
    """Three-clause commands consistent at a free point near the original instances, with a robot pose."""
    cells = _free_cells(fs, 0.45)
    out = []
    for _ in range(200 * n):
        if len(out) >= n:
            break
        a, b, c = picked[0], *(picked[1:] if rng.random() < 0.5 else picked[:0:-1])
        text, turn = DIRECTIONS[rng.integers(4)]
        d = float(np.round(rng.uniform(1.0, 2.5), 1))
        yaw = float(a.yaw) + turn
        g = a.center[:2] + d * np.array([math.cos(yaw), math.sin(yaw)])
        r, col = fs.cell_of(*g)
        if not (fs.in_grid(r, col) and fs.free[r, col]):
            continue
        db, dc = (float(np.round(np.hypot(*(g - o.center[:2])), 1)) for o in (b, c))
        pose = cells[rng.integers(len(cells))]
        out.append((f"go {d:g} m {text.format(a=a.label)}, {db:g} m from the {b.label} and {dc:g} m from the "
                    f"{c.label}", (float(pose[0]), float(pose[1]), float(rng.uniform(-math.pi, math.pi)))))
    if len(out) < n:
        raise ValueError(f"only {len(out)} of {n} commands have a free goal near the {picked[0].label}")
    return out


def latency_500(path: str | Path, n_objects: int = 500, n_commands: int = 60, seed: int = 5, config=None,
                warmup: int = 3) -> dict[str, Any]:
    """Time `Grounder.ground` on the augmented scene (see the module docstring); a report dict."""
    from mapg_robot.config.grounding import GroundingConfig
    from mapg_robot.grounding.pipeline import Grounder

    rng = np.random.default_rng(seed)
    base = config or GroundingConfig()
    cfg = base.model_copy(update={"verifier": base.verifier.model_copy(
        update={"min_top_prob": 0.0, "min_margin": 0.0, "max_normalized_entropy": 1.0})})
    g, fs, picked = build_scene(path, n_objects, rng, cfg)
    grounder = Grounder(cfg)
    grounder.warm_up()
    fs.components(cfg.spatial.footprint_radius)
    fs.clearance()
    cmds = commands(picked, fs, rng, n_commands)
    for text, pose in cmds[:warmup]:
        grounder.ground(text, g, fs, pose)
    wall, cpu, proc, mix, hyps, stages, grounded, retries, answers = [], [], [], [], [], {}, 0, 0, []
    load0 = os.getloadavg()
    for text, pose in cmds:
        t0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
        res = grounder.ground(text, g, fs, pose)
        wall.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.thread_time() - c0))
        proc.append(1e3 * (time.process_time() - p0))
        grounded += res.status == "grounded"
        answers.append(_answer(res))
        retries += len(res.ledger.retries)
        spatial = res.ledger.sections.get("spatial") or {}
        mix += [len(c["candidates"]) for c in spatial.get("clauses", [])]
        hyps += [len(c["candidates"]) + len(c["pruned"]) for c in spatial.get("clauses", [])]
        for k, v in res.ledger.timings_ms.items():
            stages.setdefault(k, []).append(v)
    p = percentile
    return {"objects": len(g.objects), "commands": len(cmds), "scene": str(path),
            "tripled_classes": [o.label for o in picked], "example": cmds[0][0],
            "anchor_hypotheses_per_clause_mean": float(np.mean(hyps)) if hyps else None,
            "anchors_per_clause_mean": float(np.mean(mix)) if mix else None,  # evaluated at full resolution
            "grounded_rate": grounded / len(cmds), "retries_per_command": retries / len(cmds),
            "answers_sha256": hashlib.sha256(json.dumps(answers).encode()).hexdigest(),
            "latency_p50_ms": p(wall, 50), "latency_p95_ms": p(wall, 95),
            "cpu_p50_ms": p(cpu, 50), "cpu_p95_ms": p(cpu, 95),
            "process_cpu_p50_ms": p(proc, 50), "process_cpu_p95_ms": p(proc, 95),
            "stage_p95_ms": {k: p(v, 95) for k, v in stages.items()},
            "load_average": [round(v, 2) for v in load0],
            "load_average_end": [round(v, 2) for v in os.getloadavg()]}


def _answer(res) -> list:
    """What one command answered, for `answers_sha256` (coordinates to 0.1 mm, angles to 1e-4 rad)."""
    def r(v):
        return None if v is None else [round(float(x), 4) for x in v]
    return [res.status, r(res.goal_xyz), r(res.nav_pose), res.anchor.id if res.anchor else None,
            [(x.kind, x.outcome) for x in res.ledger.retries]]
