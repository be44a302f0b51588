"""A GraphEQA-like baseline: nearest satisfying object, no metric (what the kernels buy).

On the same parse (the Orchestrator) and the same scene graph as MAPG:
- the anchor is the first object whose label or a synonym equals the head noun exactly
  (no attributes, no relational modifiers, no belief);
- left/right/front/behind/compass: the nearest other object within 45° of the predicate's
  direction (design.md frames: relative for left/right, intrinsic for front/behind when the
  anchor has a front) — its position is the answer; none within 6 m -> the point 1 m from the
  anchor's center along the direction; the distance in the command is ignored;
- near / at_distance: the nearest other object; between: the object nearest the midpoint
  that lies between the two anchors, else the midpoint; above/below: anchor center ± 1 m;
- several clauses: the first one only; object-to-object: the object found above.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from mapg_robot.bench.grounding.queries import Query
from mapg_robot.bench.grounding.scene import GtScene
from mapg_robot.bench.grounding.system import Alignment, Prediction

CONE_DEG = 45.0
REACH_M = 6.0


def _dir(pred: str, o, viewer: np.ndarray) -> np.ndarray | None:
    comp = {"north_of": (0, 1), "south_of": (0, -1), "east_of": (1, 0), "west_of": (-1, 0)}
    if pred in comp:
        return np.array(comp[pred], float)
    if pred in ("towards", "away_from"):
        return None
    if pred in ("in_front_of", "behind") and o.has_front:
        x = np.array([math.cos(o.yaw), math.sin(o.yaw)])
        return x if pred == "in_front_of" else -x
    s = np.asarray(o.center[:2], float) - viewer
    s = s / max(float(np.linalg.norm(s)), 1e-9)
    return {"in_front_of": -s, "behind": s, "left_of": np.array([-s[1], s[0]]),
            "right_of": np.array([s[1], -s[0]])}.get(pred)


class NearestObjectBaseline:
    name = "nearest-object baseline (GraphEQA-like)"

    def __init__(self) -> None:
        from mapg_robot.grounding.orchestrator import Orchestrator

        self.orch = Orchestrator()
        self.graph = None
        self.align = Alignment()

    def load(self, scene: GtScene, source: Path, align: Alignment | None = None, graph=None) -> None:
        if graph is None:
            from mapg_robot.grounding.sources import load_source

            graph = load_source(source).graph
        self.graph = graph
        self.align = align or Alignment()

    def _first(self, head: str | None):
        h = (head or "").lower()
        for o in self.graph.objects.values():
            if h == o.label.lower() or h in (s.lower() for s in o.synonyms):
                return o
        return None

    def _nearest(self, origin: np.ndarray, exclude: set[str], ok=None):
        best, bd = None, math.inf
        for o in self.graph.objects.values():
            if o.id in exclude:
                continue
            v = np.asarray(o.center[:2], float) - origin
            d = float(np.linalg.norm(v))
            if d < bd and (ok is None or ok(v, d)):
                best, bd = o, d
        return best

    def ground(self, q: Query) -> Prediction:
        t0 = time.perf_counter()
        pose = q.robot_pose if self.align.identity else self.align.pose_from_gt(q.robot_pose)
        viewer = np.asarray(pose[:2], float)
        try:
            parsed = self.orch.parse(q.text)
        except Exception as e:  # noqa: BLE001
            return Prediction("error", error=f"{type(e).__name__}: {e}")
        c = parsed.clauses[0]
        a = self._first(c.anchor.head)
        if a is None:
            return Prediction("clarification", clarification=f"no {c.anchor.head}", latency_ms=self._ms(t0))
        t = np.asarray(a.center, float)
        goal, picked = None, None
        if c.predicate == "between":
            b = self._first(c.anchor2.head if c.anchor2 else None)
            if b is not None and b.id != a.id:
                p, qv = t[:2], np.asarray(b.center[:2], float)
                mid, seg = (p + qv) / 2, qv - p
                L = float(np.linalg.norm(seg)) or 1.0

                def inside(v: np.ndarray, d: float) -> bool:
                    w = v + mid - p
                    s = float(np.dot(w, seg)) / L
                    return 0 < s < L and abs(float(seg[0] * w[1] - seg[1] * w[0])) / L < 0.5
                picked = self._nearest(mid, {a.id, b.id}, inside)
                goal = np.asarray(picked.center, float) if picked is not None else (t + np.asarray(b.center)) / 2
        elif c.predicate in ("above", "below", "on"):
            goal = t + np.array([0.0, 0.0, -1.0 if c.predicate == "below" else 1.0])
        elif c.predicate in ("near", "at_distance", "in", "closest_to", "towards", "away_from"):
            picked = self._nearest(t[:2], {a.id})
        else:
            u = _dir(c.predicate, a, viewer)
            if u is not None:
                cos_min = math.cos(math.radians(CONE_DEG))
                picked = self._nearest(t[:2], {a.id}, lambda v, d: d <= REACH_M and float(np.dot(v, u)) >= cos_min * d)
                if picked is None:
                    goal = np.array([t[0] + u[0], t[1] + u[1], t[2]])
        if goal is None:
            goal = np.asarray(picked.center, float) if picked is not None else t.copy()
        al = self.align
        sel = [] if picked is None else [al.gt_id(picked.id)]
        return Prediction("grounded", al.to_gt(list(goal)), None, al.gt_id(a.id), sel,
                          [] if picked is None else [picked.label], None, latency_ms=self._ms(t0))

    @staticmethod
    def _ms(t0: float) -> float:
        return 1e3 * (time.perf_counter() - t0)
