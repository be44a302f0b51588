"""A place said as where someone is, a token pre-pass: "two feet to the left of where you are now" -> "of you",
"come over to where I am standing" -> "to me" (the viewer, README "Conventions": "to my left", "in front of me").
"from where you are" is left alone: after a direction it says the frame (cues.py)."""

from __future__ import annotations

_PREPS = {"of", "to", "near", "by", "towards", "toward", "behind", "beside"}
_WHO = {("you", "are"): "you", ("you", "re"): "you", ("i", "am"): "me", ("i", "m"): "me", ("we", "are"): "us"}
_AFTER = {"now", "standing", "sitting", "waiting", "currently", "parked", "stood", "sat"}


def where_someone_is(toks: list[str]) -> list[str]:
    out: list[str] = []
    k = 0
    while k < len(toks):
        who = _WHO.get(tuple(toks[k + 1:k + 3])) if toks[k] == "where" and out and out[-1] in _PREPS else None
        if who is None:
            out.append(toks[k])
            k += 1
            continue
        k += 3
        while k < len(toks) and (toks[k] in _AFTER or toks[k:k + 2] == ["right", "now"]):
            k += 1 + (toks[k] == "right")
        out.append(who)
    return out
