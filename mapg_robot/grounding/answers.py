"""The Grounder's last stage: the best attempt -> a grounded result or a question with options.

- A "where is ...?" question (`Mode.where`) is answered with its place whatever the robot can
  reach: `goal_xyz` and `waypoints` always, `nav_pose` null with `nav_reason` when no reachable
  pose is known; when no free cell satisfies it, or the command's spot lies in space the map has
  not seen, the place is the spot the words describe (the likelihood peak).
- A go-command whose goal has no reachable pose asks, and says why (grounding/reach.py): "the
  spot 1 m to the right of the appliance at (4.80, 0.61) is in space the map has not seen" /
  "... can be reached only through space the map has not seen" (kind "unknown_space"), or
  "I cannot reach ..." (kind "unreachable", walls or furniture in the way); the question keeps
  goal_xyz and waypoints and offers "get as close as you can" and "no, never mind".
- `Mode.closest` (that answer chosen): any reachable pose will do, the nearest one to the goal
  (or to the described spot); the result says how far from the goal it stands.
- Every question carries options (grounding/options.py), "no, never mind" last.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from mapg_robot.grounding import goals as G
from mapg_robot.grounding.clauses import Clause, ParsedQuery, Referent
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.ledger import Ledger
from mapg_robot.grounding.options import closest_option, decline_option, spot_option, with_decline
from mapg_robot.grounding.reach import explain, is_unknown, unseen
from mapg_robot.grounding.belief import Belief
from mapg_robot.grounding.result import GroundingResult, SelectedObject
from mapg_robot.grounding.verifier import PRED_WORDS, Clarification
from mapg_robot.scenegraph.model import SceneGraph

#: Clause checks whose failure, with the described spot in unseen space, means "the map has not seen it".
CLAUSE_CHECKS = ("metric_satisfied", "direction_satisfied", "between_satisfied", "near_satisfied")


@dataclass(frozen=True)
class Mode:
    where: bool = False  # a question about a place: answered with it, never asked about reachability
    closest: bool = False  # "get as close as you can": any reachable pose, the nearest to the goal


def phrase(c: Clause) -> str:
    dist = f"{c.distance_m:g} m " if c.distance_m is not None else ""
    tail = f" and {c.anchor2.text}" if c.anchor2 is not None and c.predicate == "between" else ""
    return f"{dist}{PRED_WORDS.get(c.predicate, c.predicate)} {c.anchor.text}{tail}".strip()


def _xy(g: Any) -> str:
    return f"({float(g[0]):.2f}, {float(g[1]):.2f})"


class Answering:
    """Mixin of the Grounder (pipeline.py): needs `config`, `verifier`."""

    def _finish(self, out: GroundingResult, a: Any, q: ParsedQuery, target: Referent | None, graph: SceneGraph,
                ledger: Ledger, fs: FreeSpace | None = None, pose=None, mode: Mode = Mode()) -> GroundingResult:
        out.checks += a.checks
        d, sel = a.density, a.selection
        out.density = d
        ledger.set("spatial", None if d is None else d.summary())
        # a question's point may lie in furniture: its anchor is the belief's, not the free-space posterior's
        out.anchor = self._anchor(a.resolved[0].clause, out.beliefs.get("clauses[0].anchor"), graph,
                                  None if q.type == "object_to_object" else d)
        out.frame = None if d is None else d.frame
        c0 = q.clauses[0]
        hard = [c for c in a.checks if not c.passed and c.hard]
        o2o = q.type == "object_to_object"
        described = self._described(a, fs, hard) if not o2o else None
        if described is not None and (mode.where or mode.closest):  # the spot the words describe
            sel = G.GoalSelection(described, [described], None)
            hard = []
            if mode.closest and fs is not None:
                sel.nav = self._nav(described.xyz, d, fs, pose)
            elif fs is not None:
                why = "is in space the map has not seen" if is_unknown(fs, *described.xyz[:2]) else \
                    "is blocked (no free cell satisfies the command)"
                out.nav_reason = f"no reachable pose: the spot {phrase(c0)} at {_xy(described.xyz)} {why}"
                out.warnings.append(f"the spot {why}: the answer is the place the words describe, not a free cell")
            out.checks = [c for c in out.checks if c.passed or c.name not in CLAUSE_CHECKS]
            a = dataclasses.replace(a, checks=[c for c in a.checks if c.passed or c.name not in CLAUSE_CHECKS])
        elif described is not None and unseen(fs, *described.xyz[:2], None if d is None or d.primary_anchor not in
                                              d.anchors else d.anchors[d.primary_anchor].xy):  # into unseen space
            g = described.xyz
            return self._ask(out, Clarification(
                "unknown_space", f"The spot {phrase(c0)} at {_xy(g)} is in space the map has not seen; should I get "
                "as close as I can?", "goal", [closest_option(g), decline_option()]), ledger, keep=(g, [described]))
        if hard and mode.closest:
            return self._ask(out, Clarification("unreachable", f"I cannot move towards the spot {phrase(c0)} from "
                                                "where I am.", "goal", [decline_option("OK")]), ledger)
        if hard:
            if hard[0].name == "density_nonempty":
                why = a.error or "every point that satisfies it is blocked"
                spot = [] if described is None else [closest_option(described.xyz)]
                ask = "where else should I go?" if described is None else "should I get as close as I can?"
                return self._ask(out, Clarification("no_free_space", f"There is no free space {phrase(c0)} "
                                                    f"({why}); {ask}", "goal",
                                                    spot + [decline_option()]), ledger,
                                 keep=None if described is None else (described.xyz, [described]))
            g = sel.goal.xyz
            r = explain(fs, g[:2], pose, self.config.spatial.footprint_radius, self.config.planner,
                        self.config.verifier.max_nav_distance_m) if fs is not None else None
            if r is not None and r.kind == "robot_outside":
                qn = Clarification("unknown_space", f"I cannot get there: {r.detail}.", "goal", [decline_option("OK")])
            elif r is not None and r.unknown:
                qn = Clarification("unknown_space", f"The spot {phrase(c0)} at {_xy(g)} {r.detail}; should I get as "
                                   "close as I can?", "goal", [closest_option(g), decline_option()])
            else:
                qn = Clarification("unreachable", f"I cannot reach a spot {phrase(c0)} from where I am (the goal is "
                                   f"at {g[0]:.2f}, {g[1]:.2f}); should I get as close as I can?", "goal",
                                   [closest_option(g), decline_option()])
            ledger.set("reach", None if r is None else dataclasses.asdict(r))
            return self._ask(out, qn, ledger, keep=(g, sel.waypoints))
        failed = [c for c in (*out.checks, *a.checks) if not c.passed]
        out.warnings = list(dict.fromkeys(out.warnings + [f"{c.name} ({c.subject}): {c.detail}" for c in failed]))
        out.goal_xyz = tuple(float(v) for v in sel.goal.xyz)
        out.waypoints = [tuple(float(v) for v in w.as_list()) for w in sel.waypoints]
        nav_ok = sel.nav is not None and self.verifier.nav_ok(sel.nav, mode.closest)[0]
        if sel.nav is not None and not nav_ok and mode.where and out.nav_reason is None and fs is not None:
            r = explain(fs, sel.goal.xyz[:2], pose, self.config.spatial.footprint_radius, self.config.planner,
                        self.config.verifier.max_nav_distance_m)
            out.nav_reason = "no reachable pose: " + (r.detail if r.kind == "robot_outside" else
                                                      f"the spot {phrase(c0)} {r.detail}")
        if sel.nav is not None and (nav_ok or not mode.where):
            out.nav, out.nav_pose = sel.nav, (sel.nav.x, sel.nav.y, sel.nav.yaw)
            if mode.closest and sel.nav.distance_to_goal > 0.05:
                out.warnings.append(f"the closest reachable pose is {sel.nav.distance_to_goal:.2f} m from the goal "
                                    f"at {_xy(sel.goal.xyz)} (get as close as you can)")
        elif out.nav_reason is None and not o2o:
            out.nav_reason = "no reachable pose" + (f": {sel.nav.note}" if sel.nav is not None and sel.nav.note else "")
        ledger.set("goal_selection", {"goal": sel.goal.xyz, "log_density": sel.goal.log_density,
                                      "waypoints": [w.as_list() for w in sel.waypoints],
                                      "nav": None if sel.nav is None else dataclasses.asdict(sel.nav),
                                      "nav_reason": out.nav_reason})
        if mode.closest and fs is not None and out.nav_pose is None:
            return self._ask(out, Clarification("unreachable", f"I cannot move towards the spot {phrase(c0)} from "
                                                f"where I am ({out.nav_reason or 'no reachable pose'}).", "goal",
                                                [decline_option("OK")]), ledger, keep=(sel.goal.xyz, sel.waypoints))
        if o2o:
            with ledger.stage("goals"):
                out.selected_objects = self._rank(d, graph, out.beliefs.get("target"))
            ledger.set("objects", [o.to_json() for o in out.selected_objects])
            if not out.selected_objects:
                return self._ask(out, Clarification("no_object", f"No object is {phrase(q.clauses[0])}; "
                                                    "should I go to that spot instead?", "goal",
                                                    [spot_option(sel.goal.xyz), decline_option()]), ledger,
                                 keep=(sel.goal.xyz, sel.waypoints))
        ledger.set("decision", {"status": "grounded", "warnings": out.warnings, "nav_reason": out.nav_reason})
        ledger.set("checks", [c.to_json() for c in out.checks])
        ledger.finish()
        return out

    def _described(self, a: Any, fs: FreeSpace | None, hard: list) -> G.Goal | None:
        """The spot the words describe (the likelihood peak), when the free-space goal does not serve:
        no free cell satisfies the clauses, or a clause check failed and the spot lies in unseen space."""
        d = a.density
        if d is None or fs is None:
            return None
        empty = bool(hard and hard[0].name == "density_nonempty")
        clause_failed = any(not c.passed and c.name in CLAUSE_CHECKS for c in a.checks)
        if not empty and not clause_failed:  # the free-space goal serves (and the peak costs a refinement)
            return None
        if not empty and _seen_around_likelihood_peak(d, fs):  # wherever the refinement takes it, it is seen
            return None
        peak = G.likelihood_peak(d)
        if peak is None or empty:
            return peak
        anchor = d.anchors[d.primary_anchor].xy if d.primary_anchor in d.anchors else None
        if not unseen(fs, *peak.xyz[:2], anchor):
            return None
        g = a.selection.goal if a.selection is not None else None
        tol = self.config.verifier.metric_tol_m
        return peak if g is None or float(np.hypot(*(peak.xyz[:2] - g.xyz[:2]))) > tol else None

    def _nav(self, xyz: np.ndarray, d: Any, fs: FreeSpace, pose) -> G.NavPose:
        face = d.anchors[d.primary_anchor].xy if d is not None and d.primary_anchor in d.anchors else None
        return G.nav_pose(xyz, fs, self.config.spatial.footprint_radius, pose, face, planner_cfg=self.config.planner)

    def _rank(self, d: Any, graph: SceneGraph, target: Belief | None) -> list[SelectedObject]:
        cands = None
        if target is not None and not target.absent:
            cands = [i for i, p in target.candidates if p >= self.config.verifier.plausible_prob]
        weights = None if cands is None else {i: target.prob(i) for i in cands}
        ranked = G.rank_objects(d, graph, self.config.spatial.object_margin_m, candidates=cands, top=0,
                                weights=weights)
        total = sum(o.score for o in ranked) or 1.0
        return [SelectedObject(o.id, o.label, tuple(float(v) for v in o.center), o.score / total) for o in ranked[:2]]

    def _ask(self, out: GroundingResult, qn: Clarification, ledger: Ledger | None = None,
             keep: tuple | None = None) -> GroundingResult:
        """A question; `keep` = (goal xyz, waypoints) a reachability question still reports (nav_pose null)."""
        ledger = ledger or out.ledger
        out.status, out.clarification, out.clarification_kind = "clarification", qn.question, qn.kind
        out.options = with_decline(qn.options)
        out.nav_pose, out.nav, out.selected_objects = None, None, []
        out.goal_xyz, out.waypoints = None, []
        if keep is not None:
            out.goal_xyz = tuple(float(v) for v in keep[0])
            out.waypoints = [tuple(float(v) for v in w.as_list()) for w in keep[1]]
        if out.density is not None and "spatial" not in ledger.sections:
            ledger.set("spatial", out.density.summary())
        ledger.set("decision", {"status": "clarification", **qn.to_json(), "options": out.options})
        ledger.set("checks", [c.to_json() for c in out.checks])
        ledger.finish()
        return out


def _seen_around_likelihood_peak(d: Any, fs: FreeSpace) -> bool:
    """True when every free-space cell within 2.5 density cells (in x and y) of the likelihood's
    arg-max cell is in the grid and known. `goals.likelihood_peak` keeps its refinement only within
    2.5 cells of that cell's center (else the center itself), so the peak is then not in unseen
    space whatever the refinement gives: `_described` answers None without refining it."""
    ll = d.log_likelihood
    if not np.isfinite(ll).any():
        return False
    r, c = divmod(int(np.argmax(ll)), d.shape[1])
    x, y = d.cell_center(r, c)
    m = 2.5 * d.resolution + 1e-6  # a micrometre more: rounding never puts the peak outside
    r0, c0 = fs.cell_of(x - m, y - m)
    r1, c1 = fs.cell_of(x + m, y + m)
    if not (fs.in_grid(r0, c0) and fs.in_grid(r1, c1)):
        return False
    return bool(fs.known[r0:r1 + 1, c0:c1 + 1].all())
