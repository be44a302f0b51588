"""Which benchmark queries the closed loop runs: object-to-world queries of the grounding benchmark.

    queries, left_out = pick_queries((100, 101, 102), 20)

Categories interleaved; a query whose start pose the robot cannot be driven to from its world's start
(bench/tour.operator_planner) is left out and named, so the TSR measures the pipeline, not a pose
the robot could never stand at. `reference_nav_pose`: the pose the TSR measures arrival against.
"""

from __future__ import annotations

import numpy as np


def pick_queries(seeds: tuple[int, ...], n: int, footprint_radius: float = 0.44) -> tuple[list, list[str]]:
    """n object-to-world queries with a GT nav pose (no clarification expected), categories interleaved,
    whose start pose the robot can be driven to from its world's start (bench/tour.operator_planner); and
    the ids of those that would have been picked but were left out for that."""
    from mapg_robot.bench.grounding.generate import generate_suite
    from mapg_robot.bench.tour import operator_planner
    from mapg_robot.sim.world import build_world

    _, queries = generate_suite(list(seeds), max(4 * n, 40))
    usable = [q for q in queries if q.qtype == "object_to_world" and q.nav_pose is not None
              and not q.expect_clarification]
    planners = {s: operator_planner(build_world(s), footprint_radius) for s in {q.seed for q in usable}} if n else {}
    reaches = {q.id: planners[q.seed].reaches(np.asarray(q.robot_pose[:2])) for q in usable} if n else {}
    skipped = [q.id for q in _interleaved(usable, n) if not reaches[q.id]]
    return _interleaved([q for q in usable if reaches[q.id]], n), skipped


def _interleaved(queries: list, n: int) -> list:
    """The first n of `queries`, one of each category in turn."""
    by_cat: dict[str, list] = {}
    for q in queries:
        by_cat.setdefault(q.category, []).append(q)
    out: list = []
    while len(out) < n and any(by_cat.values()):
        for cat in list(by_cat):
            if by_cat[cat] and len(out) < n:
                out.append(by_cat[cat].pop(0))
    return out


def reference_nav_pose(scene, q) -> list[float]:
    """g's navigation pose the TSR measures against: with the seed's GT scene, the robot's own nav-pose
    rule (narrow passages included, `GtScene.nav_pose(narrow=True)`); else the query's (full margin)."""
    if scene is None or q.goal is None:
        return q.nav_pose
    nav = scene.nav_pose(np.asarray(q.goal, float), np.asarray(q.robot_pose[:2], float), narrow=True)
    return q.nav_pose if nav is None else [round(float(v), 4) for v in nav]
