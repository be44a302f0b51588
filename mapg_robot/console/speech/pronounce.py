"""Pronunciations for grammar words the dictionary lacks (pocketsphinx ships no g2p).

A missing word is spelled from known words: "loveseat" = "love" + "seat", "footstool" =
"foot" + "stool" (the split with the fewest pieces, each piece a dictionary word of at least
`MIN_PIECE` letters, ties to the longest shortest piece). A possessive "sofa's" is the word's phones + Z/S/IH Z after its last
phone (the English rule). A word that can be spelled neither way has no pronunciation: the
grammar drops the phrases that contain it, and the recognizer logs them as skipped.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Callable

MIN_PIECE = 3
_SIBILANTS = {"S", "Z", "SH", "ZH", "CH", "JH"}
_VOICELESS = {"P", "T", "K", "F", "TH"}


def possessive_phones(phones: str) -> str:
    """ARPABET of "<word>'s" from the word's phones: +IH Z after a sibilant, +S after a voiceless
    stop/fricative, +Z otherwise."""
    last = phones.split()[-1]
    if last in _SIBILANTS:
        return f"{phones} IH Z"
    return f"{phones} {'S' if last in _VOICELESS else 'Z'}"


class Pronouncer:
    """`phones(word)`: the dictionary pronunciation, else a spelling from known words, else None.
    `lookup(word)` is the dictionary (e.g. `Decoder.lookup_word`); `added` collects the words
    that need `Decoder.add_word`."""

    def __init__(self, lookup: Callable[[str], str | None]):
        self._lookup = lookup
        self.added: dict[str, str] = {}
        self._memo = lru_cache(maxsize=None)(self._phones)

    def in_dictionary(self, word: str) -> bool:
        return self._lookup(word) is not None

    def phones(self, word: str) -> str | None:
        return self._memo(word)

    def speakable(self, word: str) -> bool:
        return self.phones(word) is not None

    def _phones(self, word: str) -> str | None:
        known = self._lookup(word)
        if known:
            return known
        if word.endswith("'s") and len(word) > 2:
            base = self.phones(word[:-2])
            got = possessive_phones(base) if base else None
        else:
            got = self._compound(word)
        if got:
            self.added[word] = got
        return got

    def _compound(self, word: str) -> str | None:
        """Fewest dictionary pieces covering `word`, ties broken by the longest shortest piece
        ("side"+"board", not "si"+"deboard"): dynamic programme over split points."""
        n = len(word)
        best: list[tuple[int, int, list[str]] | None] = [None] * (n + 1)   # (pieces, -min len, phones)
        best[0] = (0, -n, [])
        for i in range(n):
            cur = best[i]
            if cur is None:
                continue
            for j in range(i + MIN_PIECE, n + 1):
                if i == 0 and j == n:
                    continue                       # the whole word is not in the dictionary
                ph = self._lookup(word[i:j])
                if ph is None:
                    continue
                cand = (cur[0] + 1, max(cur[1], -(j - i)), cur[2] + [ph])
                old = best[j]
                if old is None or cand[:2] < old[:2]:
                    best[j] = cand
        done = best[n]
        return " ".join(done[2]) if done else None
