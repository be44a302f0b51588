"""Direction words said as nouns without their article, a non-native token pre-pass before parsing:

- "go 3 m to north from the shelf", "at east of the pallet" -> "to the north from", "at the east of": a
  compass or side word after a preposition and before "of" / "from" is the noun "the north" / "the left";
- "stop at side right of the bed" -> "at the right side of the bed" (the side word said after "side"),
  "stand on right side from it" -> "on the right side from it", also at the end of a clause ("near the bed, in
  right side"); "to back of the chair" -> "to the back of the chair"; "his / her left" of a thing (no person said before) -> "its left"; "sofa of the front" / "bookshelf of the right
side" at a clause's end -> "sofa front" (a postposition, word_order.py).

Only the article is restored (and a side word put back before "side"): what the words mean is left to the
grammar, so "go north of the door" or "3 m left of the bin" are unchanged.
"""

from __future__ import annotations

_PREPS = {"to", "at", "on", "in"}
_COMPASS = {"north", "south", "east", "west", "northeast", "northwest", "southeast", "southwest"}
_SIDES = {"left", "right"}
_OF = {"of", "from"}
_ENDS = {",", ";", ".", "!", "?", "and", "please", "but"}


def article_dropped_directions(toks: list[str]) -> list[str]:
    out: list[str] = []
    k = 0
    while k < len(toks):
        w = toks[k]
        nxt = toks[k + 1:k + 4]
        if w in _PREPS and len(nxt) >= 3 and nxt[0] == "side" and nxt[1] in _SIDES and nxt[2] in _OF:
            out += [w, "the", nxt[1], "side"]           # "at side right of the bed"
            k += 3
            continue
        if w in _PREPS and len(nxt) >= 2 and nxt[0] in _SIDES and nxt[1] == "side" and (
                len(nxt) == 2 or nxt[2] in _OF or nxt[2] in _ENDS):
            out += [w, "the"]                           # "on right side from it", "near the bed, in right side."
            k += 1
            continue
        if w in ("to", "at") and len(nxt) >= 2 and nxt[0] in ("back", "front") and nxt[1] == "of":
            out += [w, "the"]                           # "go 50 cm to back of the chair"
            k += 1
            continue
        if w in _PREPS - {"in"} and len(nxt) >= 2 and nxt[0] in _COMPASS | _SIDES and nxt[1] in _OF and \
                not (w == "to" and nxt[0] in _SIDES):   # "to left of X" is already read; "in north of" is inside
            out += [w, "the"]                           # "to north from the shelf", "at east of the pallet"
            k += 1
            continue
        if w == "of" and nxt[:1] == ["the"] and len(nxt) >= 2 and nxt[1] in _SIDES | {"front", "back"} and out and \
                out[-1] not in _PREPS and out[-1].isalpha() and _clause_end(toks, k + 3 + (toks[k + 3:k + 4] == ["side"])):
            k += 2                                      # "sofa of the front, please wait" -> "sofa front"
            continue
        if w in ("his", "her") and k + 1 < len(toks) and toks[k + 1] in _SIDES | {"front", "back"} and \
                not _person_before(toks, k):
            out.append("its")                           # "go at the sofa, at his left side": no person said
            k += 1
            continue
        out.append(w)
        k += 1
    return out


def _clause_end(toks: list[str], k: int) -> bool:
    return k >= len(toks) or toks[k] in _ENDS


def _person_before(toks: list[str], k: int) -> bool:
    from mapg_robot.grounding.orchestrator.wn_nouns import is_person

    return any(w in ("he", "him", "she", "man", "woman", "boy", "girl") or w.isalpha() and is_person(w)
               for w in toks[:k])
