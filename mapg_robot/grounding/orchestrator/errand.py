"""Token pre-passes for long errands and non-native imperatives (issue 12): what a careful reader does
before reading the clauses of "first go to the kitchen, then wait by the fridge and after that come back".

- sequence markers between the steps of one errand ("first", "then", "next", "after that", "afterwards",
  "finally", "to start with", "the pantry first") are dropped: the steps are the constraints of one goal,
  in the order said; a bare noun phrase after one is a destination with its verb left out ("go to the
  office, then the meeting room" -> "..., go to the meeting room");
- an arrival clause that points back ("once you're there", "when you get there", "once there") is cut;
- a return leg after the goal ("then come back (to me)", "and return here", ", then head back") is cut
  (kept in `ignored`); alone ("come back here") it is the goal, "come to me";
- a route before a goal in one segment ("go down the corridor to the lab", "go through the doors into the
  gym") keeps the goal ("go to the lab"); the way is kept in `ignored`;
- a subject before an imperative ("you go in kitchen and you wait near fridge", "you must go") is dropped;
- a storey ("on the second floor", "on level 2", "upstairs") names no place on a floor map: cut.
Each pass is one scan over the tokens (linear in the text)."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.word_classes import PUNCT, _verb
from mapg_robot.grounding.orchestrator.numbers import is_digits
from mapg_robot.grounding.orchestrator.tokens import Tokens

_SEQ = lx._p("first", "firstly", "first of all", "to start with", "to begin with", "then", "next", "after that",
             "afterwards", "afterward", "after this", "finally", "lastly", "and then", "then after that",
             "after that then", "once done", "when done", "when you are done", "once you are done", "and after that",
             "and afterwards", "and finally", "and next", "and lastly", "and also", "also", "after", "and after")
_JOIN = {"and", "then", "so", "but"}
_ARRIVAL = lx._p("once you are there", "when you are there", "when you get there", "once you get there",
                 "once there", "when there", "after you get there", "as soon as you get there", "when you arrive",
                 "once you arrive", "when you arrive there", "once you arrive there", "when you reach it",
                 "once you reach it", "when you are in there", "once you are in there", "once inside", "once in there")
_RETURN_VERBS = {"come", "go", "head", "get", "walk", "drive", "run", "roll", "hurry", "hurry", "make", "turn"}
_RETURN_TO = lx._p("to me", "to us", "here", "over here", "to where i am", "to where we are", "to where you started",
                   "to the start", "to your base", "to base", "to your dock", "to the dock", "home", "to your spot",
                   "to your charger", "to the charger", "again", "to me again", "straight back", "right away",
                   "afterwards", "after", "later", "with it", "with them")
_ROUTE_PREPS = {"down", "along", "through", "across", "past", "up", "via", "round", "around", "thru", "over"}
_GOAL_PREPS = {"to", "into", "onto", "towards", "toward"}
_YOU_MODALS = lx._p("must", "should", "can", "will", "need to", "have to", "must to", "please", "now", "then",
                    "just", "should to", "can to", "will to", "need", "go and")
_STOREY_ADJ = {"ground", "top", "upper", "lower", "same", "next", "basement", "main", "bottom", "this", "our", "my",
               "your", "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth", "tenth"}
_STOREYS = {"floor", "level", "storey", "story"}
_PARTS_ONLY = {"end", "far end", "top", "bottom", "back", "front", "corner", "side", "middle", "centre", "center"}


def _boundary(out: list[str]) -> bool:
    """What comes next starts a segment: the text's start, after punctuation or after a joiner ("and")."""
    return not out or out[-1] in PUNCT or out[-1] in _JOIN


def _storey(t: Tokens, k: int) -> int | None:
    """The end of "on the second floor", "on floor 3", "on level two", "on the 4th floor" at k, else None."""
    if t.at(k) not in ("on", "at"):
        return None
    j = k + 1
    if t.at(j) in ("the", "our", "my", "your", "this", "that"):
        j += 1
    if t.at(j) in _STOREYS and (is_digits(t.at(j + 1) or "") or t.at(j + 1) in lx.NUMBER_WORDS):
        return j + 2                                    # "on floor 3", "on level two"
    w = t.at(j) or ""
    adj = w in _STOREY_ADJ or w in lx.ORDINALS or w[:-2].isdigit() and w[-2:] in ("st", "nd", "rd", "th")
    if adj and t.at(j + 1) in _STOREYS and t.at(j + 2) != "of":
        return j + 2
    if t.at(j - 1) in ("our", "my", "your", "this") and t.at(j) in _STOREYS:
        return j + 1                                    # "on our floor"
    return None


_TIME_UNITS = {"minute", "minutes", "min", "mins", "second", "seconds", "sec", "secs", "hour", "hours", "hr", "hrs",
               "moment", "moments"}


def _duration(t: Tokens, k: int) -> int | None:
    """The end of a duration at k ("2 minutes", "for about ten minutes", "for a couple of minutes"), else None."""
    j = k + (t.at(k) in ("for", "in", "within", "after"))
    j += t.at(j) in ("about", "around", "roughly", "maybe", "another", "just")
    if t.at(j) in ("a", "an", "one", "few", "several", "couple") or is_digits(t.at(j) or "") or t.at(j) in lx.NUMBER_WORDS:
        j += 1
        while t.at(j) in ("few", "couple", "of", "more", "or", "two", "and", "a", "half"):
            j += 1
        if t.at(j) in _TIME_UNITS and (j > k + 1 and t.at(k) in ("for", "in", "within", "after") or
                                       t.at(j) not in ("second", "moment")):
            return j + 1
    return None


def _return_leg(t: Tokens, k: int) -> int | None:
    """The end of "come back (to me)", "return (here)", "head back" at k when nothing else follows it."""
    w = t.at(k)
    if w == "return" or w == "come" and t.at(k + 1) == "home":
        j = k + 1 + (w == "come")
    elif w in _RETURN_VERBS and t.at(k + 1) == "back":
        j = k + 2
    else:
        return None
    while True:
        r = t.match_any(j, _RETURN_TO)
        if not r:
            break
        j += len(r)
    return j if t.at(j) is None or t.at(j) in PUNCT or t.at(j) in _JOIN else None


_LEADS = lx._p("the thing is", "the problem is", "the issue is", "the plan is", "the idea is", "the point is",
               "here is the thing", "here is what i need", "here is the plan", "what i need is", "so the plan is",
               "the deal is", "here is the deal", "long story short", "in short")
_WAIT_VERBS = {"wait", "waiting", "stay", "hang", "look", "looking", "stand", "watch"}


def _person_for(t: Tokens, k: int) -> int | None:
    """The end of "for the porter", "for my mum", "for the guests" at k (a person waited for), else None."""
    from mapg_robot.grounding.orchestrator.noun_phrase import parse_np
    from mapg_robot.grounding.orchestrator.wn_nouns import is_person

    np = parse_np(t, k + 1, allow_relations=False)
    if np is None or np.viewer or np.pronoun not in (None, "him", "her", "them"):
        return None
    if np.pronoun is None and not is_person(np.ref.head.split()[-1]):
        return None
    return np.end


def _route_goal(t: Tokens, k: int) -> int | None:
    """Where the goal starts in "go down the corridor to the lab" (k at the route preposition), else None."""
    from mapg_robot.grounding.orchestrator.noun_phrase import parse_np

    if t.at(k) not in _ROUTE_PREPS or t.at(k + 1) not in ("the", "a", "this", "that", "these", "those"):
        return None
    np = parse_np(t, k + 1, allow_relations=False)
    while np is not None and not np.pronoun and not np.viewer and t.at(np.end) in _ROUTE_PREPS and \
            t.at(np.end + 1) in ("the", "a", "this", "that", "these", "those"):
        np = parse_np(t, np.end + 1, allow_relations=False)   # "through the living room past the aquarium into"
    if np is None or np.pronoun or np.viewer or t.at(np.end) not in _GOAL_PREPS:
        return None
    goal = parse_np(t, np.end + 1, allow_relations=False)
    if goal is None or goal.pronoun or goal.viewer or goal.ref.head in _PARTS_ONLY:
        return None                                     # "down the corridor to the end": the end of it
    return np.end


_DETS = {"the", "a", "an", "my", "your", "our", "his", "her", "their"}


def _bare_np(t: Tokens, k: int) -> bool:
    """From k to the next punctuation, joiner or end there is no verb and no preposition: a bare noun phrase."""
    while t.at(k) is not None and t.at(k) not in PUNCT and t.at(k) not in _JOIN:
        if _verb(t.at(k)) or t.match_any(k, lx.PRED_PHRASES) or t.at(k) in ("is", "are", "was"):
            return False
        k += 1
    return True


def errand_steps(toks: list[str]) -> tuple[list[str], list[str], bool]:
    """Tokens with sequence markers, arrival and return clauses, routes before a goal, subjects before
    imperatives and storeys cut; the cut text worth saying; and whether a sequence marker was said."""
    t = Tokens(toks)
    out: list[str] = []
    cut: list[str] = []
    k, n = 0, len(toks)
    said = False                                        # a clause with content came before
    sequenced = False
    while k < n:
        w = toks[k]
        at_start = _boundary(out)
        if at_start or w in _JOIN:
            s = t.match_any(k, _SEQ)
            if s and (s != ("also",) or _verb(t.at(k + 1))):
                e = k + len(s)
                while t.at(e) == ",":
                    e += 1
                nxt = t.at(e)
                if s[-1] == "next" and nxt == "to":
                    pass                                # "next to the sofa"
                elif s == ("after",) or s == ("and", "after"):
                    you = bool(out) and nxt == "you" and _verb(t.at(e + 1)) and bool(t.match_any(e + 2, lx.PRED_PHRASES))
                    # ^ "go to kitchen and after you stand near the oven" (non-native "then")
                    if _verb(nxt) or nxt == "to" or you:    # "go to fridge and after to sink" (non-native)
                        out += ["and"] if s[0] == "and" or not at_start else []
                        sequenced, k = True, e + you
                        continue
                elif nxt in _DETS and _bare_np(t, e) and any(x in _GOAL_PREPS for x in out):
                    out += (["and"] if s[0] == "and" or not at_start else []) + ["go", "to"]
                    sequenced, k = True, e              # "go to the office, then the meeting room, ...": "go to" it
                    continue
                elif nxt is None or nxt in PUNCT or _verb(nxt) or nxt in ("you", "to", "into", "please", "i", "we",
                                                                        "could", "can", "would", "once", "when") or \
                        nxt in ("down", "up", "over", "back", "across", "round", "along") and t.at(e + 1) == "to":
                    if s[0] == "and" or not at_start:   # "and then wait", "the sofa then wait": a joiner stays
                        out.append("and")
                    sequenced = sequenced or s not in (("and", "also"), ("also",))
                    k = e
                    continue
        if at_start or w in _JOIN:
            a = t.match_any(k + (w in _JOIN), _ARRIVAL)
            if a:
                e = k + (w in _JOIN) + len(a)
                if w in _JOIN:
                    out.append(w)
                while t.at(e) == ",":
                    e += 1
                k = e
                continue
        if w == "first" and out and out[-1].isalpha() and out[-1] not in ("the", "my", "your") and (
                t.at(k + 1) is None or t.at(k + 1) in PUNCT or t.at(k + 1) in _JOIN):
            k += 1                                      # "go to the pantry first, then ..."
            continue
        if said and (at_start or w in _JOIN):
            j = k + (w in _JOIN)
            j += t.match_any(j, _SEQ) is not None and len(t.match_any(j, _SEQ) or ())
            e = _return_leg(t, j)
            if e is not None:
                cut.append(t.text(j, e))
                while out and (out[-1] in PUNCT or out[-1] in _JOIN):
                    out.pop()
                k = e
                continue
        lead = t.match_any(k, _LEADS) if at_start else None
        if lead and (t.at(k + len(lead)) in PUNCT or t.at(k + len(lead)) == "that"):
            k += len(lead) + 1                          # "the thing is, the printer is jammed, so ..."
            continue
        asked = out[-2:] in (["could", "you"], ["can", "you"], ["would", "you"], ["will", "you"]) or \
            out[-3:-1] in (["could", "you"], ["can", "you"]) and out[-1] == "please"
        if (at_start or asked) and w in ("start", "starting", "begin", "beginning") and t.at(k + 1) in ("at", "from") and \
                t.at(k + 2) in ("the", "a", "my", "this", "that", "your", "our"):
            if asked:                                   # "could you start at the sink and go ...": "from ..., could you go"
                del out[-2 - (out[-1] == "please"):]
            out.append("from")                          # "start at the sink and go 2 m towards the oven"
            j = k + 2
            while j < n and toks[j] not in PUNCT and toks[j] != "and":
                out.append(toks[j])
                j += 1
            if t.at(j) == "and":
                out.append(",")
                j += 1
            k = j
            continue
        if at_start and w in ("can", "could", "would", "will") and _verb(t.at(k + 1)) and t.at(k + 1) != "be":
            k += 1                                      # "can go to fridge?" (no subject)
            continue
        if at_start and w == "there" and _verb(t.at(k + 1)) and out:
            k += 1                                      # "go to the fridge, there stop 1 meter before"
            continue
        if at_start and w == "there" and t.at(k + 1) == "you" and _verb(t.at(k + 2)) and out:
            k += 1                                      # "go to kitchen, there you stand near window"
            continue
        if w == "you" and (at_start or out[-1:] == ["robot"]):
            m = t.match_any(k + 1, _YOU_MODALS)
            j = k + 1 + (len(m) if m else 0)
            if _verb(t.at(j)) and t.at(j + 1) not in ("'s", "is", "are") and not (
                    t.at(j) in ("get", "be", "feel") and t.at(j + 1) in ("too", "so", "very", "really", "all")):
                # ^ ("You'll get too hot.": a warning, context.statement)
                if out and out[-1] == "robot":
                    out.pop()
                k = j                                   # "you go in kitchen", "and you wait near fridge"
                continue
        if w == "for" and out and out[-1] in _WAIT_VERBS:
            e = _person_for(t, k)
            if e is not None:                           # "wait for the porter there": whom, not where
                cut.append(t.text(k, e))
                k = e
                continue
        if w in ("upstairs", "downstairs") and out and out[-1].isalpha() and not _verb(out[-1]) and \
                out[-1] not in ("the", "to", "go"):
            cut.append(w)                               # "the meeting room upstairs"
            k += 1
            continue
        d_end = _duration(t, k)
        if d_end is not None:
            cut.append(t.text(k, d_end))                # "wait 2 minutes by the door", "for about ten minutes"
            k = d_end
            continue
        s_end = _storey(t, k)
        if s_end is not None and out and out[-1] not in ("is", "what", "which", "anything", "something"):
            cut.append(t.text(k, s_end))
            k = s_end
            continue
        if out and _verb(out[-1]):
            g = _route_goal(t, k)
            if g is not None:
                cut.append(t.text(k, g))
                k = g
                continue
        if w == "facing" and out[-2:] == ["the", "side"]:
            out.append("by")                            # "on the side facing the reception": the side by it
            k += 1
            continue
        if w.isalpha() and w not in _JOIN and w not in lx.NAV_VERBS:
            said = True
        out.append(w)
        k += 1
    return out, cut, sequenced


def lone_return(toks: list[str]) -> list[str]:
    """ "come back (here / to me)" as the whole command: come to the speaker."""
    t = Tokens(toks)
    k = 0
    while t.at(k) in ("please", "now", "ok", "okay", "robot", ","):
        k += 1
    e = _return_leg(t, k)
    if e is None or any(w not in PUNCT and w not in ("please", "now") for w in toks[e:]):
        return toks
    return toks[:k] + ["come", "to", "me"] + toks[e:]
