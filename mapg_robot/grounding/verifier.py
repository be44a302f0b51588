"""The MAPG Verifier: checks a grounding, plans corrective retries, and asks instead of guessing.

Referent checks (before any density): the anchor is in the map (else "There is no fridge in the
map (closest: ...)."), its attributes and relational modifiers are met by the best candidate,
and the belief is confident (top probability, margin p1 - p2, normalised entropy; candidates
within `same_place_m` of the best count as one). A failure becomes a clarification question built
from the scene graph: candidates told apart by label, room, colour or the nearest landmark
(the question's words: describe.py).

Goal checks (per density attempt): a non-empty density, mass in free space, the metric
(|‖goal − t_o‖ − d0| within tolerance) and the direction (angle to R_o m(θ0, φ0)) of every clause,
between / near / on / in met, and a reachable, connected navigation pose. Hard failures (empty
density, unreachable) and soft ones (the rest) drive the retries the Grounder runs:
the other frame of reference, wider σ, then the next anchor hypothesis.
Frame ambiguity (intrinsic vs relative differ by more than `ambiguity_deg`, nothing in the
command decides) -> "... — from your view or from the sofa's own front?".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mapg_robot.config.grounding import VerifierConfig
from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.describe import describe, head_word, or_list, phrase, plural
from mapg_robot.grounding.density import GoalDensity
from mapg_robot.grounding.goals import GoalSelection
from mapg_robot.grounding.kernels import AnchorGeom, box_inside, box_surface_distance
from mapg_robot.grounding.options import anchor_option, frame_option
from mapg_robot.grounding.belief import Belief
from mapg_robot.scenegraph.model import SceneGraph

PRED_WORDS = {"left_of": "to the left of", "right_of": "to the right of", "in_front_of": "in front of",
              "behind": "behind", "above": "above", "below": "below", "on": "on", "near": "near",
              "between": "between", "at_distance": "from", "towards": "towards", "away_from": "away from",
              "north_of": "north of", "south_of": "south of", "east_of": "east of", "west_of": "west of",
              "in": "in", "closest_to": "closest to", "farthest_from": "farthest from"}
STRICT_RELATIONS = frozenset({"in", "on", "above", "below"})
#: boxes whose height, long and short side each differ by at most this (log, ~15 %) are one size: an oven
#: and a dishwasher, two nightstands
TWIN_LOG = 0.14


def _same_size(a: np.ndarray, b: np.ndarray) -> bool:
    def key(s: np.ndarray) -> np.ndarray:
        s = np.maximum(np.asarray(s, float), 0.02)
        return np.array([s[2], max(s[0], s[1]), min(s[0], s[1])])
    return bool(np.all(np.abs(np.log(key(a) / key(b))) <= TWIN_LOG))


@dataclass
class Check:
    name: str
    passed: bool
    hard: bool = False
    value: float | None = None
    threshold: float | None = None
    detail: str = ""
    subject: str = ""  # "clauses[0].anchor", "clauses[1]", "goal"

    def to_json(self) -> dict[str, Any]:
        r = lambda v: None if v is None or not math.isfinite(v) else round(float(v), 4)  # noqa: E731
        return {"name": self.name, "subject": self.subject, "passed": self.passed, "hard": self.hard,
                "value": r(self.value), "threshold": r(self.threshold), "detail": self.detail}


@dataclass
class Clarification:
    kind: str  # absent_anchor | ambiguous_anchor | unsatisfied_modifier | ambiguous_frame | no_free_space | ...
    question: str
    subject: str = ""
    options: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "question": self.question, "subject": self.subject, "options": self.options}


@dataclass
class RetryPlan:
    kind: str  # other_frame | wider_sigma | next_anchor
    reason: str
    clause: int | None = None
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple:
        return (self.kind, self.clause, tuple(sorted((k, str(v)) for k, v in self.params.items())))


class Verifier:
    def __init__(self, config: VerifierConfig | None = None, ambiguity_deg: float = 90.0) -> None:
        self.cfg = config or VerifierConfig()
        self.ambiguity_deg = ambiguity_deg

    # ------------------------------------------------------------ describing candidates
    def describe(self, ids: Sequence[str], graph: SceneGraph) -> list[str]:
        """Phrases that tell the candidates apart: "the brown one", "the one in the kitchen", ... (describe.py)."""
        return describe(ids, graph, self.cfg.landmark_max_m)

    # ------------------------------------------------------------ referents
    def _plausible(self, b: Belief) -> list[str]:
        ids = [i for i, p in b.candidates if p >= self.cfg.plausible_prob]
        return ids if len(ids) >= 2 else [i for i, _ in b.candidates[:2]]

    def _options(self, ids: Sequence[str], b: Belief, graph: SceneGraph) -> tuple[list[str], list[dict]]:
        shown = list(ids[: self.cfg.max_options])
        names = self.describe(shown, graph)
        return names, [anchor_option(i, b.labels.get(i, i), n, p=round(b.prob(i), 4)) for i, n in zip(shown, names)]

    def _which(self, ref: Referent, ids: Sequence[str], b: Belief, graph: SceneGraph) -> tuple[str, list[dict]]:
        """"There are 3 chairs — the brown one, the white one or the black one?" (or the one-candidate form)."""
        names, opts = self._options(ids, b, graph)
        head = head_word(ref)
        if len(ids) == 1:
            return f"do you mean {names[0]}?", opts
        more = len(ids) > len(names)
        listed = or_list(names + (["another one"] if more else []))
        return f"there are {len(ids)} {plural(head)} — {listed}?", opts

    def _same_place(self, ids: Sequence[str], graph: SceneGraph) -> bool:
        pts = [graph.objects[i].center[:2] if i in graph.objects else None for i in ids]
        if any(p is None for p in pts):
            return False
        return all(float(np.hypot(*(p - pts[0]))) <= self.cfg.same_place_m for p in pts)

    def check_referent(self, key: str, ref: Referent, b: Belief, graph: SceneGraph,
                       confidence: bool = True) -> tuple[list[Check], Clarification | None]:
        """Checks of one referent's belief and, when one fails, the question to ask."""
        cfg, checks = self.cfg, []
        head = head_word(ref)
        if b.absent:
            misses = list(dict.fromkeys(lab for _, lab, _ in b.near_misses))
            if b.kind == "room":
                rooms = sorted({r.label for r in graph.rooms.values()})
                tail = f" (rooms: {', '.join(rooms)})" if rooms else ""
            else:
                tail = f" (closest: {', '.join(misses)})" if misses else ""
            checks.append(Check("anchor_present", False, True, detail=f"no {head} in the map", subject=key))
            return checks, Clarification("absent_anchor", f"There is no {head} in the map{tail}.", key,
                                         [anchor_option(i, lab, score=round(s, 4)) for i, lab, s in b.near_misses])
        checks.append(Check("anchor_present", True, True, subject=key))
        top = b.top
        sc = b.breakdown.get(top) if top else None
        plaus = self._plausible(b)
        # nested referents that are absent, or relational modifiers / attributes the best candidate misses
        for r in b.relations:
            if r.anchor is not None and r.anchor.absent:
                ih = head_word(r.anchor.referent)
                checks.append(Check("modifier_referent_present", False, True, detail=f"no {ih} in the map",
                                    subject=key))
                q, opts = self._which(ref, plaus if len(plaus) > 1 and b.top_prob < 0.99 else [top], b, graph)
                mod = f"{PRED_WORDS.get(r.predicate, r.predicate)} {phrase(r.anchor.referent)}"
                return checks, Clarification("unsatisfied_modifier", f"There is no {ih} in the map, so '{mod}' "
                                             f"does not tell which {head}; {q}", key, opts)
        # absolute predicates only (in a room, on, above, below): "near" / "closest to" / directions are
        # comparative, the Grounding Agent already picked the candidate that meets them best
        strict = [r for r in b.relations if r.anchor is not None and r.predicate in STRICT_RELATIONS]
        if sc is not None and strict:
            ok = sc.relations >= cfg.relation_min
            checks.append(Check("modifiers_satisfied", ok, True, sc.relations, cfg.relation_min, subject=key))
            if not ok:
                rr = next(r for r in ref.relations if r.predicate in STRICT_RELATIONS)
                what = f"{head} {PRED_WORDS.get(rr.predicate, rr.predicate)} {phrase(rr.anchor)}"
                cands = [i for i in plaus if i in b.labels]
                q, opts = self._which(ref, cands if len(cands) > 1 else [top], b, graph)
                if len(cands) <= 1:
                    q = f"the only {b.labels.get(top, head)} is {self._only(top, graph)}; do you mean that one?"
                return checks, Clarification("unsatisfied_modifier", f"There is no {what}; {q}", key, opts)
        attrs = [a for a in ref.attributes if a]
        if sc is not None and attrs:  # over what the map observed: an unknown colour is no mismatch
            seen = getattr(sc, "attributes_observed", sc.attributes)
            ok = seen >= cfg.attribute_min
            checks.append(Check("attributes_satisfied", ok, True, seen, cfg.attribute_min, subject=key))
            if not ok:
                q, opts = self._which(ref, plaus, b, graph)
                if len(plaus) <= 1:
                    q = f"the only {b.labels.get(top, head)} is {self._only(top, graph)}; do you mean that one?"
                return checks, Clarification("unsatisfied_modifier", f"There is no {' '.join(attrs)} {head}; {q}",
                                             key, opts)
        if not confidence:
            return checks, None
        same = self._same_place(plaus, graph)
        ok_p = b.top_prob >= cfg.min_top_prob or same
        ok_m = b.margin >= cfg.min_margin or same
        ok_h = b.normalized_entropy <= cfg.max_normalized_entropy or same or b.top_prob >= 0.9
        note = "candidates are at one place" if same else ""
        checks += [Check("anchor_top_prob", ok_p, True, b.top_prob, cfg.min_top_prob, note, key),
                   Check("anchor_margin", ok_m, True, b.margin, cfg.min_margin, note, key),
                   Check("anchor_entropy", ok_h, True, b.normalized_entropy, cfg.max_normalized_entropy, note, key)]
        asks = cfg.min_margin > 0  # a verifier that asks about split beliefs at all asks about these too
        rivals = [i for i, p in b.candidates[1:] if p >= cfg.plausible_prob]
        if asks and b.unobserved and rivals and not same:  # "the grey sofa": the speaker tells sofas apart by a colour
            words = " ".join(f"'{w}'" for w in b.unobserved)  # the map does not know, so there are several
            checks.append(Check("attributes_observed", False, True, detail=f"{words} tells {plural(head)} apart, "
                                "and the map knows no candidate's", subject=key))
            ok_p = False
        twins = self._size_twins(ref, b, graph, plaus) if asks and not same else []
        if twins:
            checks.append(Check("anchor_distinct", False, True, detail=f"{', '.join(twins)}: the same label and box "
                                f"size as {b.top}, and no word of the command tells them apart", subject=key))
            plaus = [b.top, *twins] + [i for i in plaus if i != b.top and i not in twins]
        if ok_p and ok_m and ok_h and not twins:
            return checks, None
        q, opts = self._which(ref, plaus, b, graph)
        if b.unobserved:  # say why the words did not decide ("the beige chair" on a map without colours)
            words = " ".join(f"'{w}'" for w in b.unobserved)
            q = f"the map does not know their colours, so {words} does not tell them apart: {q}"
        return checks, Clarification("ambiguous_anchor", q[0].upper() + q[1:], key, opts)

    def _size_twins(self, ref: Referent, b: Belief, graph: SceneGraph, plaus: Sequence[str]) -> list[str]:
        """Plausible rivals of the best candidate that have its label and its box size (each of height, long
        and short side within TWIN_LOG in log): label and size cannot have told them apart, only priors
        (the room, the robot's distance), not a rival the map itself doubts exists; [] when the command has
        words that may ("near the sink", "red", "the second")."""
        if b.kind != "object" or ref.relations or ref.ordinal is not None or \
                any(a not in b.unobserved for a in ref.attributes if a):
            return []
        top = graph.objects.get(b.top or "")
        if top is None:
            return []
        seen = b.breakdown.get(top.id)
        out = []
        for i in plaus:
            o, sc = graph.objects.get(i), b.breakdown.get(i)
            if o is None or i == top.id or o.label != top.label or not _same_size(o.size, top.size):
                continue
            if seen is not None and sc is not None and sc.exists < 0.5 * seen.exists:
                continue  # the map's own evidence says it is probably no object (existence_probability)
            out.append(i)
        return out

    def _only(self, oid: str | None, graph: SceneGraph) -> str:
        o = graph.objects.get(oid or "")
        if o is None:
            return str(oid)
        return f"in the {graph.rooms[o.room].label}" if o.room in graph.rooms else \
            f"at ({o.center[0]:.1f}, {o.center[1]:.1f})"

    # ------------------------------------------------------------ frames
    def frame_question(self, d: GoalDensity, clauses: Sequence[Clause]) -> tuple[list[Check], Clarification | None]:
        checks: list[Check] = []
        for rep in d.clauses:
            c = clauses[rep.index]
            amb = bool(rep.ambiguous_frame) and c.frame == "auto"
            ang = (rep.alternative or {}).get("angle_deg")
            other = (rep.alternative or {}).get("frame")
            detail = f"{rep.frame} chosen ({rep.frame_reason})"
            if amb and other and ang is not None:
                detail += f"; the {other} reading points {ang:.0f} deg away — say 'from my view' or 'its left' to choose"
            checks.append(Check("frame_unambiguous", not amb, self.cfg.ask_on_frame_ambiguity, ang, self.ambiguity_deg,
                                detail, f"clauses[{rep.index}]"))
            if amb and self.cfg.ask_on_frame_ambiguity:
                label = rep.candidates[0].get("label") or head_word(c.anchor)
                dist = f"{c.distance_m:g} m " if c.distance_m is not None else ""
                q = (f"'{dist}{PRED_WORDS.get(c.predicate, c.predicate)} the {label}' — from your view or "
                     f"from the {label}'s own front?")
                alt = (rep.alternative or {}).get("frame")
                return checks, Clarification("ambiguous_frame", q[0].upper() + q[1:], f"clauses[{rep.index}]",
                                             [frame_option(rep.frame), frame_option(alt)])
        return checks, None

    # ------------------------------------------------------------ the goal
    def check_goal(self, d: GoalDensity | None, sel: GoalSelection | None, clauses: Sequence[Clause],
                   require_nav: bool = True, closest: bool = False) -> list[Check]:
        """The goal checks; `closest` ("get as close as you can"): any pose the robot can reach will do."""
        cfg = self.cfg
        if d is None or sel is None or sel.goal is None:
            return [Check("density_nonempty", False, True, detail="no free cell satisfies the clauses", subject="goal")]
        checks = [Check("density_nonempty", True, True, subject="goal"),
                  Check("free_mass", d.free_mass >= cfg.min_free_mass, False, d.free_mass, cfg.min_free_mass,
                        subject="goal")]
        g = np.asarray(sel.goal.xyz, float)
        for rep in d.clauses:
            c = clauses[rep.index]
            cand = max(rep.candidates, key=lambda k: k.get("posterior", 0.0))
            top = max(rep.candidates, key=lambda k: k.get("weight", 0.0))
            if cand is not top and top.get("weight", 0.0) >= cfg.min_top_prob:  # said, never silent
                checks.append(Check("anchor_kept", False, False, cand.get("posterior"), top.get("weight"),
                                    f"free space moved the goal from {top['anchor_id']} (belief {top['weight']:.2f}) "
                                    f"to {cand['anchor_id']} (belief {cand['weight']:.2f})", "goal"))
            if (won := cand.get("overruled")) is not None:  # the density kept the favoured anchor (belief_keep.py)
                checks.append(self._kept_check(rep.index, cand, won, d.free_mass))
            a = d.anchors.get(cand["anchor_id"])
            if a is None:
                continue
            checks += self._clause_checks(rep.index, c, cand, a, d.anchors.get(cand.get("anchor2_id") or ""), g)
        if require_nav:
            nav = sel.nav
            ok, why = self.nav_ok(nav, closest)
            dist = None if nav is None else nav.distance_to_goal
            checks.append(Check("reachable", ok, True, dist, self.cfg.max_nav_distance_m, why, "goal"))
        return checks

    def _kept_check(self, i: int, cand: dict, won: dict, free_mass: float) -> Check:
        """The goal stayed at the anchor the clauses favour although free space (or a peakier kernel) chose
        another: said; hard when the other anchor had taken the peak and the favoured one's reading lies all but
        wholly outside free space (below min_free_mass): it then has no goal of its own to offer, only the other
        anchor's (a question, not a switch). Where the favoured anchor kept the peak and lost only mass, its goal
        is the one the plain mixture gave too."""
        ok = free_mass >= self.cfg.min_free_mass or not won.get("at_peak")
        why = "its kernel made the peak" if won.get("at_peak") else f"it held {won['posterior']:.0%} of the free mass"
        detail = (f"the goal follows the belief: {cand['anchor_id']} kept over {won['anchor_id']} ({why})" if ok else
                  f"the spot by {cand['anchor_id']} lies outside free space ({free_mass:.1%} of its kernel is free); "
                  f"only {won['anchor_id']} would fit, and the words favour {cand['anchor_id']}")
        return Check("anchor_kept", ok, not ok, free_mass, self.cfg.min_free_mass, detail, f"clauses[{i}]")

    def nav_ok(self, nav: Any, closest: bool = False) -> tuple[bool, str]:
        """Whether a NavPose reaches the goal: found, connected to the robot, in sight of the goal, near it
        (`closest`: found and connected is enough)."""
        if nav is None:
            return False, "no navigation pose"
        ok = bool(nav.reachable) and nav.connected_to_robot is not False
        why = nav.note or ("not connected to the robot" if nav.connected_to_robot is False else "")
        if closest:
            return ok, why
        if nav.note.startswith("no line of sight"):
            ok = False  # the nearest reachable cell cannot see the goal: it is behind a wall
        if nav.distance_to_goal > self.cfg.max_nav_distance_m:
            ok, why = False, why or f"the nearest reachable pose is {nav.distance_to_goal:.1f} m from the goal"
        return ok, why

    def _clause_checks(self, i: int, c: Clause, cand: dict, a: AnchorGeom, a2: AnchorGeom | None,
                       g: np.ndarray) -> list[Check]:
        cfg, subj, kind = self.cfg, f"clauses[{i}]", cand.get("kind")
        f = cfg.hedged_tol_factor if c.hedged else 1.0
        out: list[Check] = []
        v = g - a.center
        if kind in ("dirmetric", "ring", "vertical") and c.distance_m is not None:
            d0 = float(cand["d0"])
            if kind == "vertical":
                dist = abs(float(v[2]))
            elif cand.get("distance_from") == "surface":
                dist = float(box_surface_distance(np.array([g[0]]), np.array([g[1]]), a)[0])
            else:
                dist = float(np.hypot(v[0], v[1]))
            tol = f * max(cfg.metric_tol_m, cfg.metric_tol_frac * d0)
            out.append(Check("metric_satisfied", abs(dist - d0) <= tol, False, dist, d0,
                             f"|{dist:.3f} - {d0:.3f}| m, tolerance {tol:.3f} m", subj))
        if kind in ("dirmetric", "vertical"):
            u = np.asarray(cand["direction"], float)
            if kind == "vertical":
                ang = math.degrees(math.atan2(float(np.hypot(v[0], v[1])), float(v[2]) * float(np.sign(u[2]) or 1)))
            else:
                n = float(np.hypot(v[0], v[1]))
                cosv = float(np.dot(v[:2], u[:2]) / max(n * float(np.hypot(u[0], u[1])), 1e-12)) if n > 1e-9 else -1.0
                ang = math.degrees(math.acos(max(-1.0, min(1.0, cosv))))
            tol = min(180.0, f * cfg.direction_tol_deg)
            out.append(Check("direction_satisfied", ang <= tol, False, ang, tol, f"{cand.get('frame')} frame", subj))
        elif kind == "between" and a2 is not None:
            pq = a2.xy - a.xy
            L = float(np.hypot(*pq)) or 1e-9
            s = float(np.dot(g[:2] - a.xy, pq)) / (L * L)
            v2 = g[:2] - a.xy
            across = abs(float(pq[0] * v2[1] - pq[1] * v2[0])) / L
            ok = -0.05 <= s <= 1.05 and across <= f * max(0.25 * L, cfg.metric_tol_m)
            out.append(Check("between_satisfied", ok, False, s, None, f"along {s:.2f}, across {across:.2f} m", subj))
        elif kind == "near":
            dist = float(box_surface_distance(np.array([g[0]]), np.array([g[1]]), a)[0])
            lim = float(cand["gap"]) + 3.0 * float(cand["sigma_m"])
            out.append(Check("near_satisfied", dist <= lim, False, dist, lim, "gap to the box (m)", subj))
        elif kind in ("on", "inside"):
            ok = bool(box_inside(np.array([g[0]]), np.array([g[1]]), a, inset=-0.05)[0])
            out.append(Check(f"{c.predicate}_satisfied", ok, False, detail="goal over the anchor's box", subject=subj))
        elif kind == "region":
            dist = float(box_surface_distance(np.array([g[0]]), np.array([g[1]]), a)[0])
            out.append(Check("in_satisfied", dist <= 0.25, False, dist, 0.25, "distance outside the room (m)", subj))
        return out

    # ------------------------------------------------------------ retries
    def plan_retries(self, checks: Sequence[Check], d: GoalDensity | None, clauses: Sequence[Clause],
                     beliefs: Sequence[Belief | None], tried: set) -> list[RetryPlan]:
        """Corrective retries for the failed goal checks, most conservative first, untried only."""
        failed = [c for c in checks if not c.passed]
        if not failed:
            return []
        hard = any(c.hard for c in failed)
        plans: list[RetryPlan] = []
        bad = {int(c.subject[8:-1]) for c in failed if c.subject.startswith("clauses[")}
        reason = "; ".join(f"{c.name} failed" + (f" ({c.detail})" if c.detail else "") for c in failed[:3])
        if d is not None:
            for rep in d.clauses:
                alt = (rep.alternative or {}).get("frame")
                if alt and clauses[rep.index].frame == "auto" and (rep.index in bad or hard):
                    plans.append(RetryPlan("other_frame", reason, rep.index, {"frame": alt}))
        if hard or (d is not None and d.free_mass < self.cfg.min_free_mass):
            plans.append(RetryPlan("wider_sigma", reason, None, {"factor": self.cfg.wider_sigma_factor}))
        if hard:
            for i, b in enumerate(beliefs):  # a belief the referent checks took as decided is not overturned
                if b is None or b.kind != "object" or (b.top_prob >= self.cfg.min_top_prob and
                                                       b.margin >= self.cfg.min_margin):
                    continue
                nxt = [cid for cid, p in b.candidates[1:] if p >= self.cfg.retry_min_prob]
                if nxt:
                    plans.append(RetryPlan("next_anchor", reason, i, {"anchor": nxt[0]}))
        return [p for p in plans if p.key not in tried]
