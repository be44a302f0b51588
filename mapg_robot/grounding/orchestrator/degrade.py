"""Token pre-passes that let the parser degrade instead of failing (issue 12 item 1):

- disfluencies of speech transcripts: repeated words/phrases ("go to the the fridge"), a comma
  after a function word ("go to the, uh, fridge");
- self-corrections are in corrections.py;
- subordinate clauses that say why or when, not where ("because ...", "while I ...", "so (that)
  people can ...", "when you leave the lift, ...", ", where the groups gather") are cut out;
- context sentences without a command ("My father is a patient here.") are dropped when another
  sentence has one.
Word order and idioms of non-native speakers are in word_order.py.
What is cut is returned so the parser can list it in `ParsedQuery.ignored`.
"""

from __future__ import annotations

from collections.abc import Callable

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.numbers import is_digits
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.sentence_kinds import _DISCOURSE, command_at
from mapg_robot.grounding.orchestrator.word_classes import _DETS, PUNCT, SENTENCE_END, _kind, _verb

_SUBJECTS = {"i", "we", "you", "he", "she", "they", "it", "people", "someone", "somebody", "everyone", "everybody",
             "nobody", "anyone", "the", "my", "our", "his", "her", "their", "this", "these", "those", "visitors",
             "patients", "kids", "children", "guests", "customers", "staff", "there"}
_PRONOUN_SUBJECTS = {"i", "we", "you", "he", "she", "they"}
_FUNCTION_BEFORE_COMMA = {"the", "a", "an", "to", "of", "at", "by", "near", "next", "from", "in", "on", "and", "go",
                          "my", "your", "this", "that", "towards", "toward", "with", "behind", "between"}
_HESITATIONS = lx._p("what is it called", "what do you call it", "what is the word", "how do you say", "you know what",
                     "whatchamacallit", "what is its name", "let me think", "let me see", "how do you call it",
                     "how is it called")


_REQUEST_STARTS = {"could", "can", "would", "will", "please", "where", "what", "which", "i", "we", "kindly"}


def _particle_of_verb(out: list[str]) -> bool:
    """ "when he has signed in, ...", "once the kids come in, ...": the word before the comma is a verb's
    particle, not a preposition waiting for its object."""
    from mapg_robot.grounding.orchestrator.sentence_kinds import finite_at

    return len(out) >= 2 and out[-1] in ("in", "on", "off", "up", "out", "by", "over", "down") and (
        out[-2].endswith("ed") and len(out[-2]) > 4 or finite_at(out, len(out) - 2) or out[-2] in ("come", "get"))


def clean_disfluencies(toks: list[str]) -> list[str]:
    """Repeated words and phrases once; no comma right after a function word ("to the, fridge"); no "what's it
    called"."""
    t = Tokens(toks)
    if any(t.match_any(k, _HESITATIONS) for k in range(len(toks)) if toks[k] in ("what", "how", "whatchamacallit", "let")):
        kept, k = [], 0
        while k < len(toks):
            h = t.match_any(k, _HESITATIONS)
            if h and (h[0] != "let" or k + len(h) < len(toks) and toks[k + len(h)] not in PUNCT):
                k += len(h)                        # ("let me think" said last is the whole thought: kept)
                continue
            kept.append(toks[k])
            k += 1
        toks = kept
    out: list[str] = []
    for n, w in enumerate(toks):
        if w == "," and out and out[-1] in _FUNCTION_BEFORE_COMMA and (n + 1 >= len(toks) or _verb(toks[n + 1]) or
                                                                     toks[n + 1] in _REQUEST_STARTS or
                                                                     _particle_of_verb(out)):
            out.append(w)                          # "the window near, wait": the comma ends the place; so does
            continue                               # "when he has signed in, could you ..."
        if w == "last" and len(out) >= 2 and out[-1] == "to" and out[-2] in ("second", "next", "third"):
            out[-2:] = ["penultimate" if out[-2] != "third" else "antepenultimate"]   # "the second to last bed"
            continue
        if w == "last" and out and out[-1] in ("second", "third"):
            out[-1:] = ["penultimate" if out[-1] == "second" else "antepenultimate"]  # "the second last chair"
            continue
        if w in ("one", "two") and len(out) >= 2 and out[-1] == "but" and out[-2] == "last":
            out[-2:] = ["penultimate" if w == "one" else "antepenultimate"]         # "the last but one bed"
            continue
        if w == "," and out and out[-1] in _FUNCTION_BEFORE_COMMA and not (
                out[-1] in ("near", "behind", "between") and n + 1 < len(toks) and
                toks[n + 1] in ("in", "on", "at", "by", "near", "behind", "next", "from")):
            continue                               # (kept: "go window near, in bedroom": a postposition)
        if w == "like" and out and out[-1] in _FUNCTION_BEFORE_COMMA and n + 1 < len(toks) and toks[n + 1] in _DETS:
            continue                               # "go to the like the couch": a filler between function words
        if w in _DETS and out and out[-1] in ("the", "a", "an") and w not in ("that", "this"):
            out[-1] = w                            # "to the my desk", "the a chair": the last one said
            continue
        out.append(w)
    changed = True
    while changed:
        changed = False
        for n in (4, 3, 2, 1):
            i = 0
            while i + 2 * n <= len(out):
                a = out[i:i + n]
                after = out[i + 2 * n] if i + 2 * n < len(out) else None
                counted = any(is_digits(w) or w in lx.NUMBER_WORDS for w in a)
                if a == out[i + n:i + 2 * n] and not any(w in PUNCT for w in a) and (
                        not counted or a[-1] in lx.UNITS or after in lx.UNITS or after in ("and", "or", "no", "point")) \
                        and a != ["very"] and a != ["far"]:          # a stutter of a distance: "two two metres"
                    del out[i + n:i + 2 * n]
                    changed = True
                else:
                    i += 1
    return out


def _subordinate_at(t: Tokens, k: int) -> bool:
    w, nxt = t.at(k), t.at(k + 1)
    if w in ("when", "while", "if", "as") and (t.match_any(k, phr.RELATIVE_EXTRA) or any(
            t.at(k + n) in phr.VIEW_POSTURES and t.at(k + n) not in ("use", "using", "working", "looking")
            for n in (2, 3))):
        return False                            # "when you look at it", "when you are sitting at it": a frame
    if w in ("when", "while", "if", "as"):
        from mapg_robot.grounding.orchestrator.cues import _you_looking

        if _you_looking(t, k) is not None:
            return False                        # "while you are looking at it": the viewer's frame
    prev = t.at(k - 1)
    if w in ("because", "cause", "cuz", "coz", "cos") or t.starts(k, ("in", "case")) or t.starts(k, ("as", "soon", "as")) \
            or t.starts(k, ("in", "order", "to")) or t.starts(k, ("in", "order", "that")):
        return True
    if w == "unless" and nxt in _SUBJECTS:
        return True                             # "unless it is raining": a condition, not a place
    if w in ("while", "whilst") and nxt in _SUBJECTS:
        return True
    cj = t.match_any(k, lx.CONJUNCTIONS) if w == "so" else None
    if w == "so" and k > 0 and (nxt == "that" or nxt in _SUBJECTS) and not command_at(t, k + 1) and \
            not all(x in _DISCOURSE for x in t.toks[:k]) and not (                  # "okay so I am in ...": discourse
            cj and len(cj) > 1 and (t.match_any(k + len(cj), lx.PRED_PHRASES) or _kind(t, k + len(cj)) == "metric")):
        return True
    if w in ("when", "whenever", "once") and (nxt in _SUBJECTS):
        return True
    if w == "if" and nxt in _SUBJECTS and nxt != "you" and segment_end(t, k + 1) < len(t) - 1:
        return True                             # "if the kids come in, wait by the door": a condition
    if w in ("before", "after", "until", "till", "since") and nxt in _PRONOUN_SUBJECTS and not (
            w == "after" and prev in ("and", ",") and nxt == "you" and _verb(t.at(k + 2))):
        return True                             # ("go to kitchen and after you stand near the oven": then)
    mover = t.at(k - 2) if prev in ("on", "along", "straight", "right") else prev
    if w in ("until", "till") and lx.GERUNDS.get(mover or "", mover) in _MOTION and t.at(k + 2) in ("end", "start") \
            and t.at(k + 3) == "of":
        return False                            # "go until the end of the corridor": how far, a place
    if w in ("until", "till", "before", "after") and nxt in _DETS and _event(t, k + 1):
        return True                             # "until the game's over", "before the meeting starts"
    if w == "where" and prev == "," and nxt in _SUBJECTS:
        return True
    return False


_MOTION = {"go", "walk", "drive", "move", "come", "head", "run", "roll", "continue", "carry", "keep", "proceed"}
_EVENT_VERBS = {"is", "are", "was", "starts", "start", "ends", "end", "finishes", "finish", "begins", "arrives",
                "arrive", "comes", "gets", "opens", "closes", "rings", "boils", "stops", "leaves", "returns", "has",
                "have", "will", "ready", "over", "done"}


def _event(t: Tokens, k: int) -> bool:
    """A determiner, up to 3 more words and a verb or "'s over/done/ready": "the game 's over", "the film starts"."""
    for j in range(k + 1, min(k + 5, len(t))):
        w = t[j]
        if w in PUNCT or t.match_any(j, lx.PRED_PHRASES) and w not in ("over",):
            return False
        if w in _EVENT_VERBS or w == "'s" and t.at(j + 1) in ("over", "done", "ready", "finished", "here", "back"):
            return True
    return False


_ARRIVE = {"reach": ("to",), "reached": ("to",), "arrive": (), "get": (), "come": (), "are": (), "is": (), "am": (),
           "get to": ("to",), "see": ("to",)}


def goal_subordinates(toks: list[str]) -> list[str]:
    """ "stop when you are near the door" -> "stop near the door"; "go until you reach the door" -> "go to the
    door" (used when nothing else in the command names a place)."""
    out, k = [], 0
    while k < len(toks):
        w = toks[k]
        if w in ("when", "until", "till", "once", "where") and toks[k + 1:k + 2] and toks[k + 1] in _PRONOUN_SUBJECTS \
                and k + 2 < len(toks) and toks[k + 2] in _ARRIVE:
            out += list(_ARRIVE[toks[k + 2]])
            k += 3
            continue
        out.append(w)
        k += 1
    return out


def segment_end(t: Tokens, k: int) -> int:
    """The next boundary at or after k: punctuation, or "and"/"but"/"then" before a verb."""
    j = k
    while j < len(t):
        w = t[j]
        if w in PUNCT:
            return j
        if w in ("and", "but", "then", "so") and j > k:
            n = j + 1 + (t.at(j + 1) in ("then", "also", "just"))
            if (_verb(t.at(n)) or t.at(n) in ("keep", "remain")) and t.at(n + 1) not in ("it", "them", "her", "him"):
                return j                    # ("... while I cook and keep away from the bin")
            if w in ("and", "but") and str(lx.PRED_PHRASES.get(t.match_any(n, lx.PRED_PHRASES) or (), "")) == \
                    "away_from":
                return j                    # ("I mean as you walk in, and away from the bin": a constraint again)
            if w != "then" and t.at(n) in ("i", "we", "could", "can", "would") and command_at(t, n):
                return j                    # "..., and I'd like you to wait by ...", "so could you ..."

        j += 1
    return j


_NOT_IMPERATIVE_AFTER = {"to", "you", "i", "we", "he", "she", "they", "it", "will", "would", "can", "could", "should",
                         "must", "not", "please", "and", "or", "me", "us", "let", "do", "did", "does", "the", "a", "an",
                         "my", "your", "his", "her", "our", "their", "this", "that", "is", "are", "was", "were", "am",
                         "be", "been", "being"}
_PRONOUNS = {"i", "you", "he", "she", "it", "we", "they"}


def _request_after(t: Tokens, k: int, e: int) -> int:
    """Where an unpunctuated request starts after a leading time or condition clause k..e ("when you leave
    the lift go ten metres ...", "once the kettle boils bring the tray ..."): the first imperative after the
    clause has had its own verb; else e."""
    from mapg_robot.grounding.orchestrator.sentence_kinds import finite_at

    verb_seen = False
    for j in range(k, e):
        w = t[j]
        if verb_seen and _verb(w) and w not in lx.GERUNDS and t[j - 1] not in _NOT_IMPERATIVE_AFTER and \
                t.at(j + 1) is not None and \
                t.at(j + 1) not in PUNCT:       # (not "past the display stand;": a noun)
            return j
        if t[j - 1] in _PRONOUNS or _verb(w) and j > k or finite_at(t.toks, j):
            verb_seen = True
    return e


def strip_subordinates(toks: list[str]) -> tuple[list[str], list[str]]:
    """Tokens without subordinate clauses, and the clauses cut (text)."""
    t = Tokens(toks)
    out: list[str] = []
    cut: list[str] = []
    k = 0
    while k < len(toks):
        if _subordinate_at(t, k):
            e = segment_end(t, k + 1)
            if k == 0 or t.at(k - 1) in PUNCT:
                e = min(e, _request_after(t, k + 1, e))
            cut.append(t.text(k, e))
            k = e
            continue
        out.append(toks[k])
        k += 1
    while out and out[-1] in PUNCT:
        out.pop()
    return out, cut


def sentences(toks: list[str], starts: Callable[[int], bool] | None = None) -> list[tuple[int, int]]:
    """(start, end) of each sentence ('.', '!', '?', ';' end one; so does a comma before `starts(k)`)."""
    spans, s = [], 0
    for k, w in enumerate(toks):
        if w in SENTENCE_END or w == "," and starts is not None and starts(k + 1):
            if k > s:
                spans.append((s, k))
            s = k + 1
    if s < len(toks):
        spans.append((s, len(toks)))
    return spans
