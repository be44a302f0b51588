"""A clause between two objects: "between A and B", "between the two beds", "between the first and second bed"
(`pair_once.py`), "the midpoint between A and B", "the middle of A and B"."""

from __future__ import annotations

import copy

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.drafts import Draft, Fail, ref_draft
from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase, parse_np
from mapg_robot.grounding.orchestrator.pair_once import pair_said_once
from mapg_robot.grounding.orchestrator.tokens import Tokens


def _one_at(t: Tokens, k: int) -> bool:
    """ "the one with the glass top", "the small ones": an apposition, not a second object."""
    if t.at(k) not in ("the", "a"):
        return False
    np = parse_np(t, k, False)
    return np is not None and not np.pronoun and np.ref.head.split()[-1] in ("one", "ones")


def between(t: Tokens, pred: str, k: int, text: str) -> tuple[list[Draft], int]:
    if (pair := pair_said_once(t, k)) is not None:      # "between the first and second bed", "bed 3 and 4"
        return [Draft("between", pair[0], pair[1], phrase=text)], pair[2]
    np1 = parse_np(t, k, True)
    need = Fail(f"'{text}' needs two objects, for example '{text} the sofa and the tv'", "between")
    if np1 is None:
        raise need
    if np1.pronoun == "them":
        return [Draft("between", pronoun="them", phrase=text)], np1.end
    j = np1.end
    w = next((n for n in range(np1.start, np1.end) if t[n] == "with"), None) if not np1.pronoun else None
    if w is not None and not np1.plural and t.at(j) != "and":
        first = parse_np(Tokens(t.toks[:w]), np1.start, True)   # "between sofa with tv" (non-native)
        np2 = parse_np(t, w + 1, True)
        if first is not None and np2 is not None and not np2.pronoun and not np2.viewer and np2.end == j:
            return [ref_draft("between", first, anchor2=np2.ref, phrase=text)], j
    said_more = t.at(j) == "," and (t.match_any(j + 1, lx.PRED_PHRASES) or t.match_any(j + 1, phr.INTENSIFIERS) or
                                    _one_at(t, j + 1))
    if (t.at(j) in ("and", ",") and not t.match_any(j, lx.CONJUNCTIONS) or t.at(j) == "and") and not said_more:
        np2 = parse_np(t, j + 1, True)
        if np2 is None and (np1.plural or pred == "middle*") and not np1.pronoun:
            np2 = None                      # "the centre of the hall, between ...", "between the chairs and in front of"
        elif np2 is None:
            raise need
        else:
            d = ref_draft("between", np1, phrase=text)
            if np2.pronoun:
                d.pronoun2 = "it"
            else:
                d.anchor2 = np2.ref
            return [d], np2.end
    if np1.plural and not np1.pronoun:
        other = copy.deepcopy(np1.ref)          # "between the two beds in the ward": the room is said once, of
        np1.ref.relations = [r for r in np1.ref.relations  # the pair (split into its own clause by rewrite)
                             if not (r.predicate == "in" and r.anchor.head.split()[-1] in lx.ROOM_WORDS)]
        return [Draft("between", np1.ref, other, phrase=text)], j
    if pred == "middle*":
        if not np1.pronoun:
            np1.ref.part = next((w for w in ("middle", "centre", "center") if w in text.split()), "middle")
        if np1.pronoun or np1.ref.head.split()[-1] in lx.ROOM_WORDS:
            return [ref_draft("in", np1, phrase=text)], j
        return [ref_draft("near", np1, phrase=text)], j        # "the middle of the table": its middle
    raise need


def midpoint(t: Tokens, np: NounPhrase) -> tuple[list[Draft], int] | None:
    """ "the midpoint between A and B", "the middle of A and B", "the halfway point between ...": one between."""
    head = " ".join(w for w in np.ref.head.split() if w not in ("exact", "very", "precise"))
    if np.pronoun or np.viewer or head not in lx.MIDPOINT_NOUNS or np.ref.relations or \
            any(a not in ("exact", "very") for a in np.ref.attributes):
        return None
    ph = t.match_any(np.end, lx.PRED_PHRASES)
    if ph and lx.PRED_PHRASES[ph] == "between*":
        return between(t, "between*", np.end + len(ph), t.text(np.start, np.end + len(ph)))
    if t.at(np.end) == "of":
        return between(t, "middle*", np.end + 1, t.text(np.start, np.end + 1))
    return None
