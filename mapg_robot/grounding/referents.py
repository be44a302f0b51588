"""The Grounding Agent: a belief B(o) over scene-graph objects (or rooms) for a referent.

    agent = GroundingAgent()
    belief = agent.resolve(referent, graph, robot_pose=(x, y, yaw))
    belief.candidates  # [(object_id, p), ...] best first; belief.entropy, belief.margin, belief.absent

Evidence (combined as in `mapg_robot/config/grounding_agent.py`): label similarity
(`lexical.label_similarity`, expected over the node's label posterior, `label_belief`, and its
synonyms; the head alone and with its non-colour modifiers, "l shaped sofa", a phrase that is a
label of the map using up its words), attributes (colour neighbourhoods, expected over a mapped node's colour votes, an unknown colour no
mismatch; size relative to the other instances of the class, free words against the node's
words, "on the right"/"nearest" selectors), relational modifiers resolved recursively (the inner
referent gets its own belief; a candidate's relation score is the expectation of a `relations`
kernel over it), a mild salience prior (distance to the robot, recency, observation count), the
probability that a mapped node exists at all given how often it was seen against how often the
objects around it were (`belief.existence_probability`; a two-frame track beside a 113-frame twin
is a likely false detection, not a second candidate; these two priors are `candidate_priors.py`) and,
when configured, CLIP-style image-text similarity (`embedders`). A referent whose best label
score is below `absent_threshold` is absent: no candidates, the nearest misses listed. A head that
names a room ("the kitchen") resolves to rooms (`kind="room"`).
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np

from mapg_robot.config.grounding_agent import GroundingAgentConfig
from mapg_robot.grounding import candidate_priors as priors
from mapg_robot.grounding import embedders
from mapg_robot.grounding import fine_posterior, lexical, ordinals, size_prior, wordnet
from mapg_robot.grounding import relations as rel
from mapg_robot.grounding.belief import Belief, CandidateScore, RelationResult
from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.colour_votes import colour_factor, colour_votes
from mapg_robot.grounding.referent_context import ContextCache, GraphContext
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph

#: Anchor heads that mean the speaker / the robot: "the stool on the right", "the chair near me".
DEICTIC_HEADS = frozenset({"", "me", "you", "robot", "here", "viewer", "us", "myself", "yourself", "i", "side",
                           "right", "left", "front", "back", "middle", "center", "centre"})
SELECTOR_OF = {"left_of": "left", "right_of": "right", "in_front_of": "front", "behind": "back", "near": "near",
               "closest_to": "near", "farthest_from": "far", "away_from": "far"}
PEER_BAND = 0.1 + 1e-9  # candidates within this label score of the best count as instances of the class


def _viewer(robot_pose: Any) -> rel.Viewer | None:
    if robot_pose is None or isinstance(robot_pose, rel.Viewer):
        return robot_pose
    x, y, *rest = (float(v) for v in robot_pose)
    return rel.Viewer(x, y, rest[0] if rest else 0.0)


def _softmax(logits: np.ndarray) -> np.ndarray:
    z = np.exp(logits - logits.max())
    return z / z.sum()


def _finish(belief: Belief, ids: Sequence[str], probs: np.ndarray, scores: list[CandidateScore],
            labels: Sequence[str], cfg: GroundingAgentConfig) -> Belief:
    belief.considered = len(probs)
    nz = probs[probs > 0]
    belief.entropy = float(-(nz * np.log(nz)).sum())
    order = np.argsort(-probs, kind="stable")
    ps = probs[order]
    belief.margin = float(ps[0] - (ps[1] if len(ps) > 1 else 0.0))
    keep = [k for k in order[:cfg.max_candidates] if probs[k] >= cfg.min_probability] or [int(order[0])]
    total = float(probs[keep].sum())
    belief.candidates = [(ids[k], float(probs[k]) / total) for k in keep]
    belief.breakdown = {ids[k]: scores[k] for k in keep}
    belief.labels = {ids[k]: labels[k] for k in keep}
    return belief


class GroundingAgent:
    """Resolves referents against a scene graph (see the module docstring)."""

    def __init__(self, config: GroundingAgentConfig | None = None) -> None:
        self.config = config or GroundingAgentConfig()
        wn = self.config.wordnet
        wordnet.configure(wn.enabled, wn.roots, wn.cache)  # process-wide: one shared, lazily loaded reader
        self.params = rel.KernelParams(**self.config.kernels.model_dump())
        clip = self.config.clip
        self.embedder = None if clip.embedder is None else embedders.create(clip.embedder, clip.options)
        self.contexts = ContextCache(self.config)  # per-graph arrays, kept while the graph is unchanged
        self._exists: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # graph arrays -> P(exists) memo

    def resolve(self, referent: Referent, graph: SceneGraph, robot_pose: Any = None) -> Belief:
        """B(o) for `referent`; `robot_pose` = (x, y, yaw) in map (or a relations.Viewer), optional."""
        return self.resolve_many([referent], graph, robot_pose)[0]

    def resolve_many(self, referents: Sequence[Referent], graph: SceneGraph, robot_pose: Any = None) -> list[Belief]:
        """Beliefs for several referents of one command, sharing the per-graph arrays."""
        ctx = GraphContext(graph, _viewer(robot_pose), self.config, self.contexts)
        out = [self._resolve(r, ctx, 0) for r in referents]
        if not wordnet.available():
            note = f"WordNet unavailable ({wordnet.status().error}): lexical tables only"
            for b in out:
                b.notes.append(note)
        return out

    # ------------------------------------------------------------ rooms

    def _room_belief(self, ref: Referent, ctx: GraphContext, object_best: float,
                     member=lambda: 0.0) -> Belief | None:
        """`member()`: the objects' fine-posterior score (fine_posterior.member_score), asked only when it matters."""
        named = lexical.room_label(ref.head)
        rooms = list(ctx.graph.rooms.values())
        scores = np.array([max(lexical.label_similarity(ref.head, r.label),
                               1.0 if named and lexical.room_label(r.label) == named else 0.0) for r in rooms])
        best = float(scores.max()) if len(scores) else 0.0
        if best < self.config.room_match_min:
            if named and max(object_best, member()) < self.config.room_match_min:
                return Belief(ref, kind="room", absent=True, notes=[f"no {named} in the map"])
            return None
        if best < object_best:
            return None
        object_best = max(object_best, member())
        if best < object_best or (best == object_best and not named):
            return None
        cfg, sal = self.config, self.config.salience
        keep = np.flatnonzero(scores >= cfg.absent_threshold)
        rooms, scores = [rooms[k] for k in keep], scores[keep]
        logits = scores / cfg.label_temperature
        if ctx.viewer is not None:  # mild: the room the robot is in, then nearer rooms
            d = np.array([float(r.distance_xy(ctx.viewer.xy[None, :])[0]) for r in rooms])
            logits = logits - sal.distance_weight * np.minimum(d, sal.distance_cap_m) / sal.distance_cap_m
        cs = [CandidateScore(float(s), "room", logit=float(lg)) for s, lg in zip(scores, logits)]
        b = Belief(ref, kind="room")
        if ref.attributes or ref.relations:
            b.notes.append("modifiers of a room are not used: " + ", ".join(
                [*ref.attributes, *(f"{r.predicate} {r.anchor.text}" for r in ref.relations)]))
        return _finish(b, [r.id for r in rooms], _softmax(logits), cs, [r.label for r in rooms], cfg)

    # ------------------------------------------------------------ objects

    def _resolve(self, ref: Referent, ctx: GraphContext, depth: int) -> Belief:
        cfg = self.config
        head = lexical.normalize(ref.head)
        head = "object" if head in ("", "one", "ones") else head  # "the red one": any object
        scores, tiers = ctx.label_scores(head)
        attrs = list(ref.attributes)
        words = head.split()
        if len(words) > 1 and (not len(scores) or scores.max() < 1.0):  # head "purple armchair"
            for k in (2, 1):
                if len(words) > k and lexical.classify_attribute(" ".join(words[:k]))[0] != "free":
                    attrs, head = [" ".join(words[:k]), *attrs], " ".join(words[k:])
                    scores, tiers = ctx.label_scores(head)
                    break
        kinds = [lexical.classify_attribute(a) for a in attrs]
        words = [lexical.normalize(a) for a, (k, _) in zip(attrs, kinds) if k in ("free", "size")]
        if words and head:
            ps, pt = ctx.label_scores(" ".join(words + [head]))
            if len(ps) and ps.max() >= lexical.SYNONYM:
                # the whole phrase names a class of the map ("2 seater sofa"): its words are used up
                # by the label, and a node that matches the head alone is the more general thing
                scores = np.minimum(scores, lexical.COMPOUND_GENERAL)
                keep = [(a, k) for a, k in zip(attrs, kinds) if lexical.normalize(a) not in set(words)]
                attrs, kinds = [a for a, _ in keep], [k for _, k in keep]
            better = ps > scores
            scores = np.where(better, ps, scores)
            tiers = [pt[i] if better[i] else tiers[i] for i in range(len(tiers))]
        best = float(scores.max()) if len(scores) else 0.0
        room = self._room_belief(ref, ctx, best, lambda: fine_posterior.member_score(head, ctx.nodes, scores)) \
            if head else None
        if room is not None:
            return room
        belief = Belief(ref)
        if best < cfg.absent_threshold:
            belief.absent = True
            order = [int(i) for i in np.argsort(-scores, kind="stable")[:3] if scores[i] > 0]
            belief.near_misses = [(ctx.nodes[i].id, ctx.nodes[i].label, float(scores[i])) for i in order]
            belief.notes.append(f"no {ref.head or 'object'} in the map" + (
                " (nearest: " + ", ".join(f"{lab} {s:.2f}" for _, lab, s in belief.near_misses) + ")"
                if belief.near_misses else ""))
            return belief
        P = np.flatnonzero(scores >= cfg.absent_threshold)
        cands = ctx.boxes.take(P)
        peers = scores[P] >= float(scores[P].max()) - PEER_BAND
        top_tier = tiers[int(P[np.argmax(scores[P])])]
        if top_tier in ("coarse", "fuzzy", "generic", "kind", "wordnet", "compound"):
            belief.notes.append(f"best label match is {top_tier}, not exact")
        attr, attr_seen = self._attributes(attrs, kinds, ctx, P, cands, peers, belief.notes, belief.unobserved)
        rel_logit, rel_raw = self._relations(ref, ctx, P, cands, peers, depth, belief)
        if ref.ordinal is not None:
            rel_logit = rel_logit + self._ordinal(ref, ctx, P, cands, peers, depth, belief)
        plabels = [ctx.arrays.labels[i] for i in P]
        label_logit, fine, note = fine_posterior.fine_logits(
            fine_posterior.compound_head(head, words, plabels), plabels, [tiers[i] for i in P], scores[P], cands.size,
            cfg.label_temperature, lambda: ctx.fine_context(P), ctx.arrays.fine_memo)
        if note:
            belief.notes.append(note)
        size, note = size_prior.size_logits(head, [tiers[i] for i in P], cands.size, self.config.size_weight)
        if note and not fine.any():
            belief.notes.append(note)
        rel_logit = rel_logit + np.where(fine, 0.0, size)
        sal = priors.salience(cfg.salience, ctx, P)
        clip = np.zeros(len(P))
        if self.embedder is not None:
            clip, _, note = embedders.similarity_logits(self.embedder, " ".join([*attrs, head]),
                                                        [ctx.nodes[i].embedding for i in P], cfg.clip.weight,
                                                        cfg.clip.logit_scale)
            if note:
                belief.notes.append(note)
        exists = priors.existence(cfg.existence, self._exists, ctx, P, peers, belief.notes)
        logits = label_logit + cfg.attribute_weight * np.log(attr) + rel_logit + sal + clip + np.log(exists)
        probs = _softmax(logits)
        cs = [CandidateScore(float(scores[i]), tiers[i], float(attr[k]), float(rel_raw[k]), float(np.exp(sal[k])),
                             float(logits[k]), float(clip[k]), float(attr_seen[k]), float(exists[k]))
              for k, i in enumerate(P)]
        return _finish(belief, cands.ids, probs, cs, [ctx.nodes[i].label for i in P], cfg)

    def _attributes(self, attrs: Sequence[str], kinds: list[tuple[str, str]], ctx: GraphContext, P: np.ndarray,
                    cands: rel.Boxes, peers: np.ndarray, notes: list[str],
                    unobserved: list[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(factor per candidate, the factor over the attributes each candidate was observed with).

        A colour the map does not know for a node is no mismatch: 0.5 (a known match still wins),
        and it is left out of the second array (what the Verifier checks). A colour the map knows
        for no candidate is not used at all and is listed in `unobserved`."""
        out, checked = np.ones(len(P)), np.ones(len(P))
        for attr, (kind, word) in zip(attrs, kinds):
            f = np.ones(len(P))
            known = np.ones(len(P), bool)
            if kind == "color":
                cols = [ctx.nodes[i].attributes.get("color") or ctx.nodes[i].attributes.get("colour") for i in P]
                votes = [colour_votes(ctx.nodes[i].attributes) for i in P]
                other = np.array([lexical.text_matches(attr, ctx.node_texts(i, colors=False)) for i in P])
                if not any(cols) and not any(votes) and not other.any():
                    notes.append(f"the map knows no candidate's colour: '{attr}' not used")
                    if unobserved is not None:
                        unobserved.append(attr)
                    continue
                f = np.array([colour_factor(word, c, v) for c, v in zip(cols, votes)])
                known = np.array([bool(c) or bool(v) for c, v in zip(cols, votes)]) | other
                f = np.where(other, 1.0, f)  # "wooden": a material attribute, or a word of the label
            elif kind == "size":
                measure, sign, sup = lexical.SIZE_WORDS[word]
                if peers.sum() > 1:
                    f[peers] = rel.size_scores(measure, sign, sup, cands.take(np.flatnonzero(peers)))
            elif kind == "selector":
                if peers.sum() > 1:
                    s, how = rel.selector_scores(word, cands.take(np.flatnonzero(peers)), ctx.viewer,
                                                 self.params.selector_tau_m)
                    f[peers] = s
                    if how.startswith("no robot pose"):
                        notes.append(f"'{attr}': {how}")
            else:
                hit = np.array([lexical.text_matches(attr, ctx.node_texts(i)) for i in P])
                if not hit.any():
                    notes.append(f"'{attr}' is not known for any candidate: not used")
                    continue
                f = np.where(hit, 1.0, 0.25)
            out *= f
            checked *= np.where(known, f, 1.0)
        return out, checked

    def _relations(self, ref: Referent, ctx: GraphContext, P: np.ndarray, cands: rel.Boxes, peers: np.ndarray,
                   depth: int, belief: Belief) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        logit, raw = np.zeros(len(P)), np.ones(len(P))
        counted = ordinals.counting_relation(ref)
        for r in ref.relations:
            if r is counted:  # "the second chair from the door": the ordinal counts along it
                continue
            pred, head = r.predicate, lexical.normalize(r.anchor.head)
            score: np.ndarray | None = None
            if head in DEICTIC_HEADS:
                kind = SELECTOR_OF.get(pred)
                if kind and peers.sum() > 1:
                    score = np.ones(len(P))
                    score[peers], how = rel.selector_scores(kind, cands.take(np.flatnonzero(peers)), ctx.viewer,
                                                            self.params.selector_tau_m)
                    belief.relations.append(RelationResult(pred, "relative" if ctx.viewer else "absolute", None, how))
                    if ctx.viewer is None:
                        belief.notes.append(f"'{pred}': {how}")
                elif not kind:
                    belief.relations.append(RelationResult(pred, None, None, f"'{pred}' needs an anchor: not used"))
            elif depth + 1 >= cfg.max_depth:
                belief.notes.append(f"'{pred} {r.anchor.text}' is nested too deep: not used")
            else:
                inner = self._resolve(r.anchor, ctx, depth + 1)
                res = RelationResult(pred, None, inner)
                belief.relations.append(res)
                if inner.absent:
                    res.note = f"no {r.anchor.head} in the map: '{pred} {r.anchor.text}' not used"
                    belief.notes.append(res.note)
                    continue
                score, res.frame, res.note = self._relation_score(pred, inner, ctx, cands)
            if score is None:
                continue
            raw *= score
            top = float(score[peers].max()) or float(score.max())
            if top < 0.05:
                belief.notes.append(f"'{pred} {r.anchor.text}' is only weakly satisfied (best {top:.3f})")
            # relative to the best instance of the class, capped at 1: a modifier picks among the
            # candidates; it cannot lift a worse label above the class ("the chair near the fridge"
            # stays a chair even when an armchair stands closer).
            rnorm = np.minimum(score / top, 1.0) if top > 0 else np.ones(len(P))
            logit += cfg.relation_weight * np.log(np.maximum(rnorm, cfg.relation_floor))
        return logit, raw

    def _ordinal(self, ref: Referent, ctx: GraphContext, P: np.ndarray, cands: rel.Boxes, peers: np.ndarray,
                 depth: int, belief: Belief) -> np.ndarray:
        def anchor_box(r: Referent) -> rel.Boxes | None:
            inner = self._resolve(r, ctx, depth + 1)
            if inner.absent or inner.kind != "object" or inner.top is None:
                return None
            return ctx.boxes.take([ctx.index[inner.top]])

        logit, note = ordinals.ordinal_logits(ref, cands, peers, ctx.viewer, anchor_box, self.config.relation_weight,
                                              self.config.relation_floor)
        belief.notes.append(note)
        return logit

    def _relation_score(self, pred: str, inner: Belief, ctx: GraphContext,
                        cands: rel.Boxes) -> tuple[np.ndarray | None, str | None, str]:
        """Expectation of the predicate's kernel over the inner belief (its top hypotheses)."""
        cfg = self.config
        hyps: list[tuple[str, float]] = []
        mass = 0.0
        for i, p in inner.candidates[:cfg.max_anchor_hypotheses]:
            hyps.append((i, p))
            mass += p
            if mass >= cfg.anchor_mass:
                break
        w = np.array([p for _, p in hyps]) / mass
        if inner.kind == "room":
            cols = []
            for rid, _ in hyps:
                room = ctx.graph.rooms[rid]
                if pred == "in":
                    cols.append(rel.room_kernel(cands, rid, room.polygon, self.params.room_sigma_m))
                else:
                    cols.append(rel.near_kernel(room.distance_xy(cands.xy), self.params.near_sigma_m))
            return np.stack(cols, axis=1) @ w, None, ""
        anchors = ctx.boxes.take([ctx.index[i] for i, _ in hyps])
        M, frame = rel.relation_matrix(pred, cands, anchors, ctx.viewer, "auto", self.params)
        if M is None:
            return None, None, f"'{pred}' is not supported as a modifier: not used"
        same = np.array(cands.ids)[:, None] == np.array(anchors.ids)[None, :]
        return np.where(same, 0.0, M) @ w, frame, ""


def attribute_score(attributes: Sequence[str], node: ObjectNode, peers: Sequence[ObjectNode] = (),
                    robot_pose: Any = None, agent: GroundingAgent | None = None) -> float:
    """Attribute factor in (0, 1] of one node for modifiers ("purple", "big", "l shaped"), judged
    against `peers` (other instances of its class, for size and selectors). Unknown words -> 1."""
    graph = SceneGraph(objects={o.id: o for o in [node, *peers]})
    agent = agent or GroundingAgent()
    ctx = GraphContext(graph, _viewer(robot_pose), agent.config)
    kinds = [lexical.classify_attribute(a) for a in attributes]
    P = np.arange(len(ctx.nodes))
    return float(agent._attributes(list(attributes), kinds, ctx, P, ctx.boxes, np.ones(len(P), bool), [])[0][0])
