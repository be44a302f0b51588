"""Grounding Agent settings: how label, attribute, relation and salience evidence combine into B(o).

The belief over the plausible objects (label similarity >= `absent_threshold`) is a softmax of

    logit(o) = label(o) / label_temperature + attribute_weight * log attributes(o)
               + relation_weight * sum_r log max(r(o) / max_o' r(o'), relation_floor) + salience(o)
               + log P(exists | observations of o)   (`existence`; 1 without a count)

`label(o)` in [0, 1] comes from the lexical tiers (exact 1.0, lemma 0.95, synonym 0.9, ...), so a
temperature of 0.05 makes one tier step (0.05 - 0.1) worth 1 - 2 nats. The salience logit is
bounded by `distance_weight + recency_weight + observation_weight` (0.7 by default), smaller
than any label tier step between candidates that differ semantically, so it only breaks ties.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class KernelConfig(_Strict):
    """Relational-modifier kernels (mapg_robot/grounding/relations.py: KernelParams)."""

    near_sigma_m: float = Field(1.0, gt=0, le=20, description="near: Gaussian sigma of the box-to-box gap (m)")
    direction_kappa: float = Field(3.0, gt=0, le=100, description="left/right/front/behind/compass: von Mises kappa")
    direction_sigma_m: float = Field(2.5, gt=0, le=50, description="directional predicates: gap falloff sigma (m)")
    on_tol_m: float = Field(0.08, gt=0, le=1, description="on: sigma of bottom-to-top height gap (m)")
    on_xy_sigma_m: float = Field(0.10, gt=0, le=2, description="on: sigma of the center outside the support (m)")
    vertical_xy_sigma_m: float = Field(0.5, gt=0, le=5, description="above/below: horizontal offset sigma (m)")
    rank_tau_m: float = Field(0.5, gt=0, le=10, description="closest_to/farthest_from: ranking softness (m)")
    room_sigma_m: float = Field(0.3, gt=0, le=10, description="in <room>: falloff outside the polygon (m)")
    selector_tau_m: float = Field(0.3, gt=0, le=10, description="on the left/right: ranking softness (m, minimum)")


class SalienceConfig(_Strict):
    """A mild prior: nearer, recently and often seen objects first (never against semantics)."""

    distance_weight: float = Field(0.4, ge=0, le=2, description="logit lost at distance_cap_m from the robot")
    distance_cap_m: float = Field(10.0, gt=0, le=1000)
    recency_weight: float = Field(0.2, ge=0, le=2, description="logit lost by an object unseen for recency_tau_s")
    recency_tau_s: float = Field(300.0, gt=0)
    observation_weight: float = Field(0.1, ge=0, le=2, description="logit gained by an often observed object")
    observation_saturation: int = Field(10, ge=1, description="observations at which the gain saturates")


class ExistenceConfig(_Strict):
    """P(exists | n observations): a mapped node seen in a few frames where the map's objects around it
    were seen many times is likely a spurious track (grounding/belief.py: existence_probability).

    A real object in view is detected n ~ NegBinomial(mean E, shape `dispersion`) times, E the median
    observation count of the mapped objects within `neighbourhood_m` (how often the place was in
    view; the map's median with fewer than `min_neighbours`); a spurious track persists n ~
    Geometric(mean `false_track_views`). Both given n >= 1; the posterior, with the prior
    `prior_exists`, multiplies the candidate's prior. Nodes without a count (ground truth, Hydra)
    are fully observed: 1."""

    enabled: bool = Field(True, description="Weigh candidates by P(exists | observations)")
    prior_exists: float = Field(0.8, gt=0, lt=1, description="Prior probability that a mapped node is a real object")
    false_track_views: float = Field(1.5, gt=1, le=100, description="Mean number of frames a spurious track "
                                     "(a false or misassociated detection) is seen in")
    dispersion: float = Field(2.0, gt=0, le=100, description="Negative-binomial shape of a real object's view "
                              "count (small: visibility varies a lot from object to object)")
    neighbourhood_m: float = Field(3.0, gt=0, le=50, description="Mapped objects within this distance (m) give "
                                   "the views expected of the node")
    min_neighbours: int = Field(2, ge=1, le=100, description="Fewer neighbours with a count: the map's median is used")
    min_expected_views: float = Field(3.0, ge=1, le=1000, description="Expected views never below this")
    note_below: float = Field(0.5, ge=0, le=1, description="A candidate below this P(exists) is named in the notes")


class WordNetConfig(_Strict):
    enabled: bool = True
    roots: list[str] = Field(default_factory=list, description="WordNet database directories to try first; "
                             "empty = MAPG_WORDNET_DIR, /usr/share/wordnet, ...")
    cache: bool = Field(True, description="Keep the WordNet relations used in an on-disk cache (MAPG_CACHE_DIR, else "
                        "$XDG_CACHE_HOME/mapg-robot); rebuilt whenever the WordNet files or the code change")


class ClipConfig(_Strict):
    """Optional CLIP-style image-text similarity (mapg_robot/grounding/embedders.py); off by default."""

    embedder: str | None = Field(None, description="a registered embedder name or 'package.module:factory'; "
                                 "null = off (this repo ships no weights)")
    options: dict[str, Any] = Field(default_factory=dict, description="keyword arguments of the factory")
    weight: float = Field(0.2, ge=0, le=10, description="weight of logit_scale * cosine in the candidate logit")
    logit_scale: float = Field(100.0, gt=0, le=1000, description="CLIP's cosine-to-logit scale")


class GroundingAgentConfig(_Strict):
    label_temperature: float = Field(0.05, gt=0.001, le=1.0, description="label score per nat of logit")
    attribute_weight: float = Field(1.5, ge=0, le=10, description="weight of log attribute score")
    relation_weight: float = Field(2.0, ge=0, le=10, description="weight of log relation score")
    relation_floor: float = Field(1e-3, gt=0, lt=1, description="relative relation score floor")
    size_weight: float = Field(1.0, ge=0, le=10, description="weight of the log size prior among candidates whose "
                               "label only matches coarsely ('storage' for 'the wardrobe'; grounding/size_prior.py)")
    absent_threshold: float = Field(0.40, ge=0, le=1, description="best label score below which the referent is absent")
    min_probability: float = Field(1e-4, ge=0, lt=1, description="candidates below this are left out of the belief")
    max_candidates: int = Field(50, ge=1, le=10000)
    max_anchor_hypotheses: int = Field(8, ge=1, le=100, description="inner-referent hypotheses a relation mixes over")
    anchor_mass: float = Field(0.995, gt=0, le=1, description="... or fewer, once they hold this much belief mass")
    max_depth: int = Field(4, ge=1, le=16, description="nesting depth of relational modifiers")
    room_match_min: float = Field(0.9, ge=0, le=1, description="label score at which a head names a room")
    label_vote_nats: float = Field(0.8, ge=0, le=10, description="evidence per view that votes for a label (nats): "
                                   "a mapped node's label shares s over n views give log P(l) = log s + this*n*s")
    label_vote_cap: int = Field(10, ge=0, le=1000, description="views counted at most (they are correlated); 0 = "
                                "the shares are the class probabilities")
    kernels: KernelConfig = KernelConfig()
    salience: SalienceConfig = SalienceConfig()
    existence: ExistenceConfig = ExistenceConfig()
    wordnet: WordNetConfig = WordNetConfig()
    clip: ClipConfig = ClipConfig()
