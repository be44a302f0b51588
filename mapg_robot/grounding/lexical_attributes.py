"""Attributes of the Grounding Agent: `classify_attribute` sorts a modifier into colour / size / selector / free
words; `color_similarity` compares colour names (aliases, neighbourhoods, CIELAB distance); `text_matches`
tests a free word ("l shaped", "2 seater", "wooden") against a node's words. Re-exported by `lexical`."""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

import numpy as np

from mapg_robot.grounding.lexical_text import normalize

DATA_DIR = Path(__file__).resolve().parent / "data"
COLOR_SHADE, COLOR_NEIGHBOUR, COLOR_LAB_MAX, COLOR_MISMATCH = 0.35, 0.30, 0.25, 0.03


@lru_cache(maxsize=None)
def _colors() -> dict:
    d = json.loads((DATA_DIR / "colors.json").read_text())
    rgb = {normalize(k): np.asarray(v, float) for k, v in d["rgb"].items()}
    return {"rgb": rgb, "lab": {k: _lab(v) for k, v in rgb.items()},
            "aliases": {normalize(k): normalize(v) for k, v in d["aliases"].items()},
            "groups": [frozenset(normalize(w) for w in g) for g in d["groups"]]}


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
