"""Which words belong to a noun phrase: where one ends (`is_boundary`: a predicate, a distance, a function or
speech word, a participle before a preposition "the piano viewed from", "the chair after the door"), which
words can be in one (`is_content`), and singular forms of head nouns."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.numbers import Metric, is_digits, parse_metric, parse_number
from mapg_robot.grounding.orchestrator.tokens import Tokens

_STOP_WORDS = phr.STOP_WORDS
_NOUN_HOMOGRAPHS = {"till"}     # a function word that is also a noun ("the till")


def singular(word: str) -> str:
    if word in lx.IRREGULAR_PLURALS:
        return lx.IRREGULAR_PLURALS[word]
    if word in lx.NO_SINGULAR or len(word) <= 3 or not word.endswith("s") or word.endswith(("ss", "us", "is")):
        return word
    if word.endswith("ies") and len(word) > 4:
        return word[:-3] + "y"
    if word.endswith(("ches", "shes", "xes", "zzes", "sses")):
        return word[:-2]
    return word[:-1]


def is_content(t: Tokens, k: int) -> bool:
    """A word that can be part of a noun phrase (not a function word, unit, number or punctuation)."""
    w = t.at(k)
    if w == "robot" and t.at(k + 1) not in ("robot", None) and is_content(t, k + 1):
        return True                             # "the robot arm", "the robot station": a thing, not the addressee
    return bool(w) and _word(w) and w not in _STOP_WORDS and w not in lx.FILLERS_1 and w not in lx.UNITS \
        and w not in lx.NUMBER_WORDS and w not in lx.VIEWER_POSSESSIVES  # type: ignore[operator]


def _word(w: str) -> bool:
    """Letters, or a hyphenated compound with a particle that normalize.py kept whole ("sign-in", "walk-in")."""
    return w.isalpha() or "-" in w and w.replace("-", "").isalpha()


PRENOMINAL = {"back", "front", "top", "bottom", "north", "south", "east", "west", "left", "right", "side"}


_PARTICIPLE_PREPS = {"from", "by", "at", "in", "on", "to", "towards", "toward", "with", "near", "next", "against", "under",
                     "behind", "beside", "inside", "into", "onto", "along", "up", "down", "over"}


def is_boundary(t: Tokens, k: int, seen_noun: bool) -> bool:
    w = t[k]
    if is_digits(w) or w in lx.NUMBER_WORDS:
        if _seat_after_number(t, k) or w == "one" and k > 0 and not is_content(t, k + 1) and not distance_at(t, k) and \
                (t.at(k + 1) not in lx.UNITS or t.at(k + 1) == "in" and (t.at(k + 2) in lx.DETERMINERS or
                                                                          t.at(k + 2) in lx.ORDINALS)):                # "the white one", not "a point one yard ..."
            return False
        got = parse_number(t, k)
        return not (got and is_content(t, got[1]))          # "the two chairs": a count
    if not _word(w):
        return True
    if metric_at(t, k) or seen_noun and w in ("half", "quarter") and distance_at(t, k):
        return True                                         # "a point maybe 250 cm left of", "the point half a metre"
    if w == "of":
        return not any(t.starts(k - 1, c) or t.starts(k - 2, c) or t.starts(k, c[1:]) and singular(t.at(k - 1) or "")
                       == c[0] for c in lx.OF_COMPOUNDS)
    if w == "and":
        return not (t.at(k - 1) in lx.COLOURS and t.at(k + 1) in lx.COLOURS)
    if not seen_noun and (w in lx.ATTRIBUTES or w in lx.POSITIONAL_ATTRS or w in PRENOMINAL) and \
            is_content(t, k + 1) and t.at(k + 1) not in ("side", "hand", "shaped"):
        return False
    if w in _NOUN_HOMOGRAPHS and t.at(k - 1) in lx.DETERMINERS or w == "next" and t.at(k - 1) in lx.DETERMINERS \
            and is_content(t, k + 1):
        return False                              # "by the till", "the next room": after a determiner
    if seen_noun and w in ("walk", "go", "move", "drive", "head", "come", "roll") and \
            (distance_at(t, k + 1) or metric_at(t, k + 1) or t.match_any(k + 1, lx.PRED_PHRASES)):
        return True                               # "from the elevators walk about five metres" (no comma)
    if seen_noun and w in ("how", "as") and t.at(k + 1) in ("i", "you", "we", "it"):
        return True                               # "left from desk how I see it from here" (no comma)
    if not seen_noun and w in ("nearest", "closest") and t.at(k - 1) in ("to", "is", "at", "by") and \
            is_content(t, k + 1) and t.at(k + 1) not in lx.DETERMINERS and not t.match_any(k + 1, lx.PRED_PHRASES):
        return False                              # "go to nearest seating": the article dropped
    if w in _STOP_WORDS or w in lx.FILLERS_1 or w in lx.VIEWER_POSSESSIVES or w in phr.SPEECH_TAILS:  # type: ignore[operator]
        return not (w == "robot" and is_content(t, k))      # ("the robot arm": a thing named by the word)
    if seen_noun and w in lx.ORDINALS and t.at(k + 1) in ("from", "counting"):
        return True                               # "the chair second from the door"
    if seen_noun and w in ("after", "before", "counting", "starting"):
        return True                               # "the second chair after the door"
    if seen_noun and w in ("only", "itself", "themselves", "alone", "too", "please", "instead", "anyway", "though"):
        return True                               # "go to the sofa only", "near the door itself"
    if w == "round" and (t.at(k - 1) in lx.DETERMINERS or t.at(k - 1) in lx.ATTRIBUTES) and (
            t.at(k + 1) in ("one", "ones") or t.at(k + 1) in lx.NOUNS):
        return False                              # "the big round one", "a round table": an adjective
    if t.match_any(k, lx.PRED_PHRASES) or t.match_any(k, lx.BARE_DIRECTIONS):
        return True
    if seen_noun and (len(w) > 4 or w == "used") and w.endswith(("ed", "ing")) and w not in lx.NOUNS and \
            (t.at(k + 1) in _PARTICIPLE_PREPS or t.match_any(k + 1, lx.PRED_PHRASES)):
        return True                               # "the piano viewed from", "the desk counting from the door"
    if t.match_any(k, lx.RELATIVE_CUES) or t.match_any(k, lx.INTRINSIC_FIXED):
        return True
    return w.endswith("ly") and len(w) > 4 and w not in lx.NOUNS


def distance_at(t: Tokens, k: int) -> bool:
    """A distance with a unit starts at k ("three and a half meters", "half a metre")."""
    m = parse_metric(t, k)
    return isinstance(m, Metric) and m.value_m is not None


def metric_at(t: Tokens, k: int) -> bool:
    """A hedged or exact distance starts at k ("maybe 2 m", "at a distance of 4 feet")."""
    if not (t.match_any(k, lx.HEDGES_BEFORE) or t.match_any(k, lx.EXACT_BEFORE)):
        return False
    m = parse_metric(t, k)
    return isinstance(m, Metric) and m.value_m is not None


def _seat_after_number(t: Tokens, k: int) -> bool:
    got = parse_number(t, k)
    return bool(got) and t.at(got[1]) in lx.SEAT_WORDS


#: Words that may follow a label number of a noun ("bed 4 and ...", "bay four until the lorry is parked").
_AFTER_LABEL = {"and", "in", "on", "at", "by", "until", "till", "while", "before", "so", "because", "when"}
