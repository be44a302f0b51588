"""Word normalisation shared by label matching (`lexical`) and attribute matching (`lexical_attributes`):
lower case, separators as spaces, number words as digits, no leading article."""

from __future__ import annotations

import re
from functools import lru_cache

_NUMBER_WORDS = {"one": "1", "two": "2", "three": "3", "four": "4", "five": "5", "six": "6",
                 "seven": "7", "eight": "8", "nine": "9", "ten": "10"}
_ARTICLES = {"the", "a", "an", "this", "that", "these", "those", "some", "any", "my", "your", "our"}


@lru_cache(maxsize=65536)
def normalize(text: str) -> str:
    """Lower case, '_'/'-'/'/' -> space, no punctuation, number words -> digits, no leading articles."""
    t = re.sub(r"[_\-/]+", " ", str(text).lower())
    t = re.sub(r"[^a-z0-9. ]+", " ", t).replace(".", " ")
    words = [_NUMBER_WORDS.get(w, w) for w in t.split()]
    while len(words) > 1 and words[0] in _ARTICLES:
        words = words[1:]
    return " ".join(words)
