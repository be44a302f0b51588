"""Per-graph arrays of one scene graph, shared by a command's (nested) referents and kept
between commands while the graph's objects are unchanged.

Boxes of every object, each node's label posterior (`label_belief`: vote shares read as
evidence), the best label score of every node for a phrase (cached per phrase) and a node's
words (its likely labels, synonyms and attribute values) for free attributes ("l shaped").

Building them costs ≈ 4 ms at 500 objects, so `ContextCache` keeps the last few, keyed by
the graph's content as the arrays read it: per node, in graph order, its identity and every
field they derive from (labels, observations, synonyms, attributes, box, front, room, stamps).
A node replaced, added, removed, reordered or edited in place (a label vote, a moved box)
changes the key, so the arrays are rebuilt; nothing relies on callers bumping a version.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np

from mapg_robot.config.grounding_agent import GroundingAgentConfig
from mapg_robot.grounding import label_belief as LB
from mapg_robot.grounding import relations as rel
from mapg_robot.grounding import wordnet
from mapg_robot.scenegraph.model import ObjectNode, SceneGraph

#: Phrases whose label scores one graph's arrays keep (a long-running node sees many commands).
MAX_PHRASES = 1024


def node_key(o: ObjectNode) -> tuple:
    """Everything of a node that the per-graph arrays are built from (and its identity)."""
    return (id(o), o.id, tuple(o.labels.items()), o.observations, tuple(o.synonyms), tuple(o.attributes.items()),
            o.center.tobytes(), o.size.tobytes(), o.yaw, o.has_front, o.front_confidence, o.room, o.last_seen_ns)


def graph_key(graph: SceneGraph) -> tuple:
    """Every node's `node_key`, in graph order (inline: made for every command, a call per node costs)."""
    return tuple([(id(o), o.id, tuple(o.labels.items()), o.observations, tuple(o.synonyms),
                   tuple(o.attributes.items()), o.center.tobytes(), o.size.tobytes(), o.yaw, o.has_front,
                   o.front_confidence, o.room, o.last_seen_ns) for o in graph.objects.values()])


class GraphArrays:
    """The viewer-independent arrays of one graph's objects (see the module docstring)."""

    def __init__(self, graph: SceneGraph, cfg: GroundingAgentConfig) -> None:
        self.nodes: list[ObjectNode] = list(graph.objects.values())
        self.boxes = rel.Boxes.from_nodes(self.nodes)
        self.extents = self.boxes.extent_xy  # footprints in the map, for the fine posterior's neighbour gaps
        for a in (self.boxes.center, self.boxes.size, self.boxes.yaw, self.boxes.has_front, self.extents):
            a.setflags(write=False)  # shared between commands
        self.index = {o.id: k for k, o in enumerate(self.nodes)}
        self.keys: dict[tuple, list[int]] = {}
        self.posteriors: list[dict[str, float]] = []
        for i, o in enumerate(self.nodes):
            post = LB.label_posterior(o.labels, o.observations, cfg.label_vote_nats, cfg.label_vote_cap)
            self.posteriors.append(post)
            key = (tuple(sorted((k, round(v, 6)) for k, v in post.items())), o.label, tuple(o.synonyms))
            self.keys.setdefault(key, []).append(i)
        self.labels: list[str] = [o.label for o in self.nodes]  # the node key holds what the label is made of
        self.label_cache: dict[str, tuple[np.ndarray, list[str]]] = {}
        self.fine_memo: dict[tuple, float | None] = {}  # fine_posterior.fine_logits' m(node), by head
        self.texts: dict[int, tuple[str, ...]] = {}
        stamps = [o.last_seen_ns for o in self.nodes]
        self.newest_ns = max(stamps) if stamps else 0

    def node_texts(self, i: int, colors: bool = True) -> tuple[str, ...]:
        key = i if colors else -1 - i
        if key not in self.texts:
            o = self.nodes[i]
            vals = [v for k, v in o.attributes.items()  # "color_confidence": "0.8", "color_votes": "white:0.6,..."
                    if not k.endswith(("_confidence", "_votes")) and (colors or k not in ("color", "colour"))]
            self.texts[key] = (*LB.likely_labels(self.posteriors[i]), *o.synonyms, *vals)
        return self.texts[key]

    def label_scores(self, phrase: str) -> tuple[np.ndarray, list[str]]:
        hit = self.label_cache.get(phrase)
        if hit is not None:
            return hit[0], list(hit[1])
        scores, tiers = np.zeros(len(self.nodes)), [""] * len(self.nodes)
        for (post, top, syns), idx in self.keys.items():
            best, tier = LB.expected_label_score(phrase, dict(post), top, syns)
            scores[idx] = best
            for i in idx:
                tiers[i] = tier
        scores.setflags(write=False)  # shared between commands: callers derive, never edit
        if len(self.label_cache) >= MAX_PHRASES:
            self.label_cache.clear()
        self.label_cache[phrase] = (scores, tiers)
        return scores, list(tiers)


class ContextCache:
    """The last `size` graphs' arrays, by `graph_key`; dropped when WordNet is reset (scores use it)."""

    def __init__(self, cfg: GroundingAgentConfig, size: int = 4) -> None:
        self.cfg, self.size = cfg, size
        self._entries: list[tuple[tuple, GraphArrays]] = []  # (graph_key, arrays), the newest last
        self.hits = self.misses = 0
        self._lock = threading.Lock()  # a node may ground from more than one thread
        _CACHES.add(self)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()

    def arrays(self, graph: SceneGraph) -> GraphArrays:
        key = graph_key(graph)
        with self._lock:  # compared, newest first, never hashed: hashing the key cost as much as making it
            for i in range(len(self._entries) - 1, -1, -1):
                if self._entries[i][0] == key:
                    hit = self._entries.pop(i)
                    self._entries.append(hit)
                    self.hits += 1
                    return hit[1]
            self.misses += 1
        arr = GraphArrays(graph, self.cfg)
        with self._lock:
            self._entries.append((key, arr))
            del self._entries[:max(0, len(self._entries) - self.size)]
        return arr


class GraphContext:
    """One resolve's view of a graph: its (possibly cached) arrays and the viewer."""

    def __init__(self, graph: SceneGraph, viewer: rel.Viewer | None, cfg: GroundingAgentConfig,
                 cache: ContextCache | None = None) -> None:
        self.graph, self.viewer = graph, viewer
        arr = cache.arrays(graph) if cache is not None else GraphArrays(graph, cfg)
        self.arrays = arr
        self.nodes, self.boxes, self.index = arr.nodes, arr.boxes, arr.index
        self.posteriors, self.newest_ns = arr.posteriors, arr.newest_ns

    def node_texts(self, i: int, colors: bool = True) -> tuple[str, ...]:
        """The node's words: labels, synonyms, attribute values (without colour values if asked)."""
        return self.arrays.node_texts(i, colors)

    def fine_context(self, P) -> tuple:
        """(every node's label, centers, sizes, P, every node's room label or None, footprint extents in the
        map): the fine-label posterior's context (grounding/fine_posterior.py); room labels made once per
        resolve. The sizes are along each object's axes (its class's size evidence), the extents along the
        map's (the neighbour gaps: a box given a front along y does not read turned by 90 degrees)."""
        if getattr(self, "_room_labels", None) is None:
            rooms = {k: r.label for k, r in self.graph.rooms.items()}
            self._room_labels = [rooms.get(o.room) if o.room else None for o in self.nodes]
        return self.arrays.labels, self.boxes.center, self.boxes.size, P, self._room_labels, self.arrays.extents

    def label_scores(self, phrase: str) -> tuple[np.ndarray, list[str]]:
        """(N,) best label score of every node for a phrase (read-only), and each node's tier."""
        return self.arrays.label_scores(phrase)


_CACHES: "weakref.WeakSet[ContextCache]" = weakref.WeakSet()


def _clear_all() -> None:
    for c in list(_CACHES):
        c.clear()


wordnet.on_reset(_clear_all)
