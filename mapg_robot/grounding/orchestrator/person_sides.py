"""A person's side names the side of what they sit or lie on: "The patient is in the armchair, stand on her
left" -> "... on the armchair's left" (`possessive.py`: `left_of(armchair)`, intrinsic), as GUIDE.md reads
"for someone sitting on the sofa". The seat is the first "<is / sits / is sitting / lies ...> in / on / at
the X" of the text; with none, "his / her / their left" is left as said."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.word_classes import PUNCT

_POSTURE = {"is", "are", "was", "sits", "sitting", "sat", "seated", "lies", "lying", "lay", "rests", "resting",
            "waiting", "asleep", "stays", "staying"}
_AT = {"in", "on", "at"}
_DETS = {"the", "a", "an", "his", "her", "their", "my", "our", "your"}
_OWNERS = {"his", "her", "their"}
_SIDES = {"left", "right"}
_END = PUNCT | {"and", "so", "but", "facing", "by", "near", "next", "with", "because", "while", "in", "on", "at",
                "from", "to", "who", "which", "that"}


def _seat(toks: list[str]) -> list[str] | None:
    """The noun phrase of the first "<posture> in/on/at <det> X" (its determiner as "the")."""
    for k in range(len(toks) - 3):
        if toks[k] in _POSTURE and toks[k + 1] in _AT and toks[k + 2] in _DETS:
            j = k + 3
            while j < len(toks) and toks[j] not in _END and j - k < 7:
                j += 1
            words = toks[k + 3:j]
            if words and words[-1] in lx.NOUNS | lx.SEAT_WORDS or words and words[-1].isalpha() and len(words) <= 3:
                return ["the"] + words
    return None


def person_sides(toks: list[str]) -> list[str]:
    """Tokens with "his / her / their left|right" of a seated person as "the <seat> 's left|right"."""
    if not _OWNERS.intersection(toks) or not _SIDES.intersection(toks):
        return toks
    seat = _seat(toks)
    if seat is None:
        return toks
    out: list[str] = []
    for k, w in enumerate(toks):
        if w in _OWNERS and k + 1 < len(toks) and toks[k + 1] in _SIDES and k > 0 and toks[k - 1] not in _POSTURE:
            out += seat + ["'s"]
        else:
            out.append(w)
    return out
