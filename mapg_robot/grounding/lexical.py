"""Label and attribute similarity of the Grounding Agent: how well a referent's words fit a node.

`label_similarity(head, label, synonyms)` in [0, 1], by tiers (the first that applies wins):

    exact 1.00 > lemma/plural/spacing 0.95 > synonym 0.90 > compound head 0.80 / 0.72
    > is-a (our table or WordNet hypernyms, <= 3 steps) 0.75 .. 0.60 > coarse label space 0.62 / 0.60
    > fuzzy string (typos) 0.58 .. 0.45 > generic ("object") 0.50 > WordNet cousin 0.35 > unrelated 0

Where two numbers are given, the first is for a node more specific than the referent
("chair" -> node "armchair", "seating" -> node "sofa"), the second for a node more general
("bar stool" -> node "stool", "sofa" -> node "seating"). A match through one of the node's
own synonyms is scaled by 0.85 (they are often hypernyms: a bar stool lists "stool"), and held to
the kind tier (0.75) when the label itself is a known cousin ("oven" listed on a microwave).
`ABSENT_BELOW` (0.40) separates real matches from near-misses.
WordNet is optional: without it the tables in `data/` still give every tier but the
WordNet-only relations. Results are cached per (head, label, synonyms).

Attributes (`classify_attribute`, `color_similarity`, `text_matches`) are in `lexical_attributes.py` and
word normalisation (`normalize`) in `lexical_text.py`; both are re-exported here.
"""

from __future__ import annotations

import difflib
import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from mapg_robot.grounding import wordnet
from mapg_robot.grounding.lexical_attributes import (  # noqa: F401  (re-exported: lexical.color_similarity, ...)
    COLOR_LAB_MAX, COLOR_MISMATCH, COLOR_NEIGHBOUR, COLOR_SHADE, SELECTOR_WORDS, SIZE_WORDS, _colors, _lab,
    classify_attribute, color_base, color_similarity, text_matches)
from mapg_robot.grounding.lexical_text import normalize

DATA_DIR = Path(__file__).resolve().parent / "data"

EXACT, LEMMA, SYNONYM = 1.0, 0.95, 0.90
COMPOUND_SPECIFIC, COMPOUND_GENERAL = 0.80, 0.72
KIND_SPECIFIC, KIND_GENERAL, KIND_STEP = 0.75, 0.70, 0.05
COARSE_SPECIFIC, COARSE_GENERAL = 0.62, 0.60
FUZZY_MAX, FUZZY_MIN, FUZZY_RATIO = 0.58, 0.45, 0.75
GENERIC, GENERIC_NODE, COUSIN = 0.50, 0.30, 0.35
VIA_NODE_SYNONYM = 0.85
ABSENT_BELOW = 0.40
#: WordNet hypernym hits this close to the root are too general to mean anything ("artifact").
MIN_ANCESTOR_DEPTH = 6



@dataclass(frozen=True)
class LabelMatch:
    score: float
    tier: str  # exact | lemma | synonym | compound | kind | wordnet | coarse | fuzzy | generic | cousin | none
    via: str = ""  # the label / synonym / table entry that matched


# ---------------------------------------------------------------- tables

@lru_cache(maxsize=None)
def _tables() -> dict:
    syn = json.loads((DATA_DIR / "synonyms.json").read_text())
    coarse = json.loads((DATA_DIR / "coarse_labels.json").read_text())
    group_of: dict[str, int] = {}
    groups = [tuple(normalize(w) for w in g) for g in syn["groups"]]
    for i, g in enumerate(groups):
        for w in g:
            group_of.setdefault(w, i)
    rooms: dict[str, str] = {}
    for name, alts in syn["rooms"].items():
        for w in [name, *alts]:
            rooms.setdefault(normalize(w), normalize(name))
    return {"groups": groups, "group_of": group_of, "rooms": rooms,
            "kinds": {normalize(k): normalize(v) for k, v in syn["kinds"].items()},
            "plurals": {k: v for k, v in syn["irregular_plurals"].items()},
            "coarse": {normalize(k): frozenset(normalize(m) for m in v) for k, v in coarse["classes"].items()},
            "generic": frozenset(normalize(w) for w in coarse["generic"])}


# ---------------------------------------------------------------- words

@lru_cache(maxsize=65536)
def singular(phrase: str) -> str:
    """The phrase with its last word singular: "trash cans" -> "trash can", "shelves" -> "shelf"."""
    words = normalize(phrase).split()
    if not words:
        return ""
    w = words[-1]
    plurals = _tables()["plurals"]
    if w in plurals:
        base = plurals[w]
    elif len(w) <= 3 or w.endswith(("ss", "us", "is")) or not w.endswith("s"):
        base = w
    else:
        base = wordnet.morphy(w) or _rule_singular(w)
    return " ".join(words[:-1] + [base])


def _rule_singular(w: str) -> str:
    if w.endswith("ies") and len(w) > 4:
        return w[:-3] + "y"
    if w.endswith(("ches", "shes", "sses", "xes", "zes")):
        return w[:-2]
    return w[:-1]


def canonical(phrase: str) -> str:
    """The first name of the synonym group of the (singular) phrase, else the phrase itself."""
    t = _tables()
    p = singular(phrase)
    i = t["group_of"].get(p, t["group_of"].get(normalize(phrase)))
    return t["groups"][i][0] if i is not None else p


def room_label(phrase: str) -> str | None:
    """The room label a phrase names ("lounge" -> "living room"), or None."""
    rooms = _tables()["rooms"]
    return rooms.get(normalize(phrase)) or rooms.get(singular(phrase))


def is_generic(phrase: str) -> bool:
    return singular(phrase) in _tables()["generic"]


def is_known_word(phrase: str) -> bool:
    t = _tables()
    p = singular(phrase)
    return (p in t["group_of"] or p in t["kinds"] or p in t["coarse"] or p in t["rooms"]
            or bool(wordnet.noun_senses(p, 8)))


# ---------------------------------------------------------------- label tiers

def _kind_steps(specific: str, general: str, max_steps: int = 3) -> int | None:
    """Is-a steps from `specific` up to `general` through the kinds table (canonical names)."""
    kinds = _tables()["kinds"]
    cur, target = canonical(specific), canonical(general)
    for step in range(1, max_steps + 1):
        nxt = kinds.get(cur) or kinds.get(cur.split()[-1] if " " in cur else "")
        if nxt is None:
            return None
        cur = canonical(nxt)
        if cur == target:
            return step
    return None


def _wn_relation(h: str, lab: str) -> tuple[float, str] | None:
    """WordNet: synonym (shared first senses), is-a within 3 steps, or a close cousin."""
    sh, sl = wordnet.noun_senses(h, 2), wordnet.noun_senses(lab, 2)
    if not sh or not sl:
        return None
    if sh[0] in sl or sl[0] in sh:
        return SYNONYM, "synonym"
    ah, al = wordnet.ancestors(h, 3), wordnet.ancestors(lab, 3)
    best: tuple[float, str] | None = None
    for s in sh:  # node more specific: the referent's sense is a hypernym of the node's
        d = al.get(s)
        if d and wordnet.synset_depth(s) >= MIN_ANCESTOR_DEPTH:
            best = max(best or (0, ""), (KIND_SPECIFIC - KIND_STEP * (d - 1), "wordnet"))
    for s in sl:  # node more general
        d = ah.get(s)
        if d and wordnet.synset_depth(s) >= MIN_ANCESTOR_DEPTH:
            best = max(best or (0, ""), (KIND_GENERAL - KIND_STEP * (d - 1), "wordnet"))
    if best:
        return best
    common = [(ah[s] + al[s], s) for s in ah.keys() & al.keys()
              if ah[s] >= 1 and al[s] >= 1 and wordnet.synset_depth(s) >= MIN_ANCESTOR_DEPTH + 1]
    if common and min(common)[0] <= 3:
        return COUSIN, "cousin"
    return None


def _coarse(h: str, lab: str) -> float:
    coarse = _tables()["coarse"]

    def member(word: str, cls: str) -> bool:
        members = coarse.get(cls) or coarse.get(singular(cls))
        if not members:
            return False
        forms = {singular(word), canonical(word), canonical(word.split()[-1])}
        return bool(forms & members) or any(_kind_steps(word, m, 2) for m in members)

    if member(h, lab):
        return COARSE_GENERAL
    if member(lab, h):
        return COARSE_SPECIFIC
    return 0.0


def _skeleton(w: str) -> str:
    """Spelling-insensitive key: y -> i, ph -> f, ck -> k, doubled letters once ("bycicle" ~ "bicycle")."""
    w = w.replace("ph", "f").replace("ck", "k").replace("y", "i")
    return re.sub(r"(.)\1+", r"\1", w)


def _osa_similarity(a: str, b: str) -> float:
    """1 - optimal-string-alignment distance (edits incl. adjacent transpositions) / longer length."""
    n, m = len(a), len(b)
    d = [[max(i, j) if i == 0 or j == 0 else 0 for j in range(m + 1)] for i in range(n + 1)]
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + (a[i - 1] != b[j - 1]))
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i][j] = min(d[i][j], d[i - 2][j - 2] + 1)
    return 1.0 - d[n][m] / max(n, m, 1)


def _fuzzy(h: str, candidates: tuple[str, ...]) -> tuple[float, str]:
    """Typo tolerance: the best of difflib's ratio and the OSA similarity, raw and on skeletons."""
    if len(h.replace(" ", "")) < 4:
        return 0.0, ""
    best, via = 0.0, ""
    for c in candidates:
        if abs(len(c) - len(h)) > max(2, len(h) // 3):
            continue
        r = max(difflib.SequenceMatcher(None, h, c).ratio(), _osa_similarity(h, c),
                _osa_similarity(_skeleton(h), _skeleton(c)) - 0.05)
        if r > best:
            best, via = r, c
    if best < FUZZY_RATIO:
        return 0.0, ""
    return FUZZY_MIN + (FUZZY_MAX - FUZZY_MIN) * (best - FUZZY_RATIO) / (1.0 - FUZZY_RATIO), via


def _pair(h: str, lab: str) -> LabelMatch:
    """Tiers exact .. coarse for one normalised referent phrase and one normalised label."""
    if h == lab:
        return LabelMatch(EXACT, "exact", lab)
    hs, ls = singular(h), singular(lab)
    if hs == ls or h.replace(" ", "") == lab.replace(" ", "") or hs.replace(" ", "") == ls.replace(" ", ""):
        return LabelMatch(LEMMA, "lemma", lab)
    t = _tables()
    gh, gl = t["group_of"].get(hs), t["group_of"].get(ls)
    if gh is not None and gh == gl:
        return LabelMatch(SYNONYM, "synonym", lab)
    if ls.endswith(" " + hs):
        return LabelMatch(COMPOUND_SPECIFIC, "compound", lab)
    if hs.endswith(" " + ls):
        return LabelMatch(COMPOUND_GENERAL, "compound", lab)
    if (d := _kind_steps(ls, hs)) is not None:
        return LabelMatch(KIND_SPECIFIC - KIND_STEP * (d - 1), "kind", lab)
    if (d := _kind_steps(hs, ls)) is not None:
        return LabelMatch(KIND_GENERAL - KIND_STEP * (d - 1), "kind", lab)
    rel = _wn_relation(hs, ls)
    coarse = _coarse(hs, ls)
    if rel and rel[0] >= coarse:
        return LabelMatch(rel[0], rel[1], lab)
    if coarse:
        return LabelMatch(coarse, "coarse", lab)
    if rel:
        return LabelMatch(rel[0], rel[1], lab)
    if _table_cousins(hs, ls):
        return LabelMatch(COUSIN, "cousin", lab)
    return LabelMatch(0.0, "none", "")


def _table_cousins(a: str, b: str) -> bool:
    """Siblings or cousins in the kinds table ("sofa" and "armchair" are both seats)."""
    kinds = _tables()["kinds"]

    def up(w: str) -> list[str]:
        out, cur = [], canonical(w)
        for _ in range(2):
            cur = kinds.get(cur, "")
            if not cur:
                break
            out.append(canonical(cur))
        return out

    return bool(set(up(a)) & set(up(b)))


@lru_cache(maxsize=65536)
def _label_match(h: str, lab: str, synonyms: tuple[str, ...]) -> LabelMatch:
    if not h:
        return LabelMatch(0.0, "none", "")
    best = _pair(h, lab)
    # a node synonym naming what the lexicon knows as a different thing of the same kind (a cousin:
    # "oven" on a microwave, a map's broader label group) is read as a kind, not as another name
    cap = KIND_SPECIFIC if best.tier == "cousin" else EXACT
    for s in synonyms:
        if best.score >= EXACT:
            break
        m = _pair(h, s)
        if min(m.score * VIA_NODE_SYNONYM, cap) > best.score:
            best = LabelMatch(min(m.score * VIA_NODE_SYNONYM, cap),
                              "synonym" if m.tier in ("exact", "lemma") else m.tier, s)
    if best.score >= FUZZY_MAX:
        return best
    if is_generic(h):
        return max(best, LabelMatch(GENERIC, "generic", h), key=lambda m: m.score)
    if is_generic(lab) and not best.score:
        return LabelMatch(GENERIC_NODE, "generic", lab)
    if not (wordnet.available() and is_known_word(h)):  # typos are words nobody knows
        t = _tables()
        g = t["group_of"].get(singular(lab))
        cands = (lab, *synonyms, *(t["groups"][g] if g is not None else ()))
        f, via = _fuzzy(singular(h), tuple(dict.fromkeys(cands)))
        if f > best.score:
            best = LabelMatch(f, "fuzzy", via)
    return best


def label_match(referent_head: str, node_label: str, node_synonyms: tuple[str, ...] | list[str] = ()) -> LabelMatch:
    """The best tier (score, tier name, matched word) of a referent head against a node's names."""
    return _label_match(normalize(referent_head), normalize(node_label),
                        tuple(normalize(s) for s in node_synonyms if s))


def label_similarity(referent_head: str, node_label: str, node_synonyms: tuple[str, ...] | list[str] = ()) -> float:
    """Similarity in [0, 1] of a referent head noun and a node's label (+ its synonyms); tiers above."""
    return label_match(referent_head, node_label, tuple(node_synonyms)).score


def clear_caches() -> None:
    """Forget cached similarities (run by `wordnet.reset()`: they depend on WordNet)."""
    for fn in (_label_match, singular):
        fn.cache_clear()


wordnet.on_reset(clear_caches)
