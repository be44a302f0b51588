"""The two objects of "between" when what they share is said once: "between the first and second bed" (one
noun, two ordinals), "between bed 3 and 4" (one noun, two labels), "between here and the window" (where the
robot is and an object)."""

from __future__ import annotations

import copy

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.noun_phrase import parse_np, viewer_ref
from mapg_robot.grounding.orchestrator.tokens import Tokens


def _label(w: str | None) -> str | None:
    """A spoken label as the noun phrase keeps it ("4", "four" -> "4"), else None."""
    if w is None:
        return None
    return w if w.isdigit() else str(lx.NUMBER_WORDS[w]) if w in lx.NUMBER_WORDS else None


def pair_said_once(t: Tokens, k: int) -> tuple[Referent, Referent, int] | None:
    """(first, second, end) when the pair at k shares its noun or starts at the robot; else None."""
    a, b = t.at(k + (t.at(k) == "the")), t.at(k + 1 + (t.at(k) == "the"))
    if t.at(k) == "here" and t.at(k + 1) == "and":                 # "between here and the door"
        np2 = parse_np(t, k + 2, True)
        if np2 is None or np2.pronoun or np2.viewer:
            return None
        return viewer_ref("here"), np2.ref, np2.end
    if a in lx.ORDINALS and b in ("and", "&"):                      # "the first and second bed"
        j = k + 2 + (t.at(k) == "the")
        np2 = parse_np(t, j + (t.at(j) == "the"), True)
        if np2 is None or np2.pronoun or np2.viewer or np2.ref.ordinal is None:
            return None
        first = copy.deepcopy(np2.ref)
        first.ordinal = lx.ORDINALS[a]
        first.attributes = [a if x in lx.ORDINALS else x for x in first.attributes]
        first.text = t.text(k, k + 1 + (t.at(k) == "the"))
        return first, np2.ref, np2.end
    np1 = parse_np(t, k, True)
    if np1 is None or np1.pronoun or np1.viewer or t.at(np1.end) not in ("and", "&"):
        return None
    said, other = _label(t.at(np1.end - 1)), _label(t.at(np1.end + 1))
    if said is None or said not in np1.ref.attributes or parse_np(t, np1.end + 1, True) is not None:
        return None                                                  # "bed 3 and 4" (not "bed 3 and 4 chairs")
    second = copy.deepcopy(np1.ref)
    second.attributes = [other if x == said else x for x in second.attributes]
    second.text = t[np1.end + 1]
    return np1.ref, second, np1.end + 2
