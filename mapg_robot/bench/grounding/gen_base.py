"""Query generators, part 1: the shared machinery and the single-anchor categories.

Per category a generator draws an anchor (named unambiguously: a label or synonym that names
one object only, or a colour / relational modifier that singles it out), a predicate, a
distance said one of many ways, a robot pose (free, footprint clearance, line of sight to
the anchors) and a phrasing; the ground truth follows `truth.py` (design notes) in the
distance convention the generator is given (`distance_from`: surface, the default, or center,
the MAPG paper's protocol; the phrasing does not depend on it). A query is
kept only when its goal is in free space (PGM free, outside furniture footprints, ≥ 0.2 m
clearance) and reachable from the robot (same free-space component), 3D goals outside every
box. Same seeds -> same queries.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mapg_robot.bench.grounding import phrases as P
from mapg_robot.bench.grounding import truth as T
from mapg_robot.bench.grounding.queries import ExpectedClause, Query
from mapg_robot.bench.grounding.scene import GtObject, GtScene

#: Synonyms too generic or odd to name an object by (the sim's synonym lists are broad).
BLOCKED_NAMES = frozenset({"seat", "light", "range", "rack", "island", "drawers", "keyboard", "cycle", "freezer",
                           "door leaf", "doorway", "table", "basin", "island counter", "open shelf", "low table"})
CONFUSABLE_COLORS = [{"white", "cream"}, {"cream", "beige"}, {"white", "silver"}, {"grey", "dark grey"},
                     {"grey", "silver"}, {"dark grey", "black"}, {"brown", "dark brown"}, {"dark brown", "black"},
                     {"blue", "navy"}, {"navy", "black"}, {"blue", "teal"}, {"green", "teal"},
                     {"green", "dark green"}, {"red", "pink"}, {"red", "orange"}, {"orange", "yellow"},
                     {"purple", "pink"}]
GOAL_CLEARANCE = 0.2
DIRS = T.HORIZONTAL


def colors_clash(a: str | None, b: str | None) -> bool:
    return a is None or b is None or a == b or {a, b} in CONFUSABLE_COLORS


class _Gen:
    def __init__(self, scene: GtScene, rng: np.random.Generator, category: str,
                 distance_from: str = T.DEFAULT_CONVENTION):
        self.s, self.rng, self.cat = scene, rng, category
        self.df = T.check_convention(distance_from)

    # ------------------------------------------------------------------ anchors
    def names(self, o: GtObject, unique: bool = True) -> list[str]:
        ok = [n for n in sorted(o.names) if n not in BLOCKED_NAMES]
        return [n for n in ok if len(self.s.matching(n)) == 1] if unique else ok

    def name_of(self, o: GtObject) -> str | None:
        ns = self.names(o)
        if not ns:
            return None
        lab = o.label.lower()
        return lab if lab in ns and self.rng.random() < 0.7 else P.pick(self.rng, ns)

    def anchors(self, front: bool = False) -> list[GtObject]:
        if not hasattr(self, "_anchors"):
            self._anchors = [o for o in self.s.objects if o.label != "door" and self.names(o)]
        return [o for o in self._anchors if o.has_front or not front]

    # ------------------------------------------------------------------ poses and goals
    def floor_ok(self, g: np.ndarray, pose: tuple) -> bool:
        s = self.s
        return s.goal_ok(g[:2], GOAL_CLEARANCE) and \
            s.component_at(g[:2], GOAL_CLEARANCE) == s.component_at(np.array(pose[:2]), GOAL_CLEARANCE) != 0

    def place(self, anchors: list[GtObject], goal_fn: Callable, check: Callable | None = None,
              accept: Callable | None = None, tries: int = 8) -> tuple[tuple, np.ndarray] | None:
        """A robot pose and the goal it implies (relative frames depend on the pose)."""
        check = check or self.floor_ok
        for _ in range(tries):
            pose = self.s.sample_robot_pose(self.rng, anchors, accept=accept)
            if pose is None:
                return None
            g = goal_fn(np.array(pose[:2]))
            if g is not None and check(g, pose):
                return pose, g
        return None

    def query(self, k: int, text: str, pose: tuple, clauses: list[ExpectedClause], **kw) -> Query | None:
        """The query record; None when a point goal has no reference base pose (no footprint-sized
        cell connected to the robot sees it): the goal would not be navigable."""
        q = Query(f"s{self.s.seed}-{self.cat}-{k:03d}", self.s.seed, self.cat, text, [float(v) for v in pose],
                  kw.pop("qtype", "object_to_world"), clauses, **kw)
        if clauses and clauses[0].anchor_id is None:
            clauses[0].anchor_id = q.anchor_id
        if q.anchor_id and clauses[0].predicate in DIRS and clauses[0].frame is None:
            o = self.s.object(q.anchor_id)
            if o.has_front:  # the two readings of an uncued left/right/front/behind differ by > 90°
                xy = np.array(pose[:2])
                ang = T.angle_between(T.direction(clauses[0].predicate, o, xy, "intrinsic"),
                                      T.direction(clauses[0].predicate, o, xy, "relative"))
                q.tags["frames_disagree"] = bool(ang > 90.0)
        if q.goal is not None and q.qtype == "object_to_world" and q.region is None:
            nav = self.s.nav_pose(np.array(q.goal), np.array(pose[:2]))
            if nav is None or float(np.hypot(*(nav[:2] - np.asarray(q.goal[:2])))) > 1.5:
                return None
            q.nav_pose = [round(float(v), 4) for v in nav]
        q.goal = None if q.goal is None else [round(float(v), 4) for v in q.goal]
        return q

    # ------------------------------------------------------------------ a point clause
    def point_clause(self, o: GtObject, name: str, np_text: str, pred: str | None = None, cue: str | None = None,
                     dist: P.Dist | None | str = "sample", lo: float = 0.5, hi: float = 4.0, style: str | None = None):
        """(expected clause, location phrase, goal_fn, frame) for 'd <dir> of <anchor>'."""
        r = self.rng
        pred = pred or P.pick(r, DIRS)
        if dist == "sample":
            dist = P.distance(r, lo, hi, style) if r.random() < 0.85 else None
        frame = cue or ("absolute" if pred in T.COMPASS else T.default_frame(pred, o))
        loc = P.located(r, dist, P.direction(r, pred, np_text, name, cue))
        d_m = None if dist is None else dist.meters
        exp = ExpectedClause(pred, name, distance_m=d_m, frame=cue)
        return exp, loc, (lambda v: T.point_goal(o, T.direction(pred, o, v, frame), d_m, self.df)), frame, dist

    def tags(self, dist: P.Dist | None, form: str = "command", **kw) -> dict:
        return {"unit": None if dist is None else dist.style, "hedged": bool(dist and dist.hedged), "form": form, **kw}

    # ------------------------------------------------------------------ categories
    def metric_direction(self, k: int, paraphrase: bool = False) -> Query | None:
        r = self.rng
        cands = self.anchors()
        if not cands:
            return None
        o = P.pick(r, cands)
        name = self.name_of(o)
        np_text = P.referent(r, P.display_name(r, name))
        if paraphrase and r.random() < 0.12:
            return self._towards(k, o, name, np_text)
        pred = P.pick(r, tuple(T.COMPASS)) if paraphrase and r.random() < 0.15 else None
        style = P.pick(r, ("words", "cm", "ft", "in", "yd", "mm", "hedge", "hedge", "ft")) if paraphrase else None
        exp, loc, goal_fn, frame, dist = self.point_clause(o, name, np_text, pred, style=style,
                                                           dist=P.distance(r, 0.5, 4.0, style) if paraphrase else "sample")
        got = self.place([o], goal_fn)
        if got is None:
            return None
        pose, g = got
        text, form = P.command(r, loc)
        return self.query(k, text, pose, [exp], anchor_id=o.id, goal=list(g), frame=frame, tags=self.tags(dist, form))

    def _towards(self, k: int, o: GtObject, name: str, np_text: str) -> Query | None:
        r = self.rng
        rooms = [rm for rm in self.s.rooms if np.linalg.norm(rm.centroid - o.xy) > 2.0]
        if not rooms:
            return None
        rm = P.pick(r, rooms)
        dist = P.distance(r, 0.75, 3.0)
        u = (rm.centroid - o.xy) / np.linalg.norm(rm.centroid - o.xy)
        g = T.point_goal(o, u, dist.meters, self.df)
        w = P.pick(r, ("towards", "toward", "in the direction of"))
        loc = f"{dist.text} from {np_text} {w} the {rm.label}"
        got = self.place([o], lambda v: g)
        if got is None:
            return None
        text, form = P.command(r, loc, allow_spot=False)
        exp = ExpectedClause("towards", name, head2=rm.label, distance_m=dist.meters)
        return self.query(k, text, got[0], [exp], anchor_id=o.id, anchor2_id=rm.id, goal=list(g), frame="absolute",
                          tags=self.tags(dist, form, towards=True))

    def paraphrase_units(self, k: int) -> Query | None:
        return self.metric_direction(k, paraphrase=True)

    def frame_probe(self, k: int) -> Query | None:
        r = self.rng
        cands = self.anchors(front=True)
        if not cands:
            return None
        o = P.pick(r, cands)
        name = self.name_of(o)
        pred = P.pick(r, ("left_of", "right_of", "left_of", "right_of", "in_front_of", "behind"))
        cue = P.pick(r, ("relative", "intrinsic"))
        np_text = P.referent(r, P.display_name(r, name))
        exp, loc, goal_fn, frame, dist = self.point_clause(o, name, np_text, pred, cue)

        def differ(xy: np.ndarray) -> bool:  # a probe only where the two readings disagree
            return T.angle_between(T.direction(pred, o, xy, "intrinsic"), T.direction(pred, o, xy, "relative")) >= 90.0
        got = self.place([o], goal_fn, accept=differ)
        if got is None:
            return None
        pose, g = got
        text, form = P.command(r, loc)
        return self.query(k, text, pose, [exp], anchor_id=o.id, goal=list(g), frame=frame,
                          tags=self.tags(dist, form, cue=cue))

    def object_selection(self, k: int) -> Query | None:
        r = self.rng
        o = P.pick(r, self.anchors())
        name = self.name_of(o)
        np_text = P.referent(r, P.display_name(r, name))
        exp, loc, goal_fn, frame, dist = self.point_clause(o, name, np_text, dist=P.distance(r, 0.75, 3.5))
        found: dict = {}

        def check(q: np.ndarray, pose: tuple) -> bool:
            near = T.nearest_objects(self.s.objects, q, {o.id})
            if len(near) < 2 or near[0][0] > 0.3 or near[1][0] - near[0][0] < 0.4:
                return False
            found["t"] = near[0][1]
            return True
        got = self.place([o], goal_fn, check=check)
        if got is None:
            return None
        pose, q = got
        t = found["t"]
        return self.query(k, P.object_question(r, loc), pose, [exp], qtype="object_to_object", anchor_id=o.id,
                          goal=list(t.center), query_point=[round(float(v), 4) for v in q], target_id=t.id,
                          target_label=t.label, frame=frame, tags=self.tags(dist, "question"))

    def between(self, k: int) -> Query | None:
        r = self.rng
        cands = self.anchors()
        if len(cands) < 2:
            return None
        a, b = (cands[i] for i in r.choice(len(cands), 2, replace=False))
        if not 1.5 <= np.linalg.norm(a.xy - b.xy) <= 6.0:
            return None
        na, nb = self.name_of(a), self.name_of(b)
        g = T.between_goal(a, b, self.df)
        got = self.place([a, b], lambda v: g)
        if got is None:
            return None
        loc, noun = P.between(r, P.referent(r, P.display_name(r, na)), P.referent(r, P.display_name(r, nb)))
        text, form = P.command(r, loc, allow_spot=False, noun=noun)
        return self.query(k, text, got[0], [ExpectedClause("between", na, head2=nb)], anchor_id=a.id, anchor2_id=b.id,
                          goal=list(g), tags=self.tags(None, form))

    def near(self, k: int) -> Query | None:
        r = self.rng
        o = P.pick(r, self.anchors())
        name = self.name_of(o)
        np_text = P.referent(r, P.display_name(r, name))
        exp, text, region, dist = self.near_clause(o, name, np_text)
        if region is None:
            return None
        got = self.place([o], lambda v: np.zeros(3), check=lambda g, pose: self.region_ok(region, o, pose))
        if got is None:
            return None
        return self.query(k, text, got[0], [exp], anchor_id=o.id, region=region,
                          tags=self.tags(dist, "question" if text.endswith("?") else "command"))

    def near_clause(self, o: GtObject, name: str, np_text: str):
        r, z = self.rng, round(float(o.center[2]), 4)
        v = r.random()
        if v < 0.6:
            text = P.pick(r, P.NEAR_CMDS).format(p=P.near(r, np_text))
            return (ExpectedClause("near", name), P.polite(r, text),
                    {"kind": "band", "anchor": o.id, "lo": T.NEAR_BAND[0], "hi": T.NEAR_BAND[1], "z": z}, None)
        if v < 0.75:
            return (ExpectedClause("near", name), P.polite(r, P.pick(r, P.GOTO).format(a=np_text)),
                    {"kind": "band", "anchor": o.id, "lo": T.NEAR_BAND[0], "hi": T.NEAR_BAND[1], "z": z}, None)
        reach = float(np.linalg.norm(o.size[:2])) / 2 + 0.4
        dist = P.distance(r, max(0.8, reach), 3.0)
        if dist.meters < reach:
            return None, "", None, None
        text = P.polite(r, P.pick(r, P.AT_DIST).format(d=dist.text, a=np_text))
        return (ExpectedClause("at_distance", name, distance_m=dist.meters), text,
                {"kind": "ring", "anchor": o.id, "radius": dist.meters, "from": self.df, "z": z}, dist)

    def region_ok(self, region: dict, o: GtObject, pose: tuple, need: int = 4) -> bool:
        """The region has reachable free points (≥ need cells of 0.1 m) for the robot at `pose`."""
        s = self.s
        rad = float(np.linalg.norm(o.size[:2])) / 2 + region.get("hi", region.get("radius", 1.0)) + 0.1
        gx, gy = np.meshgrid(np.arange(o.xy[0] - rad, o.xy[0] + rad, 0.1), np.arange(o.xy[1] - rad, o.xy[1] + rad, 0.1))
        pts = np.column_stack([gx.ravel(), gy.ravel()])
        if region["kind"] == "band":
            sd = o.surface_distance(pts)
            inside = (sd >= region["lo"]) & (sd <= region["hi"])
        else:
            radial = o.surface_distance(pts) if region.get("from") == "surface" else np.linalg.norm(pts - o.xy, axis=1)
            inside = np.abs(radial - region["radius"]) <= 0.05
        rc = np.floor((pts[inside] - s.origin) / s.resolution).astype(int)[:, ::-1]
        ok = (rc[:, 0] >= 0) & (rc[:, 1] >= 0) & (rc[:, 0] < s.pgm_free.shape[0]) & (rc[:, 1] < s.pgm_free.shape[1])
        rc = rc[ok]
        lab = s.component_at(np.array(pose[:2]), GOAL_CLEARANCE)
        good = (s.clearance()[rc[:, 0], rc[:, 1]] >= GOAL_CLEARANCE) & \
            (s.components(GOAL_CLEARANCE)[rc[:, 0], rc[:, 1]] == lab)
        return lab != 0 and int(good.sum()) >= need

    def above_below(self, k: int) -> Query | None:
        r = self.rng
        pred = "above" if r.random() < 0.75 else "below"
        cands = [o for o in self.anchors() if pred == "above" or o.z_min > 0.2]
        if not cands:
            return None
        o = P.pick(r, cands)
        name = self.name_of(o)
        dist = P.distance(r, 0.3, 1.5, P.pick(r, ("m", "cm", "words", "ft", "hedge")))
        g = T.vertical_goal(o, pred, dist.meters, self.df)
        if not self.s.free3d(g):
            return None
        got = self.place([o], lambda v: g, check=lambda g, pose: True)
        if got is None:
            return None
        np_text = P.referent(r, P.display_name(r, name))
        text = P.pick(r, P.VERT_FRAMES).format(loc=f"{dist.text} {P.pick(r, P.VERT[pred])} {np_text}")
        return self.query(k, text, got[0], [ExpectedClause(pred, name, distance_m=dist.meters)], anchor_id=o.id,
                          goal=list(g), frame="absolute", tags=self.tags(dist, "question" if "?" in text else "command"))
