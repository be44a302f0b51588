"""Escort requests whose place is said elsewhere in the text: "I'm looking for the pharmacy counter, can you
take me?", "I need the toilets, could you show me the way?", "the lifts, lead the way please". The request
names no place of its own, so it is read as "take me there" and "there" is what the other sentence names
(`antecedents.py`, `intent.sentences_of`)."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator.word_classes import PUNCT

_ESCORT = {"take", "bring", "lead", "guide", "walk", "escort", "accompany", "show", "get"}
_WAY = (("the", "way"), ("the", "way", "there"), ("how", "to", "get", "there"), ("where", "it", "is"),
        ("where", "they", "are"), ("there",))
_ENDS = {None, "please", "now", "then"} | PUNCT


def _at(toks: list[str], k: int) -> str | None:
    return toks[k] if 0 <= k < len(toks) else None


def escort_there(toks: list[str]) -> list[str]:
    """Tokens with a place-less escort request ("can you take me?", "show me the way") read as "take me there"."""
    if not _ESCORT.intersection(toks):
        return toks
    out: list[str] = []
    k = 0
    while k < len(toks):
        w = toks[k]
        if w in _ESCORT and _at(toks, k + 1) in ("me", "us"):
            j = k + 2
            way = next((ph for ph in sorted(_WAY, key=len, reverse=True) if tuple(toks[j:j + len(ph)]) == ph), ())
            if _at(toks, j + len(way)) in _ENDS and (way or w != "show") and "there" not in way[:1]:
                out += ["take", toks[k + 1], "there"]       # "can you take me?", "show me the way"
                k = j + len(way)
                continue
        if w in ("lead", "show") and _at(toks, k + 1) == "the" and _at(toks, k + 2) == "way" and \
                _at(toks, k + 3) in _ENDS:
            out += ["take", "me", "there"]                  # "lead the way"
            k += 3
            continue
        out.append(w)
        k += 1
    return out
