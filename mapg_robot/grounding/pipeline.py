"""The MAPG grounding pipeline: command text + scene graph -> goal, or a question (`mapg ground`).

    from mapg_robot.grounding.pipeline import Grounder
    from mapg_robot.grounding.sources import load_source
    src = load_source("logs/default.gt.json")
    res = Grounder().ground("go two meters to the right of the fridge", src.graph, src.freespace, (4.0, 7.5, 0.0))
    res.status, res.goal_xyz, res.nav_pose, res.clarification, res.exit_code, res.to_json()

Stages (each timed and recorded in the ledger): parse (Orchestrator) -> ground (Grounding Agent:
a belief per anchor, anchor2 and the target of a "which X" question; nested modifiers inside) ->
referent checks (Verifier: absent / unmet modifier / ambiguous -> question) -> density (Spatial
Agent) -> goals (peak, top-k, nav pose; object-to-object: objects ranked by density mass) ->
verify (frame ambiguity, goal checks) with corrective retries (other frame, wider σ, next anchor
hypothesis; next waypoint for an unreachable pose) -> the answer (answers.py: a "where is"
question always gets its place, with nav_pose null and nav_reason when nothing reachable stands
near it; an unreachable go-command asks and says whether unseen space is the reason; every
question has options). The cells under and around the robot are free by definition (reach.py).
`to_json()` is the stable `mapg ground --json` record; `exit_code` is 0 when grounded, 2 when a
clarification is needed. Bad input (unparseable text, a malformed pose) raises MapgError (exit 1).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from mapg_robot.config.grounding import GroundingConfig
from mapg_robot.grounding import goals as G
from mapg_robot.grounding.answers import Answering, Mode
from mapg_robot.grounding.clauses import Clause, ParsedQuery, Referent
from mapg_robot.grounding.density import GoalDensity, ResolvedClause, SpatialAgent, SpatialError
from mapg_robot.grounding.freespace import FreeSpace
from mapg_robot.grounding.ledger import Ledger
from mapg_robot.grounding.orchestrator import VIEWER_HEAD, Orchestrator, OrchestratorResult
from mapg_robot.grounding.belief import Belief
from mapg_robot.grounding.referents import GroundingAgent
from mapg_robot.grounding.options import is_question
from mapg_robot.grounding.reach import with_robot
from mapg_robot.grounding.result import AnchorResult, GroundingError, GroundingResult, parse_pose
from mapg_robot.grounding.verifier import Check, RetryPlan, Verifier
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph

VIEWER_ID = "viewer"


@dataclass
class _Attempt:
    label: str
    resolved: list[ResolvedClause]
    density: GoalDensity | None = None
    selection: G.GoalSelection | None = None
    checks: list[Check] = field(default_factory=list)
    error: str = ""

    @property
    def failures(self) -> tuple[int, int]:
        bad = [c for c in self.checks if not c.passed]
        return (sum(c.hard for c in bad), sum(not c.hard for c in bad))


class Grounder(Answering):
    """The MAPG facade: Orchestrator -> Grounding Agent -> Spatial Agent -> goals -> Verifier (answers.py)."""

    def __init__(self, config: GroundingConfig | None = None, density_on_question: bool = False) -> None:
        """`density_on_question`: also compute the (mixture) density when the answer is a question
        about the anchor (for plots and the ledger); off by default, questions stay fast."""
        self.config = config or GroundingConfig()
        self.density_on_question = density_on_question
        self.orchestrator = Orchestrator(self.config.orchestrator)
        self.agent = GroundingAgent(self.config.grounding_agent)
        self.spatial = SpatialAgent(self.config.spatial)
        self.verifier = Verifier(self.config.verifier, self.config.spatial.ambiguity_deg)

    def ground(self, text: str, graph: SceneGraph, freespace: FreeSpace | None = None,
               robot_pose: Sequence[float] | None = None, ledger: Ledger | None = None, *,
               closest: bool = False, question: bool | None = None) -> GroundingResult:
        """Ground one command (see the module docstring). Raises ParseError / GroundingError (MapgError)."""
        ledger = ledger or Ledger(text)
        pose = parse_pose(robot_pose)
        with ledger.stage("parse"):
            parsed = self.orchestrator.parse_detailed(text)
        return self.ground_parsed(parsed, graph, freespace, pose, ledger, closest=closest, question=question)

    # ------------------------------------------------------------------ the pipeline
    def ground_parsed(self, parsed: OrchestratorResult | ParsedQuery, graph: SceneGraph,
                      freespace: FreeSpace | None = None, robot_pose: Sequence[float] | None = None,
                      ledger: Ledger | None = None, *, closest: bool = False,
                      question: bool | None = None) -> GroundingResult:
        """`closest`: "get as close as you can" (any reachable pose, the nearest to the goal);
        `question`: a question about the map, answered with its place (None: from the text, `is_question`)."""
        res = parsed if isinstance(parsed, OrchestratorResult) else OrchestratorResult(parsed)
        q = res.query
        ledger = ledger or Ledger(q.query)
        pose = parse_pose(robot_pose)
        asks = is_question(q.query, q.type, res.verb) if question is None else question
        mode = Mode(where=asks and q.type != "object_to_object", closest=closest and not asks)
        freespace, freed = with_robot(freespace, pose, self.config.spatial.footprint_radius, self.config.planner)
        if freed:
            ledger.note(f"{freed} unknown cells under and around the robot taken as free (its own footprint)")
        ledger.set("parse", {"backend": q.backend, "fallback_reason": res.fallback_reason, "type": q.type,
                             "verb": res.verb, "target": res.target.to_json() if res.target else None,
                             "theme": res.theme.to_json() if res.theme else None,
                             "clauses": [c.to_json() for c in q.clauses], "ignored": list(q.ignored),
                             "elapsed_ms": round(res.elapsed_ms, 3)})
        ledger.set("robot_pose", None if pose is None else list(pose))
        out = GroundingResult(q.query, q.type, "grounded", list(q.clauses), None, None, None, [], None, [], None,
                              ledger, robot_pose=pose)
        if q.ignored:  # words the parser could not place: said, not silently dropped
            out.warnings.append("I ignored: " + ", ".join(f"'{w}'" for w in q.ignored))
        with ledger.stage("ground"):
            sgraph, keyed = self._beliefs(q, res.target, graph, pose)
        out.beliefs = {k: b for k, (_, b, _) in keyed.items()}
        ledger.set("beliefs", {k: b.to_json() for k, b in out.beliefs.items()})
        out.anchor = self._anchor(q.clauses[0], out.beliefs.get("clauses[0].anchor"), sgraph, None)
        with ledger.stage("verify"):
            question = None
            for key, (ref, b, confident) in keyed.items():
                checks, qn = self.verifier.check_referent(key, ref, b, sgraph, confident)
                out.checks += checks
                question = question or qn
        if question is not None and question.kind == "absent_anchor":
            return self._ask(out, question)
        plaus = self._plausible
        pair = [2 if c.predicate == "between" and (c.anchor2 is None or c.anchor2.head == c.anchor.head) else 1
                for c in q.clauses]  # "between the chairs": two instances of one referent
        resolved = [ResolvedClause(c, plaus(out.beliefs[f"clauses[{i}].anchor"], pair[i]),
                                   plaus(out.beliefs[f"clauses[{i}].anchor2"], pair[i]) if c.anchor2 else None)
                    for i, c in enumerate(q.clauses)]
        if question is not None:  # ambiguous anchor / unmet modifier: the density only for the record and plot
            if self.density_on_question:
                out.density = self._attempt("initial", resolved, sgraph, freespace, pose, self.spatial,
                                            ledger, q.type == "object_to_object", mode).density
            return self._ask(out, question)
        first = self._attempt("initial", resolved, sgraph, freespace, pose, self.spatial, ledger,
                              q.type == "object_to_object", mode)
        out.density = first.density
        if first.density is not None:
            with ledger.stage("verify"):
                fchecks, fq = self.verifier.frame_question(first.density, q.clauses)
            out.checks += fchecks
            if fq is not None:
                for k, opt in enumerate(fq.options):  # each reading's goal (density peak), for a console to offer
                    if k == 0 and first.selection is not None and first.selection.goal is not None:  # the default
                        goal = first.selection.goal
                    else:
                        alt = self._with_frame(resolved, int(fq.subject[8:-1]), opt["frame"])
                        with ledger.stage("density"):
                            try:
                                goal = G.peak(self.spatial.density(alt, sgraph, freespace, pose, reuse=first.density))
                            except SpatialError:
                                goal = None
                    opt["goal_xyz"] = None if goal is None else [round(float(v), 4) for v in goal.xyz]
                return self._ask(out, fq)
        best = self._retries(first, q, out, sgraph, freespace, pose, ledger, mode)
        return self._finish(out, best, q, res.target, sgraph, ledger, freespace, pose, mode)

    def warm_up(self) -> None:
        """Load the lazily built parts now, so the first command is as fast as the rest: WordNet, and the
        parser's word lists for unknown words (WordNet's English words, ~0.2 s: the first command with a
        word outside the lexicon, e.g. "dining", waited for it), its spelling and noun indexes."""
        from mapg_robot.grounding import wordnet
        from mapg_robot.grounding.orchestrator import normalize, spelling

        wordnet.available()
        normalize.english_words()
        normalize._delete_index()
        normalize._noun_index()
        for load in spelling.WORD_LISTS:  # the typo corrector's WordNet lists (50-100 ms on a first unknown word)
            load()

    # ------------------------------------------------------------------ referents
    def _beliefs(self, q: ParsedQuery, target: Referent | None, graph: SceneGraph,
                 pose: tuple[float, float, float] | None
                 ) -> tuple[SceneGraph, dict[str, tuple[Referent, Belief, bool]]]:
        entries: list[tuple[str, Referent, bool]] = []
        for i, c in enumerate(q.clauses):
            pair = c.anchor2 is not None and c.anchor2.head == c.anchor.head  # "between the chairs"
            conf = not (c.predicate == "between" and (c.anchor2 is None or pair))
            entries.append((f"clauses[{i}].anchor", c.anchor, conf))
            if c.anchor2 is not None:
                entries.append((f"clauses[{i}].anchor2", c.anchor2, conf))
        if q.type == "object_to_object" and target is not None and target.head not in ("object", "thing", ""):
            entries.append(("target", target, False))
        viewer = [e for e in entries if e[1].head == VIEWER_HEAD]
        sgraph = graph
        if viewer:
            if pose is None:
                raise GroundingError(f"'{viewer[0][1].text or 'me'}' refers to the robot, so the command needs the "
                                     "robot's pose (--robot-pose x,y,yaw)")
            sgraph = _with_viewer(graph, pose)
        others = [e for e in entries if e[1].head != VIEWER_HEAD]
        beliefs = self.agent.resolve_many([r for _, r, _ in others], graph, pose) if others else []
        out: dict[str, tuple[Referent, Belief, bool]] = {}
        it = iter(beliefs)
        for key, ref, conf in entries:
            if ref.head == VIEWER_HEAD:
                b = Belief(ref, candidates=[(VIEWER_ID, 1.0)], margin=1.0, labels={VIEWER_ID: "you"}, considered=1)
            else:
                b = next(it)
            out[key] = (ref, b, conf)
        return sgraph, out

    def _plausible(self, b: Belief, at_least: int = 1) -> dict[str, float]:
        """The anchor hypotheses the density mixes over: those with belief >= verifier.plausible_prob
        (at least the best `at_least`: 'between the chairs' needs two). A 0.2 % reading must not take
        the goal because the likely anchor's kernel lies in a wall ("4 ft west of the wardrobe" is
        not "by the cabinet")."""
        keep = [(i, p) for i, p in b.candidates if p >= self.config.verifier.plausible_prob]
        return dict(keep if len(keep) >= at_least else b.candidates[:at_least])

    def _anchor(self, c: Clause, b: Belief | None, graph: SceneGraph, d: GoalDensity | None) -> AnchorResult | None:
        if b is None:
            return None
        top = b.top
        if d is not None and d.clauses and d.clauses[0].candidates:
            top = max(d.clauses[0].candidates, key=lambda k: k.get("posterior", 0.0))["anchor_id"]
        label = None
        if top in graph.objects:
            label = graph.objects[top].label
        elif top in graph.rooms:
            label = graph.rooms[top].label
        return AnchorResult(top, label, list(b.candidates), b.kind, c.anchor.text)

    # ------------------------------------------------------------------ attempts
    def _attempt(self, label: str, resolved: list[ResolvedClause], graph: SceneGraph, fs: FreeSpace | None,
                 pose: tuple[float, float, float] | None, spatial: SpatialAgent, ledger: Ledger,
                 objects: bool = False, mode: Mode = Mode(), reuse: GoalDensity | None = None) -> _Attempt:
        """One density + goal selection + checks. `objects` (an object-to-object question): the
        answer is an object, so the clauses are checked at the point the question describes (the
        likelihood peak, which may lie inside furniture), the base pose is not required and a
        lower waypoint never replaces the peak (a reachable spot is no reason to change the answer).
        `mode.where` (a "where is" question) likewise keeps its peak and does not require a pose.
        `reuse`: the first attempt's density, whose coarse grids the unchanged clauses take (same result)."""
        a = _Attempt(label, resolved)
        cfg = self.config.spatial
        with ledger.stage("density"):
            try:
                a.density = spatial.density(resolved, graph, fs, pose, reuse=reuse)
            except SpatialError as e:
                a.error = str(e)
        if a.density is not None and not a.density.empty:
            with ledger.stage("goals"):
                a.selection = G.select_goals(a.density, fs, cfg.top_k, cfg.top_k_separation_m,
                                             cfg.footprint_radius, pose, self.config.planner)
                if not objects and not mode.where:
                    self._reachable_waypoint(a, fs, pose, ledger, mode.closest)
        checked = a.selection
        if objects and a.selection is not None and a.selection.goal is not None:
            checked = G.GoalSelection(G.likelihood_peak(a.density), a.selection.waypoints, a.selection.nav)
        with ledger.stage("verify"):
            a.checks = self.verifier.check_goal(a.density, checked, [r.clause for r in resolved],
                                                require_nav=fs is not None and not objects and not mode.where,
                                                closest=mode.closest)
        if a.error:
            a.checks[0].detail = a.error
        ledger.append("attempts", {"label": label, "error": a.error or None,
                                   "failed": [c.name + (f" ({c.subject})" if c.subject else "")
                                              for c in a.checks if not c.passed],
                                   "goal": None if a.selection is None or a.selection.goal is None
                                   else a.selection.goal.xyz, "frame": a.density.frame if a.density else None})
        return a

    def _reachable_waypoint(self, a: _Attempt, fs: FreeSpace | None, pose, ledger: Ledger,
                            closest: bool = False) -> None:
        """An unreachable nav pose for the peak: try the next top-k waypoints (a recorded retry)."""
        sel = a.selection
        if fs is None or sel is None or sel.nav is None:
            return
        ok, why = self.verifier.nav_ok(sel.nav, closest)
        if ok:
            return
        cfg = self.config.spatial
        face = a.density.anchors[a.density.primary_anchor].xy if a.density.primary_anchor in a.density.anchors \
            else None
        retry = ledger.add_retry("next_waypoint", why or "no reachable pose for the peak",
                                 {"waypoints": len(sel.waypoints) - 1})
        for k, w in enumerate(sel.waypoints[1:], 1):
            nav = G.nav_pose(w.xyz, fs, cfg.footprint_radius, pose, face, max_candidates=64,
                             planner_cfg=self.config.planner)
            if self.verifier.nav_ok(nav, closest)[0]:
                a.selection = G.GoalSelection(w, [w] + [x for x in sel.waypoints if x is not w], nav)
                retry.outcome = f"accepted: waypoint {k + 1}"
                return
        retry.outcome = "failed: no waypoint has a reachable pose"

    @staticmethod
    def _with_frame(resolved: list[ResolvedClause], i: int, frame: str) -> list[ResolvedClause]:
        out = list(resolved)
        out[i] = dataclasses.replace(resolved[i], clause=dataclasses.replace(resolved[i].clause, frame=frame))
        return out

    def _apply(self, plan: RetryPlan, resolved: list[ResolvedClause]) -> tuple[list[ResolvedClause], SpatialAgent]:
        if plan.kind == "other_frame":
            return self._with_frame(resolved, int(plan.clause), plan.params["frame"]), self.spatial
        if plan.kind == "next_anchor":
            out = list(resolved)
            out[int(plan.clause)] = dataclasses.replace(resolved[int(plan.clause)], anchor=plan.params["anchor"])
            return out, self.spatial
        f, s = plan.params["factor"], self.config.spatial
        wider = s.model_copy(update={"sigma_min": s.sigma_min * f, "sigma_frac": s.sigma_frac * f,
                                     "near_sigma_frac": min(2.0, s.near_sigma_frac * f)})
        return resolved, SpatialAgent(wider)

    def _retries(self, first: _Attempt, q: ParsedQuery, out: GroundingResult, graph: SceneGraph,
                 fs: FreeSpace | None, pose, ledger: Ledger, mode: Mode = Mode()) -> _Attempt:
        attempts, tried = [first], set()
        beliefs = [out.beliefs.get(f"clauses[{i}].anchor") for i in range(len(q.clauses))]
        budget = self.config.verifier.retry_budget_ms
        while attempts[-1].failures != (0, 0) and len(attempts) <= self.config.verifier.max_retries:
            spent = sum(ledger.timings_ms.get(k, 0.0) for k in ("density", "goals", "verify"))
            if spent > budget:
                ledger.note(f"retries stopped: {spent:.0f} ms spent on densities, over the {budget:g} ms budget")
                break
            plans = self.verifier.plan_retries(first.checks, first.density, q.clauses, beliefs, tried)
            if not plans:
                break
            plan = plans[0]
            tried.add(plan.key)
            retry = ledger.add_retry(plan.kind, plan.reason, {"clause": plan.clause, **plan.params})
            resolved, spatial = self._apply(plan, first.resolved)
            a = self._attempt(plan.kind, resolved, graph, fs, pose, spatial, ledger, q.type == "object_to_object",
                              mode, first.density)
            if plan.kind == "other_frame" and a.density is not None:  # say why the frame is not the default
                rep = a.density.clauses[int(plan.clause)]
                rep.frame_reason = f"corrective retry: the default reading failed ({plan.reason[:80]})"
            attempts.append(a)
            if a.failures == (0, 0):
                retry.outcome = "accepted"
                return a
            retry.outcome = "rejected: " + ", ".join(c.name for c in a.checks if not c.passed)
        # another anchor hypothesis is an answer only when it passes every check: "left of the coat
        # rack" is no fallback for an unreachable "left of the shelf" (that one asks instead)
        usable = [a for a in attempts if a.label != "next_anchor" or a.failures == (0, 0)]
        best = min(usable, key=lambda a: (*a.failures, attempts.index(a)))
        if best is not first:
            for r in ledger.retries:
                if r.kind == best.label and r.outcome.startswith("rejected"):
                    r.outcome = "accepted (fewest failed checks): " + r.outcome[len("rejected: "):]
                    break
        return best


def _with_viewer(graph: SceneGraph, pose: tuple[float, float, float]) -> SceneGraph:
    """A shallow copy of the graph with the robot as an object ("to my left", "in front of me")."""
    node = ObjectNode(VIEWER_ID, {"viewer": 1.0}, np.array([pose[0], pose[1], graph.floor_z + 0.5]),
                      np.array([0.5, 0.5, 1.0]), pose[2], True)
    objects = {k: v for k, v in graph.objects.items() if k != VIEWER_ID}
    objects[VIEWER_ID] = node
    return SceneGraph(objects=objects, rooms=graph.rooms, edges=graph.edges, frame_id=graph.frame_id,
                      floor_z=graph.floor_z, occupancy=graph.occupancy, metadata=graph.metadata)
