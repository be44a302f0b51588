"""Word classes shared by the token pre-passes (degrade.py, corrections.py, word_order.py, errand.py): punctuation,
determiners, direction words, the verbs the parser knows, and what a run of words starts with (`_kind`: a
predicate, a distance, a noun phrase, an ordinal, a verb or a noun). One module below both degrade.py and
corrections.py, so that neither imports the other."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.numbers import is_digits
from mapg_robot.grounding.orchestrator.tokens import Tokens

PUNCT = {",", ";", ":", ".", "!", "?"}
SENTENCE_END = {".", "!", "?", ";"}
_DETS = {"the", "a", "an", "this", "that", "my", "your", "our", "its", "his", "her", "their"}
_NP_LEFT = _DETS | {"to", "at", "near", "by", "of", "from", "behind", "in", "on", "next", "beside", "into", "under",
                    "is", "towards", "toward", "between", "and"}
_DIRECTION_WORDS = {"left", "right", "front", "behind", "back", "north", "south", "east", "west", "above", "below",
                    "under", "over", "near", "next", "beside", "between", "towards", "toward", "away", "in", "on",
                    "by", "at", "opposite", "closer", "close", "inside", "outside"}


def _verb(w: str | None) -> bool:
    v = lx.GERUNDS.get(w or "", w)
    return v in lx.NAV_VERBS or v in lx.THEME_VERBS


def _kind(t: Tokens, k: int) -> str | None:
    """What the corrected words start with: a predicate, a distance, a noun phrase or a verb."""
    w = t.at(k)
    if w is None:
        return None
    if t.match_any(k, lx.PRED_PHRASES) or t.match_any(k, lx.BARE_DIRECTIONS) or w in _DIRECTION_WORDS:
        return "pred"
    if is_digits(w) or w in lx.NUMBER_WORDS or t.match_any(k, lx.VAGUE_QUANTITIES) or w in ("half", "a") and \
            t.at(k + 1) in lx.UNITS:
        return "metric"
    if w in _DETS:
        return "np"
    if w in lx.ORDINALS:
        return "ordinal"                        # "the second no the third shelf", "on second no third shelf"
    if _verb(w):
        return "verb"
    if w in lx.NOUNS or w in lx.ROOM_WORDS:
        return "noun"                           # "go to kitchen actually dining room" (no article)
    if w.isalpha() and w not in lx.PRED_PHRASES_WORDS:
        from mapg_robot.grounding.orchestrator.noun_phrase import parse_np

        np = parse_np(t, k, False)
        if np is not None and np.known and not np.pronoun and not np.viewer:
            return "noun"
    return None
