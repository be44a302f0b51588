"""A clause segmenter for long commands: which parts of the text ask for something and which only tell.

People put the request among asides: "The plumber is coming at noon, so wait by the boiler", "My grandson
left his bag somewhere, could you check near the shoe rack?", "OK listen, after lunch I need you to go to
the conference room". The text is cut at punctuation and at "so" / "and" / "but" before a new request;
each segment is a *command* (an imperative, a polite or want-you request, a where/what question), a
*statement* (a subject and a finite verb: "the kids are asleep"), *discourse* ("ok", "listen", "right")
or a *continuation* of the clause before it ("about a metre from the door"). When some segment is a
command, statements and discourse are dropped (kept in `ignored`), continuations stay.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.clauses import Referent
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.sentence_kinds import _DISCOURSE, _LEAD, _MODALS, _finite, _imperative, command_at, \
    statement
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.wn_nouns import lexicalized

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.parser import _Parser

_PUNCT = {",", ";", ":", ".", "!", "?"}
_JOINERS = {"so", "and", "but", "then"}
_TIME_LEAD = {"after", "before", "later", "tomorrow", "tonight", "today", "once", "first", "afterwards", "until"}


def time_prefix(t: Tokens, a: int, b: int) -> int | None:
    """Where the request starts in "after lunch I need you to go ...", "tomorrow morning, go ...", "in five
    minutes go ...": a short time adverbial naming no object, then a request."""
    w = t.at(a)
    timed = w in _TIME_LEAD or w in ("at", "in") and (t.at(a + 1) or "").isdigit() or \
        w in ("at", "in") and (t.at(a + 1) in lx.NUMBER_WORDS or t.at(a + 1) in ("a", "an", "noon", "midnight", "half"))
    if not timed:
        return None
    for j in range(a + 1, min(b, a + 5)):
        w2 = t.at(j) or ""
        if w2 in lx.NOUNS or w2 in lx.ROOM_WORDS or t.match_any(j, lx.PRED_PHRASES) and w2 not in ("at", "in"):
            return None
        if command_at(t, j) and t.at(j) not in _LEAD:
            return j
    return None


_ROUTE_VERBS = {"follow", "cross", "exit", "leave", "take", "climb", "descend", "pass", "use", "ride", "board"}
_ROUTE_NOUNS = {"lift", "lifts", "elevator", "elevators", "stairs", "stair", "staircase", "stairway", "escalator",
                "ramp", "corridor", "hallway", "hall", "path", "exit", "turn", "way", "route", "passage", "tunnel",
                "bridge", "walkway", "steps", "floor", "left", "right"}
_ROUTE_PREPS = {"through", "up", "down", "along", "across", "out", "past", "round", "around", "via", "over"}


def route(t: Tokens, a: int, b: int) -> bool:
    """A segment that says the way, not the goal: "follow the corridor", "cross the lobby", "exit the lift",
    "go up the stairs", "go through the double doors", "turn left" (dropped when a request follows)."""
    k = a
    while t.at(k) in _LEAD:
        k += 1
    w = lx.GERUNDS.get(t.at(k) or "", t.at(k))
    if w in ("through", "via", "past", "along", "across") and t.at(k + 1) in ("the", "a", "this"):
        return not any(x.isdigit() for x in t.toks[k:b])    # ", through the gowning area, and wait ..."
    if w == "turn":
        return t.at(k + 1) in ("left", "right", "around", "round", "back") and b - k <= 3
    if w in ("take", "bring") and {"to", "into", "onto"} & set(t.toks[k + 2:b]) and not _ROUTE_NOUNS & set(t.toks[k + 1:b]):
        return False                            # "take the box to the third shelf": a thing carried to the goal
    if w in _ROUTE_VERBS:
        return t.at(k + 1) in ("the", "a", "this", "that", "these", "those") and not t.match_any(k + 1, lx.PRED_PHRASES)
    if w in lx.NAV_VERBS and t.at(k + 1) in _ROUTE_PREPS and t.at(k + 2) in ("the", "a", "of", "this") and \
            w not in ("stay", "keep", "remain", "wait", "stand", "stop", "park", "be"):   # "stay out of the spotlight"
        return not any(t.match_any(j, lx.PRED_PHRASES) and t[j] not in _ROUTE_PREPS and t[j] != "of"
                       for j in range(k + 2, b)) and not any(w2.isdigit() for w2 in t.toks[k:b])
    return False


def _discourse(seg: list[str]) -> bool:
    return bool(seg) and all(w in _DISCOURSE for w in seg)


def segments(t: Tokens) -> list[tuple[int, int, int | None]]:
    """(start, end, separator index or None) of each segment; a separator is a punctuation token or a
    "so"/"and"/"but"/"then" before a request."""
    out: list[tuple[int, int, int | None]] = []
    s, sep = 0, None
    for k, w in enumerate(t.toks):
        cut = w in _PUNCT or w in _JOINERS and k > s and command_at(t, k + 1)
        asks = w in _MODALS and t.at(k + 1) == "you" or w == "please" and _imperative(t.at(k + 1))
        # ^ "... by the sofa can you go there", "it's my first time here please wait by ..."
        if not cut and k - s >= 3 and t.at(k - 1) not in _PUNCT and (_imperative(w) or asks) and w not in lx.GERUNDS and \
                t.at(k - 1) not in ("to", "and", "you", "please", "just", "then", "so", "is", "are", "am", "was",
                                    "were", "be", "been", "being", "has", "have", "had", "got", "get", "will", "would", "can",
                                    "could", "should", "must", "the", "a", "an", "my", "your", "his", "her", "our",
                                    "their", "its", "this", "that") and not _finite(t[k - 1]) and \
                command_at(t, k) and statement(t.toks[s:k]) and not lexicalized(f"{t[k - 1]} {w}"):   # "car park"
            out.append((s, k, sep))             # unpunctuated speech: "i am in the garage come to the bench"
            s, sep = k, None
            continue
        if cut:
            out.append((s, k, sep))
            s, sep = k + 1, k
    out.append((s, len(t), sep))
    return [x for x in out if x[1] > x[0]]


def drop_context(p: "_Parser") -> None:
    """Keep the request; statements and discourse around it go to `ignored` (only when a request exists)."""
    t = p.t
    segs = segments(t)
    if len(segs) < 2 and time_prefix(t, 0, len(t)) is None:
        return
    kinds = []
    for n, (a, b, sep) in enumerate(segs):
        j = time_prefix(t, a, b)
        if j is not None:
            p._ignore(a, j)
            segs[n] = (a, b, sep) = (j, b, sep)
        seg = t.toks[a:b]
        if route(t, a, b) and n < len(segs) - 1:
            kinds.append("route")
        elif command_at(t, a):
            kinds.append("command")
        elif _discourse(seg):
            kinds.append("discourse")
        elif statement(seg):
            kinds.append("statement")
        elif n == 0 and len(segs) > 1 and _purpose(seg):
            kinds.append("statement")           # "For the stocktake, go to ...": what it is for
        elif kinds and kinds[-1] == "statement" and (seg[0] in ("the", "a") or seg[:1] == ["not"] and
                                                     seg[1:2] in (["the"], ["a"], ["that"])) and "one" in seg[1:5]:
            kinds.append("statement")           # "The printer is jammed, the one by the window, so ...": more
        else:                                   # of the aside, not a place of the request
            kinds.append("other")
    if "command" not in kinds or not {"statement", "discourse", "route"} & set(kinds) and \
            all(x[0] == y[0] for x, y in zip(segs, segments(t))):
        return
    keep: list[str] = []
    for (a, b, sep), kind in zip(segs, kinds):
        if kind in ("statement", "discourse", "route"):
            if kind == "statement" and not keep and p.context_room is None:
                p.context_room = _room_in(t, a, b)
            if kind != "discourse":
                p._ignore(a, b)
            continue
        if keep and sep is not None:
            keep.append(t[sep])
        elif keep:
            keep.append(",")
        keep += t.toks[a:b]
    while keep and keep[0] in _JOINERS | _PUNCT:
        keep.pop(0)                             # "..., so could you wait": the joiner went with the aside
    if keep:
        p.t = Tokens(keep)


def _purpose(seg: list[str]) -> bool:
    """ "for the stocktake", "for the photo": a short lead naming what the request is for (not a viewpoint: "for
    someone sitting on the sofa", "for the patient")."""
    from mapg_robot.grounding.orchestrator.wn_nouns import is_person

    return seg[0] == "for" and seg[1:2] in (["the"], ["a"], ["my"], ["our"]) and len(seg) <= 5 and \
        not any(w in phr.VIEW_POSTURES or is_person(w) or w in lx.PRED_PHRASES_WORDS for w in seg[2:])


def _room_in(t: Tokens, a: int, b: int) -> "object | None":
    """The room an aside before the request places things in ("Mum is resting in the lounge", "I am in the
    garage", "the party is in the hall"): the goal is in it too. None when it names no room."""
    from mapg_robot.grounding.orchestrator.noun_phrase import parse_np

    sub = Tokens(t.toks[:b])
    verb = next((k for k in range(a, b) if _finite(t[k])), a)   # ("the man in the lobby is waiting for a taxi": who,
    for k in range(verb, b):                                    # not where things are)
        if sub.at(k) in ("in", "inside", "into") or sub.at(k) == "of" and sub.at(k - 1) in ("side", "end", "corner"):
            np = parse_np(sub, k + 1, True)     # ("the sun is on the east side of the greenhouse": in it too)
            if np is not None and not np.pronoun and not np.viewer and np.ref.head.split()[-1] in lx.ROOM_WORDS:
                return np.ref
    return None


def context_room(p: "_Parser") -> None:
    """The aside's room as the first clause (`in`), unless a clause already names a room or the viewer."""
    from mapg_robot.grounding.orchestrator.drafts import Draft

    ref = p.context_room
    if ref is None or not p.drafts:
        return
    for n, d in enumerate(p.drafts):
        if d.predicate == "near" and d.anchor is not None and d.anchor.head == "viewer" and any(
                x.anchor is not None and x.anchor.head != "viewer" for x in p.drafts[n + 1:]):
            continue                            # "come to me, stand by the tomatoes": where by me is said next
        for r in (d.anchor, d.anchor2):
            if r is not None and (r.head == "viewer" or r.head.split()[-1] in lx.ROOM_WORDS or
                                  any(x.anchor.head.split()[-1] in lx.ROOM_WORDS for x in r.relations)):
                return
    room = Referent(text=ref.text, head=ref.head, attributes=list(ref.attributes),   # which room ("the corridor
                    relations=[r for r in ref.relations if r.anchor.head.split()[-1] in lx.ROOM_WORDS])
    p.drafts.insert(0, Draft("in", room, phrase="context"))   # outside the lounge"), not where in it one is ("I am
    #                                                          in the greenhouse at the tomatoes")


_SPEAKER_AT = ("i am", "i'm", "we are", "i am over", "i am standing", "i am sitting", "i am waiting", "we are sitting",
               "we are standing", "we are waiting", "i am right")


def speaker_place(got: "object") -> "object":
    """ "Come to me, I'm next to the stairs" / "I'm in the living room, come to me": where the speaker says
    they are is the goal (near the stairs), not the robot's guess of the speaker's position."""
    q = got.query  # type: ignore[attr-defined]
    if len(q.clauses) != 1 or q.clauses[0].predicate != "near" or q.clauses[0].anchor.head != "viewer":
        return got
    from mapg_robot.grounding.orchestrator.drafts import Fail
    from mapg_robot.grounding.orchestrator.parser import _Parser as Reader

    for n, aside in enumerate(q.ignored):
        lead = next((a for a in sorted(_SPEAKER_AT, key=len, reverse=True) if aside.startswith(a + " ")), None)
        if lead is None:
            continue
        try:
            there = Reader("go " + aside[len(lead) + 1:], correct=False).run()
        except Fail:
            continue
        if not there.query.clauses or any(c.anchor.head == "viewer" for c in there.query.clauses):
            continue
        q.clauses = there.query.clauses
        for c in q.clauses:                     # "I'm sitting on the sofa, come to me": by the sofa, not on it
            if c.predicate in ("on", "in") and c.anchor.head.split()[-1] not in lx.ROOM_WORDS:
                c.predicate = "near"
        q.ignored = q.ignored[:n] + q.ignored[n + 1:] + ["to me"]
        return got
    return got
