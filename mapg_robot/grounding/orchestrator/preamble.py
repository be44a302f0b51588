"""The words before a clause: greetings, politeness and want-you frames before the request (`preamble`), and the
particles between the verb and the place (`particles`: "go over there by the window", "come sit by", "wait
for me by the lifts", "go and check the oven")."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.reading import Reading

_PUNCT = {",", ";", ":", ".", "!", "?"}
_NEEDS_COMMA = {"right", "next", "first", "alright", "well", "so", "like", "you", "to", "possibly", "perhaps", "maybe",
                "also", "quickly", "yeah", "yes", "sorry", "mind", "thanks",
                "pardon", "basically"}
VISIT_VERBS = {"check", "look", "inspect", "see", "fetch", "grab", "have", "take", "clean", "tidy", "dust", "water",
               "open", "close", "watch"}
_VISIT_VERBS = VISIT_VERBS


_MODALS = {"could", "can", "would", "will", "might", "to", "please", "kindly", "just", "possibly", "maybe", "then"}


def _request_verb(t, i: int) -> int | None:
    """Where the verb of a request starts when a polite frame names the robot before it: "any chance you could
    park", "can I get you to stand", "would it be possible for you to wait", "I was wondering if you could go"
    (no object or place before "you")."""
    for k in range(i, min(i + 7, len(t))):
        w = t[k]
        if w in _PUNCT or w in lx.NOUNS and w not in _MODALS or \
                t.match_any(k, lx.PRED_PHRASES) and w not in ("for", "to", "if"):
            return None
        if w == "you" and k > i:
            j = k + 1
            while t.at(j) in _MODALS:
                j += 1
            v = lx.GERUNDS.get(t.at(j) or "", t.at(j))
            if (j > k + 1 or t.at(k - 1) == "if") and (v in lx.NAV_VERBS or v in lx.THEME_VERBS) and \
                    v not in ("be", "get", "find"):      # ("is it okay if you stay ...")
                return j
            return None
    return None


def _asks_after(t, k: int) -> bool:
    """A request starts at k after a discourse word ("so can you tell me what ...", "so tell me which ...")."""
    return t.at(k) in ("can", "could", "would", "will") and t.at(k + 1) == "you" or \
        t.at(k) in ("tell", "show") and t.at(k + 1) in ("me", "us")


_LOOK_WORDS = {"go", "come", "pop", "nip", "have", "take", "a", "quick", "look", "over", "there", "round", "around",
               "in", "and", "then"}


def _look_and_ask(t, i: int) -> int | None:
    """ "go and tell me what is on the sill", "have a look and tell me which object ...": a visit before a question
    about what is there is the question (where "tell" starts)."""
    for k in range(i, min(i + 6, len(t))):
        if t[k] == "and" and k > i and t.at(k + 1) in ("tell", "show") and t.at(k + 2) in ("me", "us") and \
                t.at(k + 3) in ("what", "which", "where", "whether", "if"):
            return k + 1
        if t[k] not in _LOOK_WORDS:
            return None
    return None


def preamble(p: "Reading") -> None:
    """Greetings, politeness and want-you frames before the request ("hey robot, could you please", "I'd like you to")."""
    t = p.t
    while p.i < len(t):
        w = t[p.i]
        if w in _PUNCT:
            p.i += 1
            continue
        if w == "do" and (t.at(p.i + 1) in lx.NAV_VERBS or t.at(p.i + 1) in lx.THEME_VERBS):
            p.i += 1                           # "please do stand beside ...": emphatic, the verb follows
            continue
        if w in ("hey", "hi", "hello", "yo", "dear") and "," in t.toks[p.i:p.i + 4]:
            p.i = t.toks.index(",", p.i) + 1
            continue
        k = p.i + 1 + (t.at(p.i + 1) in ("would", "d", "really", "just", "do", "also"))
        f = k + 1 + (t.at(k + 1) == "for")
        if w in ("i", "we") and t.at(k) in phr.WANT_YOU and t.at(f) == "you" and t.at(f + 1) == "to":
            p.i = f + 2                    # "we want you to", "I'd really like you to", "I'd love for you to"
            continue
        j = _request_verb(t, p.i)
        if j is None:
            j = _look_and_ask(t, p.i)
        if j is not None:
            p.i = j                            # "any chance you could park ...", "can I get you to stand ..."
            continue
        ph = t.match_any(p.i, lx.PREAMBLES)
        nxt = lx.GERUNDS.get(t.at(p.i + 1) or "", t.at(p.i + 1))
        if not ph and w.endswith("ly") and len(w) > 4 and w not in lx.NOUNS and nxt in lx.NAV_VERBS:
            p.i += 1                       # "please quietly go to the kitchen"
            continue
        if not ph or (ph == (w,) and w in _NEEDS_COMMA and nxt != "," and nxt not in lx.NAV_VERBS
                     and nxt not in _NEEDS_COMMA and nxt not in ("um", "uh", "please")
                     and nxt not in lx.THEME_VERBS and nxt not in ("where", "what", "which")
                     and not _asks_after(t, p.i + 1)):
            return
        if ph == ("so",) and t.at(p.i + 1) not in (",",) and t.at(p.i + 1) in lx.NOUNS and not (
                t.at(p.i + 1) in lx.NAV_VERBS and t.at(p.i + 2) not in ("is", "'s", "are", "of", None)) and \
                not _asks_after(t, p.i + 1):
            return                         # (not "so head to the meeting room", "so stand 1 m behind", "so can you")
        p.i += len(ph)


_DETERMINERS = {"the", "a", "an", "my", "your", "our", "his", "her", "their", "this", "that", "these", "those", "at",
                "on", "in", "out", "round", "around", "over", "if", "whether"}


def _serial_visit(t, i: int) -> bool:
    """ "go grab the blanket", "come check the printer", "go see if the fish tank ...": a motion verb straight
    before a visit verb and its object (no "and"): the visit verb is no place."""
    return t.at(i) in _VISIT_VERBS and t.at(i + 1) in _DETERMINERS and \
        lx.GERUNDS.get(t.at(i - 1) or "", t.at(i - 1)) in ("go", "come", "run", "pop", "nip", "hurry", "head")


def particles(p: "Reading") -> None:
    """Words between the verb and the place ("go over there by", "come sit by", "wait for me by", "go and check")."""
    t = p.t
    while p.i < len(t):
        w, nxt = t[p.i], t.at(p.i + 1)
        vw = t.match_any(p.i, lx.VIEWER_WORDS)
        if w in ("there", "here", "you") and (t.match_any(p.i + 1, lx.PRED_PHRASES) or w == "you" and (
                (nxt or "").isdigit() or nxt in lx.NUMBER_WORDS) or
                                              w == "you" and nxt in ("to", "into", "towards")) or \
                w == "over" and nxt in ("there", "here") and t.match_any(p.i + 2, lx.PRED_PHRASES):
            p.i += 1                       # "go over there by the window"
        elif w == "for" and t.match_any(p.i, lx.FILLERS) and \
                p._clause_starts(p.i + len(t.match_any(p.i, lx.FILLERS) or ())):
            p.i += len(t.match_any(p.i, lx.FILLERS) or ())      # "wait for a second by the door"
        elif w in ("please", "kindly") and nxt is not None and nxt not in (",", ".", "?", "!"):
            p.i += 1                       # "go please to the chairs"
        elif w == "for" and nxt in ("me", "us") and (t.at(p.i + 2) not in (None, ",", ".", "!", "?", "and") or p.drafts):
            p.i += 2                       # "wait for me by the lifts"; "go to the sofa and wait for me": no place
        elif w in ("yourself", "itself", "me", "us", "ourselves") or (vw and vw[-1] == "robot") or \
                w == "here" and t.match_any(p.i + 1, lx.PRED_PHRASES):
            p.i += len(vw) if vw else 1
        elif w in ("take", "have") and nxt == "a" and "look" in t.toks[p.i + 2:p.i + 4]:
            p.i = t.toks.index("look", p.i) + 1 + (t.at(t.toks.index("look", p.i) + 1) == "at")  # "go take a look at X"
        elif lx.GERUNDS.get(w, w) in lx.NAV_VERBS and w not in ("back", "head", "step", "rest", "end") and \
                nxt not in ("'s",):
            p.i += 1                       # "go stand near ...", "come sit by ..."
        elif w == "and" and nxt in _VISIT_VERBS or _serial_visit(t, p.i):
            p.i += 1 + (w == "and")        # "go and check the window", "go grab the blanket", "go look at the oven"
            while p.t.at(p.i) in ("if", "whether", "at", "on", "a", "look", "have", "take", "out"):
                p.i += 1
        elif (w in ("upstairs", "downstairs", "inside", "straight", "once", "again", "quickly", "slowly", "now",
                    "directly", "carefully", "first", "forward", "forwards", "ahead", "onward", "onwards") or len(w) > 4 and w.endswith("ly") and w not in lx.NOUNS) and \
                nxt in ("to", "into", "towards", "toward"):       # "drive once to the cupboard", "go quickly to"
            p.i += 1
        elif w in ("outside", "inside", "upstairs", "downstairs", "outdoors", "indoors") and \
                t.match_any(p.i + 1, lx.PRED_PHRASES) and nxt not in ("of", "to", "into"):
            p.i += 1                       # "wait outside by the lift", "go upstairs next to the bathroom"
        elif w in ("over", "back", "up", "down", "on", "out", "along", "across", "off") and nxt in (
                "to", "toward", "towards", "into", "onto", "there", "for", "in", "next", "near", "by", "beside",
                "behind", "between", "close", "right", "left", "in", "under", "at", "until", "till") or \
                w == "back" and nxt in ("on", "inside", "where") and p.theme is not None:   # "put it back on X"
            p.i += 1
        elif w in ("over", "across", "round", "around", "up", "down", "along") and nxt == "and" and (
                lx.GERUNDS.get(t.at(p.i + 2) or "", t.at(p.i + 2)) in lx.NAV_VERBS | lx.THEME_VERBS):
            p.i += 1                       # "bring it over and put it on the table", "go over and wait by"
        elif w == "and" and p.theme is not None and nxt in lx.THEME_VERBS and t.at(p.i + 2) in ("it", "them"):
            p.i += 3                       # "take the jug and leave it on the table": the same thing, put down
        elif w == "and" and lx.GERUNDS.get(nxt or "", nxt) in lx.NAV_VERBS:
            p.i += 2
        else:
            return
