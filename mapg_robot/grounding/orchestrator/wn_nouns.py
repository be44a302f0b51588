"""Facts about nouns from WordNet, read straight from Debian's WordNet files with a binary search of the sorted
index (no nltk reader, no load of the whole index: a few file seeks per word, cached):

- `is_person`: the lexicographer file of a noun's first sense is noun.person (18) ("the patient", "the driver",
  "my grandmother"). Viewpoint phrases: "from the patient's point of view", "for the driver" name a person at
  the anchor, so the frame is the anchor's own (intrinsic); "as seen from the couch" names another object.
- `is_time`: a noun whose first sense is in noun.time (28): "on Friday", "last night" say when, not where.
- `adjective_only`: an adjective with no noun sense ("hot", "broken"): an attribute before a noun, not its head.
- `lexicalized`: a two-word noun is one word of the language ("back door", "front porch": WordNet; "side
  table": the grounding's label vocabulary), not a position word before a noun ("the back corridor", "the
  corner office": corridor and office, with the position as an attribute).
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.spelling import WORDNET_DIR

_PERSON_LEXFILE = 18
_ARTIFACT_LEXFILE = 6
_SEEDS = {"man", "woman", "men", "women", "someone", "somebody", "person", "people", "anyone", "anybody", "whoever", "user", "guest", "visitor",
          "patient", "driver", "operator", "occupant", "viewer", "customer", "staff", "child", "kid"}


def _lookup(path: str, word: str) -> str | None:
    """The line of a sorted WordNet index file that starts with `word` + space (binary search on bytes)."""
    key = (word + " ").encode()
    with open(path, "rb") as f:
        lo, hi = 0, os.fstat(f.fileno()).st_size
        while lo < hi:
            mid = (lo + hi) // 2
            f.seek(mid)
            if mid:
                f.readline()
            line = f.readline()
            if not line or line[:1] != b" " and line >= key:
                hi = mid
            else:
                lo = mid + 1
        f.seek(lo)
        if lo:
            f.readline()
        for _ in range(3):
            line = f.readline()
            if line.startswith(key):
                return line.decode("utf-8", "replace")
            if not line or line[:1] != b" " and line > key:
                return None
    return None


_TIME_LEXFILE = 28


def _lexfiles(w: str) -> list[int]:
    """The lexicographer files of a noun's first three senses (a plural tried as its singular), [] if none."""
    line = _lookup(f"{WORDNET_DIR}/index.noun", w)
    if line is None and w.endswith("s"):
        line = _lookup(f"{WORDNET_DIR}/index.noun", w[:-1])
    if line is None:
        return []
    f = line.split()
    n_ptr = int(f[3])
    offsets = [int(o) for o in f[6 + n_ptr:9 + n_ptr]]   # lemma pos n p_cnt ptr* sense_cnt tagsense_cnt offsets
    files = []
    with open(f"{WORDNET_DIR}/data.noun", "rb") as d:
        for o in offsets:
            d.seek(o)
            files.append(int(d.readline().split()[1]))
    return files


@lru_cache(maxsize=1024)
def is_time(head: str) -> bool:
    """ "friday", "last night", "this morning", "the weekend": a noun whose first sense is a time (noun.time),
    which names when, not where. A noun with an artifact among its first senses ("a spring"), a label of the
    grounding or a room is never one; the parser's object nouns are checked too ("night" is one of them)."""
    w = head.strip().lower().split()[-1] if head.strip() else ""
    if not w.isalpha() or w in lx.ROOM_WORDS or w in _label_words():
        return False
    try:
        files = _lexfiles(w)
    except (OSError, ValueError, IndexError):
        return False
    return bool(files) and files[0] == _TIME_LEXFILE and _ARTIFACT_LEXFILE not in files


@lru_cache(maxsize=1024)
def is_person(head: str) -> bool:
    w = head.strip().lower().split()[-1] if head.strip() else ""
    if not w:
        return False
    if w in _SEEDS:
        return True
    if w in lx.NOUNS:                         # an object the parser knows ("monitor", "printer", "ottoman"
        return False                          # have a person as WordNet's first sense)
    try:
        files = _lexfiles(w)
        if not files:
            return False
        # the first sense, or a later one when the first is no artifact ("mum": a flower, then a mother;
        # "chair": furniture first, so not the chairperson)
        return files[0] == _PERSON_LEXFILE or files[0] != _ARTIFACT_LEXFILE and _PERSON_LEXFILE in files
    except (OSError, ValueError, IndexError):
        return False


_TITLES = {"mr", "mrs", "ms", "miss", "dr", "doctor", "sister", "nurse", "professor", "prof", "uncle", "aunt",
           "auntie", "grandma", "grandpa", "granny", "grandad", "nana", "father", "mother", "brother", "mister"}


def is_named_person(words: list[str]) -> bool:
    """ "Mr Jones", "Sister Ann", "Ravi": a title before a name, or one word that is neither a noun the parser
    knows nor any WordNet noun (a name)."""
    if not words:
        return False
    if words[0] in _TITLES and len(words) >= 2:
        return True
    if len(words) != 1 or words[0] in lx.NOUNS or words[0] in lx.ROOM_WORDS or not words[0].isalpha():
        return False
    try:
        return _lookup(f"{WORDNET_DIR}/index.noun", words[0]) is None
    except OSError:
        return False


_LABEL_FILES = ("synonyms.json", "typical_sizes.json", "coarse_labels.json")


@lru_cache(maxsize=1)
def _label_words() -> frozenset[str]:
    """Every string in the grounding's label data (mapg_robot/grounding/data): the compounds it knows."""
    out: set[str] = set()

    def walk(x: object) -> None:
        if isinstance(x, str):
            out.add(x.lower())
        elif isinstance(x, dict):
            for k, v in x.items():
                out.add(str(k).lower())
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)

    root = Path(__file__).resolve().parents[1] / "data"
    for name in _LABEL_FILES:
        try:
            walk(json.loads((root / name).read_text(encoding="utf-8")))
        except (OSError, ValueError):
            continue
    return frozenset(out)


@lru_cache(maxsize=1024)
def lexicalized(compound: str) -> bool:
    c = " ".join(compound.lower().split())
    if c in _label_words() or c.replace(" ", "") in _label_words():
        return True
    try:
        return _lookup(f"{WORDNET_DIR}/index.noun", c.replace(" ", "_")) is not None or \
            _lookup(f"{WORDNET_DIR}/index.noun", c.replace(" ", "")) is not None
    except OSError:
        return False


@lru_cache(maxsize=2048)
def adjective_only(w: str) -> bool:
    """ "hot", "dirty", "broken", "stacked": a word WordNet knows as an adjective and not as a noun, so before a noun
    it says what the object is like, not what it is ("the hot stove" is a stove); the parser's nouns are never one."""
    if not w.isalpha() or w in lx.NOUNS or w in lx.ROOM_WORDS or w.endswith("ing"):   # ("the changing room")
        return False
    try:
        return _lookup(f"{WORDNET_DIR}/index.adj", w) is not None and _lookup(f"{WORDNET_DIR}/index.noun", w) is None
    except OSError:
        return False


@lru_cache(maxsize=2048)
def plain_noun(w: str) -> bool:
    """A word WordNet knows as a noun (a plural as its singular) and not as an adjective: "play", "staff", "kids",
    "drop-off" ("quiet", "good" are adjectives too)."""
    try:
        return bool(_lexfiles(w)) and _lookup(f"{WORDNET_DIR}/index.adj", w) is None
    except OSError:
        return False
