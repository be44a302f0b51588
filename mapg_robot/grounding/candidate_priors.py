"""What a candidate of the Grounding Agent is worth before its words are compared: the probability that a
mapped node exists at all given how often it was seen against how often the objects around it were
(`existence`), and a mild salience prior (`salience`: distance to the robot, recency, observation count)."""

from __future__ import annotations

import math
import weakref

import numpy as np

from mapg_robot.config.grounding_agent import ExistenceConfig, SalienceConfig
from mapg_robot.grounding.belief import existence_probability
from mapg_robot.grounding.referent_context import GraphContext


def existence(e: ExistenceConfig, memos: weakref.WeakKeyDictionary, ctx: GraphContext, P: np.ndarray, peers: np.ndarray,
              notes: list[str]) -> np.ndarray:
    """P(exists | observations) per candidate (config `existence`): its view count against the
    median count of the mapped objects around it (how often its place was in view). Per node and
    graph, computed when first needed and kept in `memos` (the graph's arrays -> its memo)."""
    out = np.ones(len(P))
    if not e.enabled or len(P) < 2:
        return out
    n = [ctx.nodes[i].observations for i in P]
    if not any(n):  # no counts (ground truth, Hydra): fully observed
        return out
    memo = memos.get(ctx.arrays)
    if memo is None:
        allobs = np.array([o.observations for o in ctx.nodes])
        seen = np.flatnonzero(allobs > 0)
        memo = {"seen": seen, "obs": allobs[seen], "xy": ctx.boxes.xy[seen],
                "median": float(np.median(allobs[seen]))}
        memos[ctx.arrays] = memo
    for k, i in enumerate(P):
        if n[k] <= 0:
            continue
        hit = memo.get(int(i))
        if hit is None:
            d = np.hypot(*(memo["xy"] - ctx.boxes.xy[i]).T)
            near = memo["obs"][(d <= e.neighbourhood_m) & (memo["seen"] != i)]
            m = float(np.median(near)) if len(near) >= e.min_neighbours else memo["median"]
            p = existence_probability(int(n[k]), max(m, e.min_expected_views), e.prior_exists,
                                      e.false_track_views, e.dispersion)
            hit = memo[int(i)] = (max(p, 1e-9), m)
        out[k], m = hit
        if out[k] < e.note_below and peers[k] and peers.sum() > 1:
            notes.append(f"{ctx.nodes[i].label} {ctx.nodes[i].id} discounted for little evidence: seen in "
                         f"{int(n[k])} frame{'s' if n[k] != 1 else ''} where objects around it were seen "
                         f"~{m:.0f} times (P(exists) {out[k]:.2f})")
    return out

def salience(s: SalienceConfig, ctx: GraphContext, P: np.ndarray) -> np.ndarray:
    """A mild prior per candidate (config `salience`): nearer the robot, seen more recently, seen more often."""
    out = np.zeros(len(P))
    if ctx.viewer is not None and s.distance_weight > 0:
        d = np.linalg.norm(ctx.boxes.xy[P] - ctx.viewer.xy[None, :], axis=1)
        out -= s.distance_weight * np.minimum(d, s.distance_cap_m) / s.distance_cap_m
    if ctx.newest_ns > 0 and s.recency_weight > 0:
        age = np.array([(ctx.newest_ns - ctx.nodes[i].last_seen_ns) * 1e-9 for i in P])
        out -= s.recency_weight * np.minimum(age / s.recency_tau_s, 1.0)
    obs = np.array([ctx.nodes[i].observations for i in P], float)
    if len(obs) and obs.max() > obs.min() and s.observation_weight > 0:
        out += s.observation_weight * np.minimum(np.log1p(obs) / math.log1p(s.observation_saturation), 1.0)
    return out
