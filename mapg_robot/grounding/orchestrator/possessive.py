"""Possessive directions: "to the sofa's left", "to its left", "on my right", "to your left of the door", "the
patient's right side of the bed" -> (predicate, the noun phrase or None, what owns the direction, end)."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase, parse_np
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.wn_nouns import is_person


def possessive(t: Tokens, k: int) -> tuple[str, NounPhrase | None, str, int] | None:
    """ "to the sofa's left" / "to its left" / "on my right" -> (predicate, NP or None, kind, end)."""
    if t.at(k) in lx.POSSESSIVE_PREPS:
        k += 1
    w = t.at(k)
    if w in lx.POSSESSIVE_PRONOUNS or w in lx.VIEWER_POSSESSIVES:
        d = t.match_any(k + 1, lx.POSSESSIVE_DIRS)
        of = parse_np(t, k + 2 + len(d), True) if d and w in lx.VIEWER_POSSESSIVES and \
            t.at(k + 1 + len(d)) in ("of", "from") else None
        if of is not None and not of.pronoun and not of.viewer:   # "to your left of the door"
            return lx.POSSESSIVE_DIRS[d], of, "relative_np", of.end
        if d:
            return lx.POSSESSIVE_DIRS[d], None, ("pronoun:" + w if w in lx.POSSESSIVE_PRONOUNS else "viewer"), \
                k + 1 + len(d)
        return None
    np = parse_np(t, k, allow_relations=False)
    if np and not np.pronoun and t.at(np.end) == "'s":
        d = t.match_any(np.end + 1, lx.POSSESSIVE_DIRS)
        of = parse_np(t, np.end + 2 + len(d), True) if d and t.at(np.end + 1 + len(d)) == "of" else None
        if of is not None and not of.pronoun and not of.viewer and (np.viewer or is_person(np.ref.head)):
            return lx.POSSESSIVE_DIRS[d], of, "relative_np" if np.viewer else "intrinsic_np", of.end
        if d:                                 # ^ "the patient's right side of the bed": the bed's own right
            return lx.POSSESSIVE_DIRS[d], np, "viewer" if np.viewer else "np", np.end + 1 + len(d)
    return None
