"""Embedded questions: a question about what is somewhere, asked inside a request ("find out which object is
next to the sink", "go and see what's on the shelf", "let me know what is behind the door", "have a look at
what is under the bed", "check if there is anything on the chair"). The words before "what"/"which" (or "if
there is anything") are a frame of verbs, pronouns and particles only (no place, no object), and after it an
optional kind of thing, a copula and a spatial clause follow: the question is the command, read from the
wh-word on.
"""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.spelling import verb_lemmas

_FRAME = {"me", "us", "you", "i", "we", "out", "and", "please", "can", "could", "would", "will", "to", "a", "quick",
          "have", "look", "let", "know", "just", "then", "now", "want", "like", "d", "go", "come", "over", "round",
          "around", "if", "whether", "for", "kindly", "also", "up"}
_COPULAS = {"is", "are", "'s", "sits", "sitting", "stands", "standing", "lies", "lying", "there"}
_MAX_FRAME = 8


def _frame_word(t, k: int) -> bool:
    w = t[k]
    if w in _FRAME or w in lx.NAV_VERBS:
        return True
    if w == "at":                                    # "have a look at what is ..."
        return t.at(k + 1) in ("what", "which")
    return w.isalpha() and w in verb_lemmas() and w not in lx.NOUNS and not t.match_any(k, lx.PRED_PHRASES)


def embedded_question(t, i: int, clause_starts) -> int | None:
    """Where the wh-word of a question embedded in a request starts (see the module doc), else None.
    `clause_starts(k)`: does a spatial clause start at k."""
    for k in range(i + 1, min(i + _MAX_FRAME + 1, len(t))):
        if t[k] in ("if", "whether") and t.at(k + 1) == "there" and t.at(k + 2) in ("is", "are") and \
                t.at(k + 3) in ("anything", "something", "any"):
            return k                                # "can you check if there's something under the bed"
        if t[k] in ("what", "which"):
            if t[k - 1] == "to" and t.at(k - 2) != "want":     # ("go to what is ...": a place)
                return None
            j = k + 1
            while t.at(j) in lx.TARGET_NOUNS or t.at(j) in ("the", "one", "exactly"):
                j += 1
            while t.at(j) in _COPULAS:
                j += 1
            return k if j > k + 1 and t.at(j - 1) in _COPULAS and clause_starts(j) else None
        if not _frame_word(t, k):
            return None
    return None
