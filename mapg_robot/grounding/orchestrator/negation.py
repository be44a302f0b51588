"""What the command says not to do, and alternatives: a negated constraint said beside a positive one is kept
in `ignored` ("wait by the trolley, but not in front of the screen", "the desk that is not by the window",
"not by the window, go to the desk"); a command whose only constraint is negated, and alternatives joined by
"or" ("the fridge or the sofa": two goals), are refused (unsupported)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.degrade import segment_end
from mapg_robot.grounding.orchestrator.drafts import Fail
from mapg_robot.grounding.orchestrator.numbers import parse_number
from mapg_robot.grounding.orchestrator.tokens import Tokens

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.reading import Reading

_PUNCT = {",", ";", ":", ".", "!", "?"}
_NOT_OK_AFTER = {"far", "more", "mind", "yours", "mine", "ours", "my", "your", "our", "from"}
_NOT_OK_BEFORE = {"do", "does", "did", "if", "can", "could", "will", "would", "should", "must", "might", "may"}


def _drop_negated_extras(p: "Reading") -> None:
    """ "wait by the trolley, but not in front of the screen", "go to the fridge, not the sofa": a negated
    constraint said after a positive one is kept in `ignored` (said in the answer), not obeyed and not refused;
    a command whose only constraint is negated is still refused (unsupported)."""
    t = p.t
    for k, w in enumerate(t.toks):
        if w == "not" and k < 2 and _negates_place(t, k) and _later_place(t, segment_end(t, k + 1)):
            e = segment_end(t, k + 1)               # "not by the window, go to the desk": the place said after
            p.ignored.append(t.text(k, e))
            p.t = Tokens(t.toks[e + (t.at(e) in (",", ";")):])
            _drop_negated_extras(p)
            return
        if w != "not" or k < 3:
            continue
        b = k - 1 if t.at(k - 1) in ("but", "and", ",", ";") else k
        while b > 0 and t.at(b - 1) in ("but", "and", ",", ";"):
            b -= 1
        rival = b == k and (t.at(k - 1) in ("one", "ones") or t.at(k - 1) in lx.NOUNS) and \
            t.at(k + 1) in ("the", "that", "this", "those", "these")
        if rival and t.at(k + 2) == t.at(k - 1) and t.at(k + 3) in ("the", "a", "an", ","):
            a = k - 1                           # "go to the office not the office, the study": said again, then
            while a > 0 and t.at(a - 1) not in ("the", "a", "an", "my", "your", "our"):   # the one meant
                a -= 1
            p.ignored.append(t.text(max(a - 1, 0), k + 3))
            p.t = Tokens(t.toks[:max(a - 1, 0)] + t.toks[k + 3 + (t.at(k + 3) == ","):])
            return
        # ^ "the grey one not the leather one", "the lamp not the one by the door": which one, said by its rival
        if b == k and t.at(k - 1) in ("is", "are", "was") and t.at(k - 2) in ("that", "which", "who") and k > 3:
            b = k - 2                           # "the desk that is not by the window": which one, not where
        if not rival and (b == k or not any(w2 in lx.NOUNS or w2.isalpha() and len(w2) > 3 for w2 in t.toks[:b])):
            continue
        if not rival and not _negates_place(t, k):
            continue
        e = segment_end(t, k + 1)
        p.ignored.append(t.text(k, e))
        p.t = Tokens(t.toks[:b] + t.toks[e:])
        _drop_negated_extras(p)
        return


def _later_place(t: Tokens, e: int) -> bool:
    return any(t.match_any(j, lx.PRED_PHRASES) or t[j] in lx.NAV_VERBS or t[j] in lx.NOUNS for j in range(e, len(t)))


def unsupported(p: "Reading") -> None:
    _drop_negated_extras(p)
    t = p.t
    for k, w in enumerate(t.toks):
        if w == "not" and not (t.at(k + 1) in _NOT_OK_AFTER or t.at(k - 1) in _NOT_OK_BEFORE
                               or t.at(k + 1) in ("too", "so", "very") and t.at(k + 2) in ("close", "near", "far")) and \
                _negates_place(t, k):
            raise Fail("negated constraints (with 'not') are not supported; say where the goal is instead", "not")
        if w in ("avoid", "except", "unless"):
            raise Fail(f"'{w}' constraints are not supported; say where the goal is instead", "not")
        if w == "or" and t.at(k + 1) not in ("so", "thereabouts", "something", "about", "around", "take") and not (
                parse_number(t, k + 1) and (parse_number(t, k - 1) or t.at(k - 1) in lx.UNITS)) and \
                t.at(k - 1) != "more":
            raise Fail("alternatives joined by 'or' are not supported; name one goal", "or")


def _negates_place(t: Tokens, k: int) -> bool:
    """Whether the "not" at k negates a place ("not near the stove", "not in the kitchen", "not 2 m from"): a
    predicate, a distance or a place verb follows before the clause ends. "if it's not too much trouble",
    "not a big deal" negate no place."""
    for j in range(k + 1, min(k + 5, len(t))):
        w = t[j]
        if w in _PUNCT:
            return False
        if t.match_any(j, lx.PRED_PHRASES) or parse_number(t, j) or lx.GERUNDS.get(w, w) in lx.NAV_VERBS or \
                w in lx.NOUNS:
            return True
    return False


