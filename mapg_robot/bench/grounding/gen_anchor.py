"""Query generators, part 2: multi-clause commands, anchor disambiguation (colour, relational
modifiers, rooms) and the ambiguous / absent-anchor probes that expect a clarification."""

from __future__ import annotations

import numpy as np

from mapg_robot.bench.grounding import phrases as P
from mapg_robot.bench.grounding import truth as T
from mapg_robot.bench.grounding.gen_base import BLOCKED_NAMES, _Gen, colors_clash
from mapg_robot.bench.grounding.queries import ExpectedClause, Query
from mapg_robot.bench.grounding.scene import GtObject


class Generator(_Gen):
    # ------------------------------------------------------------------ multi-clause
    def multi_clause(self, k: int) -> Query | None:
        r = self.rng
        o = P.pick(r, self.anchors())
        name = self.name_of(o)
        np_text = P.referent(r, P.display_name(r, name))
        exp, loc, goal_fn, frame, dist = self.point_clause(o, name, np_text)
        got = self.place([o], goal_fn)
        if got is None:
            return None
        pose, g = got
        if r.random() < 0.7:
            near = [b for b in self.anchors() if b.id != o.id and 0.6 <= float(b.surface_distance(g[None, :2])[0]) <= 0.9]
            if not near:
                return None
            b = P.pick(r, near)
            nb = self.name_of(b)
            npb = P.referent(r, P.display_name(r, nb))
            second, nearp = ExpectedClause("near", nb, anchor_id=b.id), P.near(r, npb)
            verb = P.pick(r, ("go", "move", "navigate", "head", "drive"))
            text = P.pick(r, (f"{verb} {loc}, {nearp}", f"{verb} {loc} and {nearp}", f"{verb} {nearp} and {loc}",
                              f"place the cup {nearp} and {loc}", f"find a spot {nearp} that is {loc}",
                              f"where is a point {nearp} and {loc}?", f"{verb} somewhere {nearp}, {loc}"))
            b_id = b.id
        else:
            rm = self.s.room_at(g[:2])
            if rm is None or not self._inside(rm.polygon, g[:2], 0.3):
                return None
            second = ExpectedClause("in", rm.label, anchor_id=rm.id)
            verb = P.pick(r, ("go", "move", "navigate", "head"))
            text = P.pick(r, (f"{verb} {loc}, somewhere in the {rm.label}", f"{verb} {loc} and stay in the {rm.label}",
                              f"{verb} {loc} while staying inside the {rm.label}",
                              f"in the {rm.label}, {verb} {loc}"))
            b_id = rm.id
        text = P.polite(r, text)
        return self.query(k, text, pose, [exp, second], anchor_id=o.id, goal=list(g), frame=frame,
                          tags=self.tags(dist, "question" if text.endswith("?") else "command", second=b_id))

    @staticmethod
    def _inside(poly: np.ndarray, xy: np.ndarray, inset: float) -> bool:
        lo, hi = poly.min(axis=0), poly.max(axis=0)  # the sim's rooms are axis-aligned rectangles
        return bool(np.all(xy >= lo + inset) and np.all(xy <= hi - inset))

    # ------------------------------------------------------------------ disambiguated anchors
    def _groups(self) -> list[tuple[str, list[GtObject]]]:
        """(name, objects it names) for names shared by ≥ 2 objects (no doors)."""
        names = sorted({n for o in self.s.objects if o.label != "door" for n in o.names if n not in BLOCKED_NAMES})
        out = []
        for n in names:
            g = self.s.matching(n)
            if len(g) >= 2 and all(o.label != "door" for o in g):
                out.append((n, g))
        return out

    def _main_clause(self, k: int, o: GtObject, head: str, np_text: str, extra: dict) -> Query | None:
        """A point clause (75 %) or a near clause about the disambiguated anchor."""
        r = self.rng
        if r.random() < 0.75:
            exp, loc, goal_fn, frame, dist = self.point_clause(o, head, np_text)
            got = self.place([o], goal_fn)
            if got is None:
                return None
            text, form = P.command(r, loc)
            exp.attributes, exp.relation = extra.get("attributes", []), extra.get("relation")
            return self.query(k, text, got[0], [exp], anchor_id=o.id, goal=list(got[1]), frame=frame,
                              tags=self.tags(dist, form, modifier=extra["modifier"]))
        exp, text, region, dist = self.near_clause(o, head, np_text)
        if region is None:
            return None
        got = self.place([o], lambda v: np.zeros(3), check=lambda g, pose: self.region_ok(region, o, pose))
        if got is None:
            return None
        exp.attributes, exp.relation = extra.get("attributes", []), extra.get("relation")
        return self.query(k, text, got[0], [exp], anchor_id=o.id, region=region,
                          tags=self.tags(dist, "command", modifier=extra["modifier"]))

    def anchor_attribute(self, k: int) -> Query | None:
        r = self.rng
        opts = [(n, o) for n, g in self._groups() for o in g
                if o.color and all(not colors_clash(o.color, x.color) for x in g if x.id != o.id)]
        if not opts:
            return None
        n, o = opts[int(r.integers(len(opts)))]
        np_text = P.referent(r, P.display_name(r, n), color=o.color)
        return self._main_clause(k, o, n, np_text, {"attributes": [o.color], "modifier": "color"})

    def anchor_relation(self, k: int) -> Query | None:
        r = self.rng
        groups = self._groups()
        if not groups:
            return None
        if r.random() < 0.55:
            opts = []
            for n, g in groups:
                for o in g:
                    ids = {x.id for x in g}
                    for ref in self.anchors():
                        if ref.id in ids or n in ref.names:
                            continue
                        d0 = T.gap(o, ref)
                        if d0 <= 0.6 and all(T.gap(x, ref) >= max(1.5, d0 + 1.0) for x in g if x.id != o.id):
                            opts.append((n, o, ref))
            if not opts:
                return None
            n, o, ref = opts[int(r.integers(len(opts)))]
            rn = self.name_of(ref)
            rel, pred = P.relation_near(r, P.referent(r, P.display_name(r, rn)))
            np_text = P.referent(r, P.display_name(r, n), relation=rel)
            return self._main_clause(k, o, n, np_text, {"relation": [pred, rn], "modifier": "near"})
        opts = []
        for n, g in groups:
            rooms = [x.room for x in g]
            for o in g:
                rm = self.s.room(o.room)
                if rm is not None and rooms.count(o.room) == 1 and len(set(rooms)) >= 2 \
                        and sum(1 for x in self.s.rooms if x.label == rm.label) == 1:
                    opts.append((n, o, rm))
        if not opts:
            return None
        n, o, rm = opts[int(r.integers(len(opts)))]
        np_text = P.referent(r, P.display_name(r, n), relation=P.relation_room(r, rm.label))
        return self._main_clause(k, o, n, np_text, {"relation": ["in", rm.label], "modifier": "room"})

    # ------------------------------------------------------------------ clarification probes
    def ambiguous(self, k: int) -> Query | None:
        r = self.rng
        if r.random() < 0.7:
            groups = [(n, g) for n, g in self._groups() if sum(1 for o in g if o.label.lower() == n) >= 2]
            if not groups:
                return None
            n, g = groups[int(r.integers(len(groups)))]
            same = [o for o in g if o.label.lower() == n]
            a, b = (same[i] for i in r.choice(len(same), 2, replace=False))

            def balanced(xy: np.ndarray) -> bool:  # both instances about equally far, both in sight
                da, db = (float(np.linalg.norm(xy - x.xy)) for x in (a, b))
                others = [float(np.linalg.norm(xy - x.xy)) for x in g if x.id not in (a.id, b.id)]
                return max(da, db) / min(da, db) <= 1.35 and all(d > max(da, db) for d in others)
            pose = self.s.sample_robot_pose(r, [a, b], d_max=8.0, accept=balanced)
            if pose is None:
                return None
            kind, head = "ambiguous", n
        else:
            from mapg_robot.sim.catalog import CATALOG

            present = {w for o in self.s.objects for nm in o.names for w in nm.split()}
            absent = [c.label.lower() for c in CATALOG if c.label != "door" and not (set(c.label.lower().split()) & present)
                      and not any(self.s.matching(x) for x in (*c.synonyms, *c.confusable))]
            if not absent:
                return None
            head = P.pick(r, absent)
            pose = self.s.sample_robot_pose(r, [P.pick(r, self.anchors())])
            if pose is None:
                return None
            kind = "absent"
        np_text = P.referent(r, P.display_name(r, head))
        if r.random() < 0.7:
            pred = P.pick(r, T.HORIZONTAL)
            dist = P.distance(r) if r.random() < 0.8 else None
            exp = ExpectedClause(pred, head, distance_m=None if dist is None else dist.meters)
            text, form = P.command(r, P.located(r, dist, P.direction(r, pred, np_text, head)))
        else:
            dist = None
            exp = ExpectedClause("near", head)
            text, form = P.pick(r, P.NEAR_CMDS).format(p=P.near(r, np_text)), "command"
        return self.query(k, text, pose, [exp], expect_clarification=True, tags=self.tags(dist, form, probe=kind))
