"""A relative clause with "where" that picks an object by another one, a token pre-pass: "the corner where the
plant is" / "the corner where is plant" (non-native) / "the shelf where the mugs are kept" / "the cupboard where
the hoover lives" -> "the corner near the plant" (GUIDE.md relations: "the chair next to the door" -> near).
Only after a noun: "show me where the lifts are", "that's where ..." and ", where I ..." are left alone. So is
", which is somewhere near the window" after a noun -> ", the one near the window" (its relation)."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx

_BE = {"is", "are", "was", "were", "s"}
_DETS = {"the", "a", "an", "my", "our", "your", "his", "her", "their", "this", "that", "these", "those", "some"}
_ENDS = {",", ";", ".", "!", "?", "and", "but", "so", "because", "then"}


def _participle(w: str) -> bool:
    from mapg_robot.grounding.orchestrator.spelling import third_person_verb

    return w in lx.RELATIVE_PRONOUNS or len(w) > 4 and w.endswith("ed") or third_person_verb(w)


_HEDGE = {"somewhere", "just", "right", "probably", "usually", "normally", "roughly", "over", "always", "still"}


def _which_is(toks: list[str]) -> list[str]:
    """ ", which is somewhere near the window" after a noun -> ", the one near the window": what picks that object
    (an apposition, read as its relation), not a constraint of its own."""
    out: list[str] = []
    k = 0
    while k < len(toks):
        if toks[k] == "," and toks[k + 1:k + 2] in (["which"], ["that"]) and toks[k + 2:k + 3] in (["is"], ["are"], ["s"]) \
                and out and (out[-1] in lx.NOUNS or out[-1].rstrip("s") in lx.NOUNS):
            e = k + 3
            while e < len(toks) and toks[e] in _HEDGE:
                e += 1
            if any(ph[0] == toks[e] for ph in lx.PRED_PHRASES if e < len(toks)) and toks[e] not in ("the", "a"):
                out += [",", "the", "one"]
                k = e
                continue
        out.append(toks[k])
        k += 1
    return out


def where_relatives(toks: list[str]) -> list[str]:
    toks = _which_is(toks)
    out: list[str] = []
    k = 0
    while k < len(toks):
        w = toks[k]
        prev = out[-1] if out else None
        if w != "where" or prev is None or prev not in lx.NOUNS and prev not in lx.ROOM_WORDS:
            out.append(w)
            k += 1
            continue
        if k + 1 < len(toks) and toks[k + 1] in _BE:             # "the corner where is plant"
            e = k + 2
            while e < len(toks) and toks[e] not in _ENDS and toks[e] not in _BE:
                e += 1
            if e > k + 2:
                out += ["near"] + ([] if toks[k + 2] in _DETS else ["the"]) + toks[k + 2:e]
                k = e
                continue
        if k + 1 < len(toks) and toks[k + 1] in _DETS:           # "the corner where the plant is (kept)"
            e = k + 2
            while e < len(toks) and e - k <= 5 and toks[e] not in _ENDS and toks[e] not in _BE and \
                    not _participle(toks[e]):
                e += 1
            verb = e < len(toks) and (toks[e] in _BE or _participle(toks[e])) and e > k + 2
            if verb:
                f = e + 1
                while f < len(toks) and toks[f] not in _ENDS and _participle(toks[f]) and f - e < 2:
                    f += 1
                if f >= len(toks) or toks[f] in _ENDS:
                    out += ["near"] + toks[k + 1:e]
                    k = f
                    continue
        out.append(w)
        k += 1
    return out
