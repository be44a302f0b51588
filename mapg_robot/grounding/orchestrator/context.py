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
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.wn_nouns import lexicalized

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.parser import _Parser

_PUNCT = {",", ";", ":", ".", "!", "?"}
_JOINERS = {"so", "and", "but", "then"}
_LEAD = {"then", "please", "just", "now", "also", "so", "and", "but", "kindly", "first", "next"}
_DISCOURSE = {"ok", "okay", "right", "alright", "so", "well", "listen", "look", "hey", "hi", "hello", "um", "uh",
              "erm", "hmm", "now", "yes", "yeah", "sure", "great", "good", "cool", "fine", "thanks", "please",
              "robot", "buddy", "mate", "sorry", "excuse", "me", "and", "then", "oh", "anyway", "alright"}
_MODALS = {"could", "can", "would", "will", "might"}
_ASKERS = {"where", "what", "which"}
_VISIT = {"check", "look", "inspect", "fetch", "grab", "clean", "tidy", "dust", "water", "watch"}
_SUBJECT_DETS = {"the", "my", "our", "his", "her", "their", "this", "a", "an", "your", "some", "mum", "dad"}
_PERSON_SUBJECTS = {"i", "we", "they", "he", "she", "it", "there", "people", "someone", "somebody", "everyone",
                    "nobody", "mom", "mum", "dad"}


_CLAUSE_WORDS = {"when", "if", "as", "while", "where", "who", "that", "which", "you", "i", "we", "whenever", "once"}


def _imperative(w: str | None) -> bool:
    v = lx.GERUNDS.get(w or "", w)
    return v in lx.NAV_VERBS or v in lx.THEME_VERBS or v in _VISIT or v in ("keep", "hang")


def command_at(t: Tokens, k: int) -> bool:
    """Whether a request starts at k (after "then", "please", "just", ...)."""
    while t.at(k) in _LEAD:
        k += 1
    w = t.at(k)
    if w is None:
        return False
    if _imperative(w) and t.at(k + 1) not in ("'s", "is", "are", "was"):
        return True
    if w in _MODALS and t.at(k + 1) == "you":                  # "could you", "can you please"
        return True
    if w == "do" and _imperative(t.at(k + 1)):                  # "please do stay away from ..."
        return True
    ph = t.match_any(k, phr.MORE_PREAMBLES)
    if ph and len(ph) >= 2 and k + len(ph) < len(t) and (phr.request_frame(t, k) or command_at(t, k + len(ph))):
        return True                                            # "I'd appreciate it if you could stand ..."
    if w in ("i", "we") and "you" in t.toks[k + 1:k + 6] and (t.at(k + 1) in phr.WANT_YOU or t.at(k + 1) in ("would", "d") and
                             t.at(k + 2) in phr.WANT_YOU) and "you" in t.toks[k + 1:k + 5]:
        return True                                            # "I need you to", "I'd like you to"
    if w in ("you", "robot") and t.at(k + 1) in ("should", "must", "need", "can", "could", "go", "have"):
        return True
    return w in _ASKERS


def _person(w: str) -> bool:
    from mapg_robot.grounding.orchestrator.wn_nouns import is_person

    return w not in lx.NOUNS and is_person(w)


def _finite(w: str) -> bool:
    from mapg_robot.grounding.orchestrator.intent import _FINITE

    if w in _FINITE or w in ("said", "says", "told", "thinks", "left", "put", "lost", "dropped", "forgot", "forgets"):
        return True
    if len(w) > 4 and (w.endswith("ed") or w.endswith("ing") and False):
        return True
    return w in ("m", "re", "ve", "ll")


_NOUN_BEFORE = {"the", "a", "an", "my", "your", "his", "her", "our", "their", "this", "that", "these", "those", "of"}


def finite_at(seg: list[str], j: int) -> bool:
    """A finite verb at j: `_finite`, or an -s form of a verb ("boils", "arrives") not after a determiner."""
    from mapg_robot.grounding.orchestrator.spelling import third_person_verb

    return _finite(seg[j]) or j > 0 and seg[j - 1] not in _NOUN_BEFORE and seg[j] not in lx.NOUNS and \
        third_person_verb(seg[j]) or plural_subject_verb(seg, j)


def plural_subject_verb(seg: list[str], j: int) -> bool:
    """A verb's plain form after a plural noun that follows a determiner: "the bins go out tonight", "my
    parents arrive at six" (a statement, not an imperative)."""
    from mapg_robot.grounding.orchestrator.np_words import singular
    from mapg_robot.grounding.orchestrator.spelling import base_verb

    if j < 2 or seg[j] in lx.NOUNS or not base_verb(seg[j]) or seg[j - 2] not in _NOUN_BEFORE - {"of"}:
        return False
    n = seg[j - 1]
    return n.endswith("s") and singular(n) != n and (singular(n) in lx.NOUNS or not base_verb(singular(n)))


def subject_end(seg: list[str], k: int) -> int | None:
    """Where the subject that starts with a determiner at k ends: up to four words ("the kids", "my
    grandson"), or ten across prepositional modifiers ("the new patient in bed four", "the plant on the
    windowsill in the kitchen") when a finite verb follows them; None when a clause word comes first
    ("the right side when you are ...")."""
    st = Tokens(seg)

    def scan(cross: bool) -> int | None:
        j, pp = k + 1, False
        while j < len(seg) and j - k <= (10 if pp else 4) and (
                seg[j].isalpha() or seg[j] == "'s" and j > k + 1 and not st.match_any(j + 1, lx.POSSESSIVE_DIRS)) \
                and not finite_at(seg, j):
            ph = st.match_any(j, lx.PRED_PHRASES)
            if ph:
                if not cross or j == k + 1:
                    break
                pp, j = True, j + len(ph)       # ("to the left of": "left" is no verb there)
                continue
            if seg[j] in _CLAUSE_WORDS:
                return None
            j += 1
        return j if not cross or pp and j < len(seg) and finite_at(seg, j) else None

    return scan(True) or scan(False)


def statement(seg: list[str]) -> bool:
    """A clause that tells, not asks: a subject (pronoun, or a determiner and up to 4 words) then a finite
    verb ("the plumber is coming", "my grandson left his bag", "the nurse said ...")."""
    k = 0
    while k < len(seg) and seg[k] in _DISCOURSE and seg[k] not in ("i",):
        k += 1
    from mapg_robot.grounding.orchestrator.cues import _you_looking

    st = Tokens(seg)
    if st.match_any(k, phr.RELATIVE_EXTRA) or _you_looking(st, k) is not None:
        return False                            # ", as I'm looking at it": the viewer's frame, not an aside
    if phr.request_frame(st, k):
        return False                            # "it is possible to go ...", "it would help if you could ..."
    if k < len(seg) and seg[k] in ("that", "since", "as", "now"):
        k += 1
    if len(seg) - k < 2:
        return False
    w = seg[k]
    if w == "you" and seg[k + 1] in ("will", "ll", "would", "might", "may") and seg[k + 2:k + 3] in (
            ["get"], ["be"], ["feel"]) and not any(Tokens(seg).match_any(n, lx.PRED_PHRASES) for n in range(k + 3, len(seg))):
        return True                             # "You'll get too hot.": a warning, no request
    if w in _PERSON_SUBJECTS or w == "you" and seg[k + 1] in ("know", "see", "remember"):
        j = k + 1
    elif w.isalpha() and _finite(seg[k + 1]) and _person(w):
        j = k + 1                               # "grandpa is reading in the study"
    elif w in _SUBJECT_DETS or w.isalpha() and "'s" in seg[k + 1:k + 3] and \
            all(x.isalpha() for x in seg[k:seg.index("'s", k)]):     # "Mrs Patel's family are coming"
        e = subject_end(seg, seg.index("'s", k) if w not in _SUBJECT_DETS else k)
        if e is None:                           # "the right side when you are ...": no subject noun phrase
            return False
        j = e
        if j == k + 1:                          # "my left", "the left": no subject noun before the verb
            return False
    else:
        return False
    v = seg[j] if j < len(seg) else ""
    if v in ("keep", "keeps") and j + 1 < len(seg) and seg[j + 1].endswith("ing") and len(seg[j + 1]) > 4:
        return True                             # "I keep losing my glasses", "the dog keeps bringing mud in"
    if w in ("it", "they", "that", "this") and v in ("is", "are", "'s", "s", "re", "was") and (
            Tokens(seg).match_any(j + 1, lx.PRED_PHRASES) or "one" in seg[j + 1:j + 5]):
        return False                            # ", it's the blue one by the fridge": more about the anchor
    return (_finite(v) or j < len(seg) and finite_at(seg, j)) and (lx.GERUNDS.get(v, v) not in lx.NAV_VERBS or
                                                                   plural_subject_verb(seg, j))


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
