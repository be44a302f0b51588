"""The systems under test, behind one interface: `load(scene, source)` then `ground(query)`.

`OursSystem` is the MAPG pipeline (`grounding.pipeline.Grounder` on a `grounding.sources` map);
`baseline.NearestObjectBaseline` is the GraphEQA-like baseline. Predictions are reported in the
ground truth's `map` frame with ground-truth object ids: on maps built by `mapg map` (their own
frame, their own ids) the map is aligned to the sidecar by its trajectory and objects are
associated by label and position (`Alignment`).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mapg_robot.bench.grounding.queries import Query
from mapg_robot.bench.grounding.scene import GtScene

#: A mapped object counts as a ground-truth object when their centers are this close (m).
ASSOC_M = 0.75


@dataclass
class Prediction:
    status: str = "error"  # grounded | clarification | error
    goal: list[float] | None = None
    nav_pose: list[float] | None = None
    anchor_id: str | None = None  # ground-truth id of the chosen anchor (None: not associated)
    selected: list[str | None] = field(default_factory=list)  # ground-truth ids, best first
    selected_labels: list[str] = field(default_factory=list)
    frame: str | None = None
    clarification: str | None = None
    clarification_kind: str | None = None
    error: str | None = None
    latency_ms: float = 0.0
    cpu_ms: float | None = None  # this thread's CPU time (what other processes on the machine inflate far less)
    retries: list[str] = field(default_factory=list)  # "kind: outcome" of the pipeline's corrective retries
    options_gt: list[str | None] = field(default_factory=list)  # a question's anchor options, ground-truth ids
    answered: "Prediction | None" = None  # the result after the simulated user chose the option they meant


@dataclass
class Alignment:
    """map-of-the-source -> ground-truth map: a 2D rigid transform plus object association."""

    yaw: float = 0.0
    t: np.ndarray = field(default_factory=lambda: np.zeros(2))
    ids: dict[str, str | None] = field(default_factory=dict)  # source object id -> ground-truth id
    identity: bool = True
    rooms: dict[str, str | None] = field(default_factory=dict)  # source room id -> ground-truth room id

    def to_gt(self, p: list[float] | tuple | np.ndarray | None) -> list[float] | None:
        if p is None:
            return None
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        x, y = float(p[0]), float(p[1])
        return [c * x - s * y + float(self.t[0]), s * x + c * y + float(self.t[1]), *[float(v) for v in p[2:]]]

    def pose_to_gt(self, pose) -> list[float] | None:
        if pose is None:
            return None
        xy = self.to_gt(pose[:2])
        return [xy[0], xy[1], math.atan2(math.sin(pose[2] + self.yaw), math.cos(pose[2] + self.yaw))]

    def pose_from_gt(self, pose: list[float]) -> list[float]:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = pose[0] - self.t[0], pose[1] - self.t[1]
        return [c * dx + s * dy, -s * dx + c * dy, math.atan2(math.sin(pose[2] - self.yaw), math.cos(pose[2] - self.yaw))]

    def gt_id(self, oid: str | None) -> str | None:
        if oid is None:
            return None
        return oid if self.identity else self.ids.get(oid, self.rooms.get(oid))


def align_map(map_dir: Path, scene: GtScene, graph) -> Alignment:
    """Fit the map's trajectory.tum to the sidecar trajectory (time-associated, 2D Umeyama without
    scale) and associate the map's objects with the sidecar's (label family + nearest center)."""
    import json

    from mapg_robot.eval.trajectory import load_tum

    est = load_tum(map_dir / "trajectory.tum")
    ref = np.asarray(json.loads(scene.path.read_text())["trajectory"], float)
    j = np.clip(np.searchsorted(ref[:, 0], est[:, 0]), 1, len(ref) - 1)
    j = np.where(np.abs(ref[j - 1, 0] - est[:, 0]) < np.abs(ref[j, 0] - est[:, 0]), j - 1, j)
    ok = np.abs(ref[j, 0] - est[:, 0]) <= 0.05
    a, b = est[ok, 1:3], ref[j[ok], 1:3]
    if len(a) < 3:
        raise ValueError(f"{map_dir}: its trajectory does not overlap the ground truth's in time")
    ma, mb = a.mean(0), b.mean(0)
    H = (a - ma).T @ (b - mb)
    U, _, Vt = np.linalg.svd(H)
    R = Vt.T @ U.T
    if np.linalg.det(R) < 0:
        Vt[1] *= -1
        R = Vt.T @ U.T
    al = Alignment(math.atan2(R[1, 0], R[0, 0]), mb - R @ ma, identity=False)
    for o in graph.objects.values():
        c = np.array(al.to_gt(o.center[:2]))
        names = {k.lower() for k in o.labels}
        cands = [(float(np.linalg.norm(g.xy - c)), g.id) for g in scene.objects if names & g.names]
        cands = [x for x in cands if x[0] <= ASSOC_M]
        al.ids[o.id] = min(cands)[1] if cands else None
    return al


def hydra_alignment(graph, ids: dict[str, str], scene: GtScene | None = None) -> Alignment:
    """A Hydra export of a ground truth (scenegraph.hydra_export): the same frame; objects by their node
    symbol ("O(k)", kept by the importer as `source_id`) through the export's id mapping; with the `scene`,
    rooms the grounder segmented from the places by the ground-truth room that holds most of their floor
    ("in the kitchen, ..." is scored against the kitchen it names)."""
    al = Alignment(identity=False, ids={o.id: ids.get(o.source_id) for o in graph.objects.values()})
    if scene is not None:
        al.rooms = {r.id: _room_of(np.asarray(r.polygon, float), scene) for r in graph.rooms.values()}
    return al


def _room_of(poly: np.ndarray, scene: GtScene, step: float = 0.2) -> str | None:
    """The ground-truth room holding most points of a grid inside the polygon (None: none holds any)."""
    (x0, y0), (x1, y1) = poly.min(axis=0), poly.max(axis=0)
    xs, ys = np.meshgrid(np.arange(x0 + step / 2, x1, step), np.arange(y0 + step / 2, y1, step))
    pts = np.column_stack([xs.ravel(), ys.ravel()])
    inside = np.zeros(len(pts), bool)
    for (ax, ay), (bx, by) in zip(poly, np.roll(poly, -1, axis=0)):  # even-odd rule
        cross = (ay > pts[:, 1]) != (by > pts[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = ax + (pts[:, 1] - ay) * (bx - ax) / (by - ay)
        inside ^= cross & (pts[:, 0] < xi)
    votes: dict[str, int] = {}
    for p in pts[inside]:
        rm = scene.room_at(p)
        if rm is not None:
            votes[rm.id] = votes.get(rm.id, 0) + 1
    return max(votes, key=votes.get) if votes else None


class OursSystem:
    """MAPG: `Grounder(config).ground(text, graph, freespace, robot_pose)`."""

    name = "MAPG (ours)"

    def __init__(self, config=None) -> None:
        from mapg_robot.grounding.pipeline import Grounder

        self.grounder = Grounder(config)
        self.grounder.warm_up()
        self._north = self.grounder.config.spatial.north_heading  # the configured heading, before any map's
        self.src = None
        self.align = Alignment()

    def load(self, scene: GtScene, source: Path, align: Alignment | None = None) -> None:
        from mapg_robot.grounding.sources import load_source

        self.src = load_source(source, self.grounder.config)
        self.align = align or Alignment()
        # the map's heading, as a user configures it for a mapped building: ground-truth north in this map
        # (a map built from a log starts where the robot did, turned by align.yaw against the world)
        sp = self.grounder.config.spatial
        sp.north_heading = math.atan2(math.sin(self._north - self.align.yaw), math.cos(self._north - self.align.yaw))
        fs = self.src.freespace
        if fs is not None:  # map-level caches (built once per map, not per command)
            fs.components(self.grounder.config.spatial.footprint_radius)
            fs.clearance()

    def ground(self, q: Query, answer: bool = True) -> Prediction:
        """`answer`: a question about which object is answered as a user would (`answer_question`)."""
        pose = q.robot_pose if self.align.identity else self.align.pose_from_gt(q.robot_pose)
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            res = self.grounder.ground(q.text, self.src.graph, self.src.freespace, pose)
        except Exception as e:  # noqa: BLE001 - a failed query is a result, not a crash
            return Prediction("error", error=f"{type(e).__name__}: {e}", latency_ms=1e3 * (time.perf_counter() - t0),
                              cpu_ms=1e3 * (time.thread_time() - c0))
        ms, cpu = 1e3 * (time.perf_counter() - t0), 1e3 * (time.thread_time() - c0)
        pred = self._prediction(res, ms, cpu)
        if answer and res.status == "clarification":
            pred.answered = self.answer_question(q, res, pose)
        return pred

    def _prediction(self, res, ms: float, cpu: float | None) -> Prediction:
        a = self.align
        sel = list(res.selected_objects or [])
        return Prediction(res.status, a.to_gt(res.goal_xyz), a.pose_to_gt(res.nav_pose),
                          a.gt_id(res.anchor.id if res.anchor else None), [a.gt_id(o.id) for o in sel],
                          [o.label for o in sel], res.frame, res.clarification, res.clarification_kind, None, ms, cpu,
                          [f"{r.kind}: {r.outcome}" for r in getattr(res.ledger, "retries", [])],
                          [a.gt_id(o.get("id")) for o in res.options if o.get("kind") == "anchor"])

    def answer_question(self, q: Query, res, pose) -> Prediction | None:
        """A question "which one?" answered as the user who wrote the query would: the anchor option that is one
        of the query's ground-truth objects, when exactly one is (else None: nothing to choose); grounded again
        with that object pinned, as the console's answer does (`nodes.clarify.pinned_grounder`)."""
        from mapg_robot.nodes.clarify import pinned_grounder

        subject = str((res.ledger.sections.get("decision") or {}).get("subject") or "")
        truth = {c.anchor_id for c in q.clauses} | {q.anchor_id, q.anchor2_id, q.target_id}
        m = re.match(r"clauses\[(\d+)\]\.anchor$", subject)
        if subject.endswith(".anchor2"):
            truth = {q.anchor2_id}
        elif subject == "target":
            truth = {q.target_id}
        elif m and int(m.group(1)) < len(q.clauses) and q.clauses[int(m.group(1))].anchor_id:
            truth = {q.clauses[int(m.group(1))].anchor_id}
        picks = [o for o in res.options if o.get("kind") == "anchor" and self.align.gt_id(o.get("id")) in truth - {None}]
        if len(picks) != 1 or not subject:
            return None
        try:
            parsed = self.grounder.orchestrator.parse_detailed(q.text)
            g = pinned_grounder(self.grounder, parsed, {subject: picks[0]["id"]}, self.src.graph)
            again = g.ground_parsed(parsed, self.src.graph, self.src.freespace, pose)
        except Exception:  # noqa: BLE001 - an answer that cannot be applied leaves the question unanswered
            return None
        return self._prediction(again, 0.0, None)
