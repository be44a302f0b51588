"""What a node's label distribution says about its class, and how well a referent names it.

A mapped object (`mapg map`) carries `labels`: the score-weighted share of the detector's votes
per label over its `observations` views ("chair 0.63, armchair 0.36" after 17 views). The shares
are not the class posterior: every view that votes "chair" is evidence, so 17 views at 63 % / 36 %
say "chair" with near certainty. We read them as

    log P(l | node) = log s_l + vote_nats * min(n, vote_cap) * s_l  (+ const)

(the share as the prior, `vote_nats` per view that votes for the label; views are correlated,
so at most `vote_cap` count). A node with one label (simulator ground truth, Hydra) keeps it
with P = 1; a node without an observation count keeps its shares. A referent then names the
node with the expected similarity  sum_l P(l | node) * label_similarity(referent, l), so a
chair that a few views called an armchair is a poor "armchair" (~0.7, the is-a tier), not a
second armchair (0.9 with the shares' max).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache

from mapg_robot.grounding import lexical, wordnet


def label_posterior(labels: Mapping[str, float], observations: int = 0, vote_nats: float = 0.8,
                    vote_cap: int = 10) -> dict[str, float]:
    """P(label | node) from label shares over `observations` views (see the module docstring)."""
    items = [(k, float(v)) for k, v in labels.items() if v > 0]
    if len(items) <= 1:
        return {k: 1.0 for k, _ in items}
    n = min(max(int(observations), 0), int(vote_cap))
    logs = [math.log(v) + vote_nats * n * v for _, v in items]
    m = max(logs)
    z = sum(math.exp(v - m) for v in logs)
    return {k: math.exp(v - m) / z for (k, _), v in zip(items, logs)}


@lru_cache(maxsize=65536)
def _expected(phrase: str, post: tuple[tuple[str, float], ...], top: str, synonyms: tuple[str, ...]
              ) -> tuple[float, str]:
    best_term, tier, total = -1.0, "none", 0.0
    for lab, p in post:
        m = lexical.label_match(phrase, lab, synonyms if lab == top else ())
        total += p * m.score
        if p * m.score > best_term:
            best_term, tier = p * m.score, m.tier
    return total, tier


def expected_label_score(phrase: str, posterior: Mapping[str, float], top: str,
                         synonyms: Sequence[str] = ()) -> tuple[float, str]:
    """(sum_l P(l) * similarity(phrase, l), tier of the largest term); the node's synonyms count
    for its top label only (they are that label's other names)."""
    post = tuple(sorted((k, round(float(v), 6)) for k, v in posterior.items()))
    return _expected(phrase, post, top, tuple(synonyms))


def likely_labels(posterior: Mapping[str, float], min_p: float = 0.25) -> list[str]:
    """Labels the node probably is (P >= min_p; at least the most probable one)."""
    ranked = sorted(posterior.items(), key=lambda kv: (-kv[1], kv[0]))
    return [k for k, p in ranked if p >= min_p] or [k for k, _ in ranked[:1]]


def clear_cache() -> None:
    _expected.cache_clear()


wordnet.on_reset(clear_cache)  # similarities depend on WordNet
