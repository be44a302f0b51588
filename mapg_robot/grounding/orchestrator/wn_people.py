"""Whether a noun names a person ("the patient", "the driver", "my grandmother"), from WordNet's lexicographer
file of its first noun sense (noun.person = 18), read straight from Debian's WordNet files with a binary search of
the sorted index (no nltk reader, no load of the whole index: a few file seeks per word, cached).

Used for viewpoint phrases: "from the patient's point of view", "for the driver" name a person at the anchor, so
the frame is the anchor's own (intrinsic); "as seen from the couch" names another object and is not a frame.
"""

from __future__ import annotations

import os
from functools import lru_cache

from mapg_robot.grounding.orchestrator.normalize import WORDNET_DIR

_PERSON_LEXFILE = 18
_SEEDS = {"someone", "somebody", "person", "people", "anyone", "anybody", "whoever", "user", "guest", "visitor",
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


@lru_cache(maxsize=1024)
def is_person(head: str) -> bool:
    w = head.strip().lower().split()[-1] if head.strip() else ""
    if not w:
        return False
    if w in _SEEDS:
        return True
    try:
        line = _lookup(f"{WORDNET_DIR}/index.noun", w)
        if line is None and w.endswith("s"):
            line = _lookup(f"{WORDNET_DIR}/index.noun", w[:-1])
        if line is None:
            return False
        f = line.split()
        n_ptr = int(f[3])
        offset = int(f[6 + n_ptr])            # lemma pos synset_cnt p_cnt ptr* sense_cnt tagsense_cnt offsets
        with open(f"{WORDNET_DIR}/data.noun", "rb") as d:
            d.seek(offset)
            return int(d.readline().split()[1]) == _PERSON_LEXFILE
    except (OSError, ValueError, IndexError):
        return False
