"""Spoken labels after a noun, as a token pre-pass: digits said one by one name one number ("room two oh four" ->
"room 204", "gate one one" -> "gate 11"; "oh" is a zero only among other digits), so that a label is one word
after its noun as if written ("room 204", "bed 6": the anchor with that label as an attribute). Two labels of one
plural noun are two objects: "between beds 2 and 3" -> "between bed 2 and bed 3"."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx

_DIGITS = {"zero": "0", "oh": "0", "one": "1", "two": "2", "three": "3", "four": "4", "five": "5", "six": "6",
           "seven": "7", "eight": "8", "nine": "9"}


def spoken_labels(toks: list[str]) -> list[str]:
    toks = _labelled_pairs(toks)
    out: list[str] = []
    k = 0
    while k < len(toks):
        e = k
        while e < len(toks) and toks[e] in _DIGITS:
            e += 1
        prev = out[-1] if out else ""
        nxt = toks[e] if e < len(toks) else None
        if e - k >= 2 and (prev in lx.NOUNS or prev in lx.ROOM_WORDS) and prev not in lx.UNITS and \
                (nxt is None or nxt not in lx.UNITS) and not set(toks[k:e]) <= {"oh"}:
            out.append("".join(_DIGITS[w] for w in toks[k:e]))   # "room two oh four"
            k = e
            continue
        out.append(toks[k])
        k += 1
    return out


def _labelled_pairs(toks: list[str]) -> list[str]:
    from mapg_robot.grounding.orchestrator.np_words import singular

    out: list[str] = []
    toks = list(toks)
    for k, w in enumerate(toks):
        prev = toks[k - 2] if k >= 2 else ""
        a, b = (_DIGITS.get(x, x) for x in (toks[k - 1] if k else "", toks[k + 1] if k + 1 < len(toks) else ""))
        if w == "and" and prev and singular(prev) != prev and singular(prev) in lx.NOUNS and a.isdigit() and \
                b.isdigit() and (k + 2 >= len(toks) or toks[k + 2] not in lx.UNITS):
            out[-2:] = [singular(prev), a]
            out += ["and", singular(prev), b]   # "beds 2 and 3" -> "bed 2 and bed 3"
            toks[k + 1] = ""
            continue
        if not w:
            continue
        out.append(w)
    return out
