"""Compound nouns said apart, reordered or misspelt, put back together as a token pre-pass (after normalize.py):

- letters spelled out after a determiner are one word: "the i v pole" -> "the iv pole", "the a c unit";
- a closed compound written as two words is one: "the eye wash station" -> "eyewash station", "the dish washer"
  (WordNet has the joined noun and not the two-word one; a first word that is an adjective is left: "the dark
  room", "the green house" may be a room that is dark, a house that is green; so is a part: "its door handle");
- "N for M" naming the compound "M N" (non-native order): "the machine for washing" -> "washing machine",
  "extinguisher for fire" -> "fire extinguisher" (WordNet or the grounding's labels know the compound).
"""

from __future__ import annotations

from functools import lru_cache

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.phrases import PART_NOUNS
from mapg_robot.grounding.orchestrator.spelling import WORDNET_DIR
from mapg_robot.grounding.orchestrator.wn_nouns import _label_words, _lookup

_DETS = {"the", "a", "an", "this", "that", "my", "your", "our", "its", "his", "her", "their", "nearest", "closest"}
_NOT_LETTERS = {"a", "i"}        # a spelled "a" or "i" only after another letter ("the a c", "the i v")


def _wn(pos: str, w: str) -> bool:
    try:
        return _lookup(f"{WORDNET_DIR}/index.{pos}", w) is not None
    except OSError:
        return False


def _spelled(toks: list[str]) -> list[str]:
    out: list[str] = []
    k = 0
    while k < len(toks):
        e = k
        if out and out[-1] in _DETS:
            while e < len(toks) and len(toks[e]) == 1 and toks[e].isalpha():
                e += 1
        if e - k >= 2:
            out.append("".join(toks[k:e]))        # "the i v pole"
            k = e
        else:
            out.append(toks[k])
            k += 1
    return out


@lru_cache(maxsize=2048)
def _closed(a: str, b: str) -> bool:
    """ "eye" + "wash" is the noun "eyewash" and no two-word noun "eye wash"; the first word is no adjective."""
    if not (a.isalpha() and b.isalpha()) or len(a) < 3 or len(b) < 3 or a in lx.DETERMINERS or b in PART_NOUNS:
        return False                            # "its door handle": the handle of the door
    return _wn("noun", a + b) and not _wn("noun", f"{a}_{b}") and not _wn("adj", a) and \
        f"{a} {b}" not in lx.NOUNS and f"{a} {b}" not in _label_words()


def _joined(toks: list[str]) -> list[str]:
    out: list[str] = []
    k = 0
    while k < len(toks):
        if k + 1 < len(toks) and out and out[-1] in _DETS | {"of"} and _closed(toks[k], toks[k + 1]):
            out.append(toks[k] + toks[k + 1])    # "the eye wash station"
            k += 2
            continue
        out.append(toks[k])
        k += 1
    return out


def _forms(w: str) -> tuple[str, ...]:
    """w and the singulars it may be ("glasses" -> "glasse", "glass"; "shelves" -> "shelve", "shelf")."""
    out = [w]
    if w.endswith("s") and not w.endswith("ss") and len(w) > 3:
        out.append(w[:-1])
        if w.endswith("es"):
            out.append(w[:-2])
        if w.endswith("ies"):
            out.append(w[:-3] + "y")
        if w.endswith("ves"):
            out.append(w[:-3] + "f")
    return tuple(out)


def _for_compounds(toks: list[str]) -> list[str]:
    out = list(toks)
    for k in range(len(out) - 2, 0, -1):
        n, m = out[k - 1], out[k + 1]
        if out[k] != "for" or not n.isalpha() or not m.isalpha() or m in lx.DETERMINERS or n in lx.DETERMINERS:
            continue
        if k + 2 < len(out) and out[k + 2].isalpha() and out[k + 2] in lx.NOUNS:
            continue                               # "the box for shoe polish": more words than one
        for mod in _forms(m):
            if any(_wn("noun", f"{mod}_{x}") or _wn("noun", mod + x) or f"{mod} {x}" in _label_words() or
                   f"{mod} {x}" in lx.NOUNS for x in _forms(n)):
                out[k - 1:k + 2] = [mod, n]        # "the machine for washing" -> "the washing machine"
                break
    return out


def compounds(toks: list[str]) -> list[str]:
    return _for_compounds(_joined(_spelled(toks)))

