"""A token list with longest-phrase matching against the lexicon's phrase tables."""

from __future__ import annotations

from collections.abc import Collection, Iterable

Phrase = tuple[str, ...]
_INDEX: dict[int, tuple[object, dict[str, tuple[Phrase, ...]]]] = {}


def _index(phrases: Collection[Phrase]) -> dict[str, tuple[Phrase, ...]]:
    """First word -> phrases starting with it, longest first (cached per phrase table)."""
    hit = _INDEX.get(id(phrases))
    if hit is not None and hit[0] is phrases:
        return hit[1]
    by_first: dict[str, list[Phrase]] = {}
    for ph in phrases:
        if ph:
            by_first.setdefault(ph[0], []).append(ph)
    idx = {k: tuple(sorted(v, key=len, reverse=True)) for k, v in by_first.items()}
    _INDEX[id(phrases)] = (phrases, idx)
    return idx


class Tokens:
    """Normalised tokens with helpers; the parser moves an index over them."""

    __slots__ = ("toks",)

    def __init__(self, toks: Iterable[str]):
        self.toks = list(toks)

    def __len__(self) -> int:
        return len(self.toks)

    def __getitem__(self, i: int) -> str:
        return self.toks[i]

    def at(self, i: int) -> str | None:
        return self.toks[i] if 0 <= i < len(self.toks) else None

    def starts(self, i: int, phrase: Phrase) -> bool:
        return tuple(self.toks[i:i + len(phrase)]) == phrase

    def match_any(self, i: int, phrases: Collection[Phrase]) -> Phrase | None:
        """The longest phrase of `phrases` that starts at i, or None."""
        if not 0 <= i < len(self.toks):
            return None
        for ph in _index(phrases).get(self.toks[i], ()):
            if tuple(self.toks[i:i + len(ph)]) == ph:
                return ph
        return None

    def text(self, i: int, j: int) -> str:
        """Surface text of tokens i..j ("'s" re-attached)."""
        return " ".join(self.toks[i:j]).replace(" 's", "'s")
