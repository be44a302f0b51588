"""A fine-label posterior for nodes with a broad label: which "storage" box is the dresser.

A coarse label space (Hydra on a ZED camera: "seating", "storage", "appliance", "table") names a
class that covers many finer ones; the command names one of them ("the dresser"). The node's
box still says which fine class it probably is. For a node labelled L whose class has members
F(L) (the coarse table `data/coarse_labels.json`, plus the sized classes whose head word is L:
"lamp" -> "table lamp", "floor lamp"), with a typical size for each member
(`size_prior`, data/typical_sizes.json):

    P(f | node) ∝ P(f | L) · p(box size | f) · context(f)   (P(f | L) uniform over the sized members)

(context: the usual companions of f standing next to the box, `context_prior`)

and the referent's head h names the node with the likelihood

    m(node) = sum_f P(f | node) · exp((sim(h, f) - 1) / NAME_TAU)

(sim: `lexical.label_match`, 1 for the same class, 0.9 for a synonym, 0.7 for an is-a step,
0.35 for a WordNet cousin: a dresser is rarely called a desk). Candidates whose own label
names the head (exact / lemma / synonym tiers) are not re-scored. This replaces the tier
score between candidates of broad labels: "dresser" is a WordNet is-a match of "table" (0.70)
and a coarse match of "storage" (0.60), but a dresser-sized storage box names it far better
than any table.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from mapg_robot.grounding import context_prior, lexical, size_prior

#: (every node's labels, (N, 3) centers, (N, 3) sizes along each object's axes, the candidates' indices
#: among them[, every node's room label or None[, (N, 2) footprint extents along the map's axes (the
#: neighbour gaps; without them the sizes, as for boxes square to the map with yaw 0)]])
Context = tuple

#: label similarity per nat of the naming likelihood (0.9 -> 0.51, 0.7 -> 0.14, 0.35 -> 0.013)
NAME_TAU = 0.15
#: spread of real sizes around a class's typical size (log): +-28 % per side is one sigma
SIGMA_LOG = 0.25
#: share of objects that stand square to their box's axes (against a wall, in a row); the rest at any yaw
SQUARE_P = 0.5
_TURNS = np.radians(np.linspace(0.0, 45.0, 10))
#: tiers whose node label already names the head: no fine posterior
NAMED_TIERS = frozenset({"exact", "lemma", "synonym"})
#: the largest naming likelihood the unique-referent odds use (odds 99)
M_CAP = 0.99
#: m(node) values a memo keeps (fine_logits' `memo`) before it starts again
MEMO_MAX = 50000
_MISSING = object()


@lru_cache(maxsize=1024)
def members(label: str) -> tuple[tuple[str, ...], np.ndarray | None]:
    """(member classes with a typical size, their (M, 3) typical sizes) of a broad label; () when < 2."""
    lab = lexical.normalize(label)
    coarse = lexical._tables()["coarse"]
    out: list[str] = list(coarse.get(lab) or coarse.get(lexical.singular(lab)) or ())
    out += [k for k in size_prior._table() if k != lab and k.split()[-1] == lab]
    if size_prior.typical_size(lab) is not None and lab in size_prior._table():
        out.append(lab)
    seen, names, sizes = set(), [], []
    for m in out:
        t = size_prior._table().get(m)
        if t is None or m in seen:
            continue
        seen.add(m)
        names.append(m)
        sizes.append(t)
    if len(names) < 2:
        return (), None
    return tuple(names), np.asarray(sizes, float)


def posterior(label: str, size: np.ndarray, neighbours: Sequence[tuple[str, np.ndarray]] = (),
              room: str | None = None) -> dict[str, float]:
    """P(f | node) over the members of the node's label, from its box size (x, y, z) and, when given, the
    (label, size) of the boxes next to it and the label of its room (`context_prior`); {} without members."""
    names, typ = members(label)
    if not names:
        return {}
    ll = size_loglik(size, typ, turned=is_group(label))
    p = np.exp(ll - ll.max()) / alias_counts(label)  # P(f | L) uniform over classes, not over their names
    if neighbours:
        p = p * context_prior.companion_factors(
            names, [context_prior.label_probability(nl, _plain(nl, tuple(float(v) for v in ns)))
                    for nl, ns in neighbours])
    if room:
        p = p * context_prior.room_factors(names, room)
    p /= p.sum()
    return {n: float(v) for n, v in zip(names, p)}


def size_loglik(size: np.ndarray, typ: np.ndarray, turned: bool = True) -> np.ndarray:
    """(M,) log p(box size | class) for classes of typical (height, long, short) `typ` (M, 3). `turned`: the
    box is axis-aligned and the object's yaw unknown (a group label's box, as Hydra exports them): with
    P = SQUARE_P the object stands square to the box's axes, else at a yaw uniform in [0, 45] deg, the
    footprint then the axis-aligned box of the turned one (an armchair turned 40 deg: 1.4 times its width
    on both sides); else the box is the object's own (0 deg only)."""
    s = np.maximum(np.asarray(size, float), 0.02)
    obs = np.array([s[2], max(s[0], s[1]), min(s[0], s[1])])
    c, w = np.cos(_TURNS)[None, :], np.sin(_TURNS)[None, :]
    a, b = typ[:, 1:2] * c + typ[:, 2:3] * w, typ[:, 1:2] * w + typ[:, 2:3] * c  # (M, K) footprint sides
    zh = np.log(obs[0] / typ[:, 0:1]) / SIGMA_LOG
    zl = np.log(obs[1] / np.maximum(a, b)) / SIGMA_LOG
    zs = np.log(obs[2] / np.minimum(a, b)) / SIGMA_LOG
    ll = -0.5 * (zh * zh + zl * zl + zs * zs)  # (M, K); column 0: square
    if not turned:
        return ll[:, 0]
    top = ll.max(axis=1, keepdims=True)
    mix = SQUARE_P * np.exp(ll[:, 0:1] - top) + (1.0 - SQUARE_P) * np.exp(ll - top).mean(axis=1, keepdims=True)
    return (top + np.log(mix))[:, 0]


@lru_cache(maxsize=8192)
def _plain(label: str, size: tuple[float, ...]) -> dict[str, float]:
    return posterior(label, np.asarray(size))


@lru_cache(maxsize=8192)
def _name_lik(head: str, fine: str) -> float:
    if same_class(head, fine):  # another name of the class ("loveseat" for a "2 seater sofa"): it names it
        return 1.0
    return float(np.exp((lexical.label_match(head, fine).score - 1.0) / NAME_TAU))


@lru_cache(maxsize=8192)
def same_class(a: str, b: str) -> bool:
    """Two names of one class: synonyms by the lexicon with one typical size (loveseat / 2 seater sofa, fridge /
    refrigerator), or a synonym without a size of its own ("swivel chair" for an office chair). A synonym
    of another size is a finer or broader class ("lamp" for a floor lamp: 0.55 m against 1.6 m)."""
    if a == b:
        return True
    if lexical.label_match(a, b).tier != "synonym":
        return False
    ta, tb = size_prior._table().get(lexical.normalize(a)), size_prior._table().get(lexical.normalize(b))
    return ta is None or tb is None or bool(np.allclose(ta, tb))


@lru_cache(maxsize=1024)
def alias_counts(label: str) -> np.ndarray:
    """(M,) how many of the label's member names name each member's class (itself included, `same_class`)."""
    names, _ = members(label)
    return np.array([sum(same_class(a, b) for b in names) for a in names], float)


def naming_likelihood(head: str, label: str, size: np.ndarray,
                      neighbours: Sequence[tuple[str, np.ndarray]] = (), room: str | None = None) -> float | None:
    """m(node) for the referent head (see the module docstring), or None when the label has no members."""
    post = posterior(label, size, neighbours, room)
    if not post:
        return None
    return float(sum(p * _name_lik(head, f) for f, p in post.items()))


def fine_logits(head: str, labels: list[str], tiers: list[str], scores: np.ndarray, sizes: np.ndarray,
                temperature: float, context: Context | None = None, memo: dict | None = None
                ) -> tuple[np.ndarray, np.ndarray, str | None]:
    """(replacement label logits, mask of the re-scored candidates, a note) for candidates of broad labels.

    Re-scored candidates get max_tier_score / temperature + log m(node) (their tier scores out); the
    others keep scores / temperature. `context` (or a function that makes it, called only when needed):
    every node's (labels, centers, sizes), the candidates' indices among them and every node's room label,
    for the neighbours' and the room's evidence (`context_prior`). `memo`: m(node) by (head, the node's
    index in the context, its room label), kept by the caller while the context's nodes are unchanged
    (referent_context.GraphArrays), so a later command naming the same head reads it instead."""
    logits = np.asarray(scores, float) / temperature
    mask = np.zeros(len(labels), bool)
    m = np.ones(len(labels))
    h = lexical.normalize(head)
    if not h or lexical.is_generic(h):
        return logits, mask, None
    sub = False  # a class label re-scored because the head names one of its sized subclasses
    for i, (lab, tier) in enumerate(zip(labels, tiers)):
        names = members(lab)[0]
        if not names or (tier in NAMED_TIERS and not names_subclass(h, lab)):
            continue
        sub |= tier in NAMED_TIERS
        if callable(context):  # built once, and only when a candidate needs it
            context = context()
        room = context[4][int(context[3][i])] if context is not None and len(context) > 4 else None
        key = None if memo is None or context is None else (h, int(context[3][i]), room)
        v = memo.get(key, _MISSING) if key is not None else _MISSING
        if v is _MISSING:
            v = naming_likelihood(h, lab, sizes[i], _neighbours(context, i) if context is not None else (), room)
            if key is not None:
                if len(memo) >= MEMO_MAX:
                    memo.clear()
                memo[key] = v
        if v is not None:
            mask[i], m[i] = True, max(v, 1e-6)
    if mask.sum() == 0:
        return logits, mask, None
    base = float(np.max(np.asarray(scores, float)[mask])) / temperature
    # a coarse label space (Hydra), or a subclass named among boxes of its class: "the floor lamp" is one lamp
    group = sub or any(is_group(labels[i]) for i in np.flatnonzero(mask))
    logits[mask] = base + (unique_referent_logit(m[mask]) if group else np.log(m[mask]))
    note = (f"broad labels: {int(mask.sum())} candidates scored by how well their box size fits a {head} "
            "(fine-label posterior)")
    return logits, mask, note


@lru_cache(maxsize=4096)
def names_subclass(head: str, label: str) -> bool:
    """Whether the head names a sized subclass of a node's class label, finer than the label itself ("floor
    lamp" on a "lamp" box: a synonym tier by the lexicon, but a floor lamp's box is 1.6 m tall, a table lamp's
    0.5 m), so the box's size tells which lamp the head names."""
    h, lab = lexical.normalize(head), lexical.normalize(label)
    return bool(h) and h != lab and lexical.singular(h) != lab and h in members(lab)[0]


@lru_cache(maxsize=1024)
def is_group(label: str) -> bool:
    """Whether a label names a group of classes and no class of its own ("seating", "storage", "appliance":
    a coarse label space such as Hydra's), not a class with subclasses ("sofa", "lamp", "table")."""
    lab = lexical.normalize(label)
    return lab in lexical._tables()["coarse"] and lab not in size_prior._table()


def unique_referent_logit(m: np.ndarray) -> np.ndarray:
    """log m / (1 - m), in a coarse label space: "the dresser" names one object, so node i is it when i is a dresser and the others
    are not, P ∝ m_i prod_(j != i) (1 - m_j) ∝ m_i / (1 - m_i) (m capped at M_CAP). Five chair boxes that
    are each a little like a stool then do not outweigh the one stool-sized box together."""
    v = np.minimum(np.asarray(m, float), M_CAP)
    return np.log(v) - np.log1p(-v)


def _neighbours(context: Context, i: int) -> list[tuple[str, np.ndarray]]:
    labels, centers, sizes, index = context[:4]
    k = int(index[i])
    ext = context[5] if len(context) > 5 else sizes[:, :2]
    gaps = context_prior.footprint_gaps(centers[k], ext[k], centers, ext)
    return [(labels[j], sizes[j]) for j in np.flatnonzero(gaps <= context_prior.NEAR_M) if j != k]


def member_score(head: str, nodes: Sequence, scores: np.ndarray) -> float:
    """1.0 when a node with a broad label is probably (P >= 0.5) exactly the class the head names ("toilet" on
    a toilet-sized "sanitary" box), else 0: such a node names the head as well as an exact label would, so a
    room called by the same word ("the toilet", a bathroom) does not win over it."""
    h = lexical.normalize(head)
    if not h:
        return 0.0
    for i in np.flatnonzero(np.asarray(scores) > 0):
        o = nodes[int(i)]
        names, _ = members(o.label)
        if h in names and _plain(o.label, tuple(float(v) for v in o.size)).get(h, 0.0) >= 0.5:
            return 1.0
    return 0.0


def compound_head(head: str, words: Sequence[str], labels: Sequence[str]) -> str:
    """The attribute words + head when together they name a member class of a candidate's broad label
    ("l shaped" + "sofa" on a "seating" box: "l shaped sofa"), else the head."""
    if not words:
        return head
    phrase = lexical.normalize(" ".join([*words, head]))
    return phrase if any(phrase in members(lab)[0] for lab in set(labels)) else head
