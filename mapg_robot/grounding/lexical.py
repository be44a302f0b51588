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

Attributes: `classify_attribute` sorts a modifier into colour / size / selector / free words;
`color_similarity` compares colour names (aliases, neighbourhoods, CIELAB distance);
`text_matches` tests a free word ("l shaped", "2 seater", "wooden") against a node's words.
"""

from __future__ import annotations

import difflib
import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from mapg_robot.grounding import wordnet

DATA_DIR = Path(__file__).resolve().parent / "data"

EXACT, LEMMA, SYNONYM = 1.0, 0.95, 0.90
COMPOUND_SPECIFIC, COMPOUND_GENERAL = 0.80, 0.72
KIND_SPECIFIC, KIND_GENERAL, KIND_STEP = 0.75, 0.70, 0.05
COARSE_SPECIFIC, COARSE_GENERAL = 0.62, 0.60
FUZZY_MAX, FUZZY_MIN, FUZZY_RATIO = 0.58, 0.45, 0.75
GENERIC, GENERIC_NODE, COUSIN = 0.50, 0.30, 0.35
VIA_NODE_SYNONYM = 0.85
ABSENT_BELOW = 0.40
COLOR_SHADE, COLOR_NEIGHBOUR, COLOR_LAB_MAX, COLOR_MISMATCH = 0.35, 0.30, 0.25, 0.03
#: WordNet hypernym hits this close to the root are too general to mean anything ("artifact").
MIN_ANCESTOR_DEPTH = 6

_NUMBER_WORDS = {"one": "1", "two": "2", "three": "3", "four": "4", "five": "5", "six": "6",
                 "seven": "7", "eight": "8", "nine": "9", "ten": "10"}
_ARTICLES = {"the", "a", "an", "this", "that", "these", "those", "some", "any", "my", "your", "our"}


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


@lru_cache(maxsize=None)
def _colors() -> dict:
    d = json.loads((DATA_DIR / "colors.json").read_text())
    rgb = {normalize(k): np.asarray(v, float) for k, v in d["rgb"].items()}
    return {"rgb": rgb, "lab": {k: _lab(v) for k, v in rgb.items()},
            "aliases": {normalize(k): normalize(v) for k, v in d["aliases"].items()},
            "groups": [frozenset(normalize(w) for w in g) for g in d["groups"]]}


# ---------------------------------------------------------------- words

@lru_cache(maxsize=65536)
def normalize(text: str) -> str:
    """Lower case, '_'/'-'/'/' -> space, no punctuation, number words -> digits, no leading articles."""
    t = re.sub(r"[_\-/]+", " ", str(text).lower())
    t = re.sub(r"[^a-z0-9. ]+", " ", t).replace(".", " ")
    words = [_NUMBER_WORDS.get(w, w) for w in t.split()]
    while len(words) > 1 and words[0] in _ARTICLES:
        words = words[1:]
    return " ".join(words)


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


# ---------------------------------------------------------------- attributes

_ATTR = json.loads((DATA_DIR / "attributes.json").read_text())
#: word -> (measure, sign, superlative): "big" -> ("volume", 1, False), "tallest" -> ("height", 1, True).
SIZE_WORDS: dict[str, tuple[str, int, bool]] = {
    k: (str(m), int(sg), bool(sup)) for k, (m, sg, sup) in _ATTR["size"].items()}
#: Viewer- or robot-relative selectors ("the stool on the right", "the nearest chair").
SELECTOR_WORDS: dict[str, str] = dict(_ATTR["selectors"])
_STEMS: dict[str, str] = dict(_ATTR["stems"])
_STRIP_SELECTOR = re.compile(r"^(on|to|at|in) (the )?|(hand )?side$|( one)$")


def classify_attribute(attr: str) -> tuple[str, str]:
    """(kind, canonical word): kind is color | size | selector | free."""
    a = normalize(attr)
    sel = _STRIP_SELECTOR.sub("", a).strip()
    if sel in SELECTOR_WORDS:
        return "selector", SELECTOR_WORDS[sel]
    if a in SIZE_WORDS:
        return "size", a
    if color_base(a) is not None:
        return "color", color_base(a) or a
    return "free", a


def color_base(word: str) -> str | None:
    c = _colors()
    w = normalize(word)
    w = c["aliases"].get(w, w)
    return w if w in c["rgb"] else None


def _lab(rgb: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of linear RGB in [0, 1]."""
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = (m @ np.clip(rgb, 0, 1)) / np.array([0.9505, 1.0, 1.089])
    f = np.where(xyz > 0.008856, np.cbrt(xyz), 7.787 * xyz + 16 / 116)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


@lru_cache(maxsize=4096)
def color_similarity(a: str, b: str) -> float:
    """Similarity of two colour names in [0, 1]: same name or alias 1.0, a shade of the same
    base ("dark brown" / "brown") 0.35, same neighbourhood (purple~violet~magenta, beige~tan,
    grey~silver) 0.3, else a CIELAB falloff (<= 0.25). Unknown names -> 0.5 (no evidence).
    Partial matches are low on purpose: with a brown and a dark brown chair, "the brown chair"
    should clearly be the brown one, while a dark brown one still beats a white one."""
    ca, cb = color_base(a), color_base(b)
    if ca is None or cb is None:
        return 1.0 if normalize(a) == normalize(b) else 0.5
    if ca == cb:
        return 1.0
    c = _colors()
    score = COLOR_SHADE if ca.split()[-1] == cb.split()[-1] else 0.0
    if any(ca in g and cb in g for g in c["groups"]):
        score = max(score, COLOR_NEIGHBOUR)
    de = float(np.linalg.norm(c["lab"][ca] - c["lab"][cb]))
    return max(score, COLOR_LAB_MAX * float(np.exp(-0.5 * (de / 20.0) ** 2)))


def _stem(word: str) -> str:
    return _STEMS.get(word, word)


@lru_cache(maxsize=65536)
def _word_set(text: str) -> frozenset[str]:
    n = normalize(text)
    return frozenset(_stem(w) for w in n.split()) | {n.replace(" ", "")}


def text_matches(attr: str, node_texts: tuple[str, ...]) -> bool:
    """Whether every word of a free attribute ("l shaped", "2 seater", "wooden") appears among a
    node's words (label, synonyms, attribute values; simple stemming, number words as digits)."""
    want = [_stem(w) for w in normalize(attr).replace("lshaped", "l shaped").split()]
    if not want:
        return True
    have: set[str] = set()
    for t in node_texts:
        have |= _word_set(t)
    return all(w in have for w in want) or normalize(attr).replace(" ", "") in have
