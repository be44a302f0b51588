"""Parts of the parser that read the whole command (negation and alternatives: negation.py): object-to-object
questions ("which of the chairs is ..."), which sentence holds the request,
the re-read of a goal said in a "when/until" clause, and the last resort for text naming one object."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from mapg_robot.grounding.clauses import Clause, ParsedQuery, Referent
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.degrade import sentences
from mapg_robot.grounding.orchestrator.drafts import Draft, Fail
from mapg_robot.grounding.orchestrator.noun_phrase import parse_np
from mapg_robot.grounding.orchestrator.np_parts import room_place
from mapg_robot.grounding.orchestrator.sentence_kinds import _FINITE
from mapg_robot.grounding.orchestrator.tokens import Tokens

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.parser import ParseOutcome, _Parser

_PUNCT = {",", ";", ":", ".", "!", "?"}
_OO_SKIP = lx.COPULAS - {"right", "exactly"} | {"stay", "stays", "remain", "remains", "exist", "exists", "lying",
                                                "standing", "kept", "placed", "do", "you", "we", "i", "see", "find",
                                                "have", "has", "got", "spot", "notice", "know", "currently", "also",
                                                "usually", "typically"}
_DEGRADABLE = {"gibberish", "leftover", "no_anchor", "between", "no_unit", "metric_only", "ambiguous", "no_place",
               "pronoun"}
_POLITE = set(lx._p("could you", "can you", "would you", "will you", "please", "could you please", "can you please"))
_BE = {"is", "are", "am", "was", "were", "be", "been"}
_GOAL_CLAUSE = re.compile(r"\b(when|until|till|once|where)\s+(i|we|you|he|she|they)\b")


def object_query(p: "_Parser", np_first: bool = False) -> str:
    """After "what"/"which"/"is there": the kind asked for, then its relations or clauses."""
    t = p.t
    if t.at(p.i) == "of":                  # "which of the chairs is nearest to the door"
        np = parse_np(t, p.i + 1, allow_relations=False)
        if np is not None and not np.pronoun and not np.viewer:
            p.target, p.i = Referent(np.ref.text, np.ref.head, list(np.ref.attributes)), np.end
    while t.at(p.i) in ("is", "are", "was") and t.at(p.i + 1) in ("that", "this", "the") and (
            t.at(p.i + 2) in lx.TARGET_NOUNS or p._clause_starts(p.i + 2)):
        p.i += 1                           # "what is that (thing) on the floor"
    if t.at(p.i) in ("that", "this") and (t.at(p.i + 1) in lx.TARGET_NOUNS or p._clause_starts(p.i + 1)):
        p.i += 1                           # "what's that thing to the right of the fridge"
    if t.starts(p.i, ("piece", "of", "furniture")):
        p.i += 3
    elif t.at(p.i) in lx.TARGET_NOUNS and t.at(p.i + 1) not in ("'s",):
        p.i += 1
    elif not np_first and t.at(p.i) not in _OO_SKIP and not p._clause_starts(p.i):
        np = parse_np(t, p.i, allow_relations=False)
        if np and not np.pronoun and t.at(np.end) in _OO_SKIP:
            p.target, p.i = np.ref, np.end
    while t.at(p.i) in _OO_SKIP:
        p.i += 1
    if p._clause_starts(p.i):
        return "none"
    np = parse_np(t, p.i, allow_relations=True)
    if np is None or np.pronoun or np.viewer:
        return "none"
    p.i = np.end
    if np.ref.head in lx.FILLER_NOUNS and not p.target:
        p.qtype = "object_to_world"          # "what is the location 2 m left of X": asks for a place
        if not np.ref.relations and not np.ref.attributes and t.at(p.i) == "of":
            of = parse_np(t, p.i + 1, allow_relations=True)   # "what is the location of the fridge"
            if of is not None and not of.viewer and not of.pronoun:
                room = of.ref.head.split()[-1] in lx.ROOM_WORDS
                p.drafts.append(Draft("in" if room else "near", of.ref, implicit=True, phrase="of"))
                p.i = of.end
                return "none"
    if np.ref.head not in lx.TARGET_NOUNS and np.ref.head not in lx.FILLER_NOUNS:
        p.target = Referent(np.ref.text, np.ref.head, list(np.ref.attributes))
    for r in np.ref.relations:
        p.drafts.append(Draft(r.predicate, r.anchor, phrase=r.predicate))
    while t.at(p.i) in lx.RELATIVE_PRONOUNS:
        p.i += 1
    return "none"


def sentences_of(p: "_Parser") -> None:
    """Several sentences, some without a command ("My father is a patient here. Could you take me to
    ..."): the ones without are context, kept in `ignored`."""
    spans = sentences(p.t.toks, lambda k: p.t.at(k - 1) == "," and len(p.t) - k >= 3 and not (
                      p.t.at(k) in ("the", "a") and "one" in p.t.toks[k + 1:k + 4]) and
                      (bool(p.t.match_any(k, _POLITE)) and p.t.at(k + len(p.t.match_any(k, _POLITE) or ())) not in
                       (",", "and", "but") or _statement(p.t.toks[_start_of(p.t.toks, k - 1):k - 1])))
    # ^ (", please, and ...": a polite word inside the command, no new sentence; ", the one by X": the sentence before)
    if len(spans) < 2:
        return
    from mapg_robot.grounding.orchestrator.sentence_kinds import command_at

    stated = [_statement(p.t.toks[a:b]) for a, b in spans]
    has = [not st and (p._has_intent(a, b) or command_at(p.t, a) or any(stated) and _places(p.t, a, b))
           for (a, b), st in zip(spans, stated)]  # ("The guests arrive at six. bed, foot of it, wait there")
    more = [n > 0 and p.t.at(a) in ("and", "but") and bool(p.t.match_any(a + 1, lx.PRED_PHRASES)) for n, (a, b) in
            enumerate(spans)]                   # ", the kids love it, but away from the table": the request again
    has = [h or m and any(has[:n]) for n, (h, m) in enumerate(zip(has, more))]
    if not any(has) or all(has) or any(h and _needs_antecedent(p.t.toks[a:b]) for (a, b), h in zip(spans, has)):
        return                          # "I left my glasses on the table, could you go there": keep both
    from mapg_robot.grounding.orchestrator.antecedents import described_after

    keep: list[str] = []
    for (a, b), h in zip(spans, has):
        said = described_after(p.t.toks[a:b]) if keep and not h else None
        if said:                                # "Where's the cupboard? Someone said it's behind the lifts."
            keep[-1:] = [","] + said + ["."]
            p._ignore(a, b)
            continue
        if h:
            seg = p.t.toks[a:b]
            if len(seg) > 2 and seg[0] in ("so", "and", "but", "then") and not keep:
                seg = seg[1:]                   # "It is raining, so could you ...": the joiner went with the aside
            if keep and seg[0] in ("and", "but"):
                keep[-1] = ","                  # a constraint of the request said after an aside
            keep += seg + ["."]
        else:
            if not keep and p.context_room is None:
                from mapg_robot.grounding.orchestrator.context import _room_in

                p.context_room = _room_in(p.t, a, b)   # "I am in the garage. Come to the bench": in(garage)
            p._ignore(a, b)
    p.t = Tokens(keep[:-1])


def _places(t: Tokens, a: int, b: int) -> bool:
    """A sentence that names a place: a predicate phrase or a noun of the lexicon."""
    return any(t.match_any(k, lx.PRED_PHRASES) or t[k] in lx.NOUNS or t[k] in lx.ROOM_WORDS for k in range(a, b))


def _needs_antecedent(seg: list[str]) -> bool:
    """A pronoun ("there", "it", "them") with no noun before it in its own sentence ("could you go there"; not
    "go left of the piano, for someone sitting at it")."""
    k = next((n for n, w in enumerate(seg) if w in ("there", "it", "them")), None)
    from mapg_robot.grounding.orchestrator.np_words import singular

    return k is not None and not any((w in lx.NOUNS or singular(w) in lx.NOUNS) and not (   # ("please stand": a verb)
        lx.GERUNDS.get(w, w) in lx.NAV_VERBS and (n == 0 or seg[n - 1] in ("please", "just", "kindly", "you", "and")))
        for n, w in enumerate(seg[:k]))


_SUBORD = {"before", "after", "until", "since", "once", "when", "while", "as", "because", "now", "so"}
_SUBJECT_DETS = {"the", "my", "our", "his", "her", "their", "this", "that", "a", "an", "your", "some"}


def _start_of(toks: list[str], end: int) -> int:
    k = end
    while k > 0 and toks[k - 1] not in _PUNCT:
        k -= 1
    return k


def _statement(seg: list[str]) -> bool:
    """A clause that tells, not asks: "the kids are asleep upstairs", "my back hurts", "to help me"."""
    k = 1 if seg and seg[0] in _SUBORD else 0
    if k < len(seg) - 1 and seg[k] == "that":
        k += 1
    if len(seg) - k < 2 or phr.request_frame(Tokens(seg), k):
        return False                            # ("it would be great if you could ...": a polite request)
    if seg[k] == "to" and seg[k + 1].isalpha() and lx.GERUNDS.get(seg[k + 1], seg[k + 1]) not in lx.NAV_VERBS \
            and seg[k + 1] not in lx.THEME_VERBS and not Tokens(seg).match_any(k, lx.PRED_PHRASES):
        return True                             # "to help me, go to the shelf"
    if seg[k] in ("i", "we", "you"):
        from mapg_robot.grounding.orchestrator.sentence_kinds import command_at

        if command_at(Tokens(seg), k):
            return False                        # "I'd like you to park ...", "you should wait ...": a request
    if seg[k] in ("i", "we", "they", "he", "she", "it", "there", "you"):
        j = k + 1
    elif seg[k] in _SUBJECT_DETS:
        from mapg_robot.grounding.orchestrator.sentence_kinds import finite_at, subject_end

        j = k + 1
        while j < len(seg) and j - k <= 4 and seg[j].isalpha() and seg[j] not in _FINITE:
            j += 1
        e = subject_end(seg, k)                 # "the parcel by the door in the hall is heavy"
        if e is not None and e < len(seg) and finite_at(seg, e):
            j = e
    else:
        return False
    v = seg[j] if j < len(seg) else ""
    if seg[k] in ("it", "they") and v in ("is", "are", "s", "re", "was") and (
            Tokens(seg).match_any(j + 1, lx.PRED_PHRASES) or "one" in seg[j + 1:j + 5]):
        return False                            # ", it's the blue one by the fridge": more about the anchor
    if (v in _FINITE or v.endswith("ed") and len(v) > 4) and lx.GERUNDS.get(v, v) in lx.NAV_VERBS and \
            seg[k] in _SUBJECT_DETS and j > k + 1:
        from mapg_robot.grounding.orchestrator.wn_nouns import is_person

        return is_person(seg[j - 1])            # "the guests arrive at six": people as the subject
    return (v in _FINITE or v.endswith("ed") and len(v) > 4) and lx.GERUNDS.get(v, v) not in lx.NAV_VERBS


def has_intent(parser: "_Parser", a: int, b: int) -> bool:
    """Whether the sentence a..b asks for something (a verb, a question word, a clause)."""
    from mapg_robot.grounding.orchestrator.parser import _Parser

    p = _Parser.__new__(_Parser)
    p.t, p.i, p.sequenced = Tokens(parser.t.toks[a:b]), 0, False  # a look at one sentence, no errand
    p._preamble()
    w = p.t.at(p.i)
    if w is None or len(p.t) - p.i < 3:       # "please, bring me": no place of its own
        return False
    v = lx.GERUNDS.get(w, w)
    return v in lx.NAV_VERBS or v in lx.THEME_VERBS or w in ("where", "what", "which") or \
        p.t.starts(p.i, ("is", "there")) or p._clause_starts(p.i)


def read(text: str) -> "ParseOutcome":
    """Parse with spelling correction; raises Fail. A command whose only place is in a "when/until you
    reach ..." clause ("stop when you are near the door") is read again with that clause as the goal."""
    try:
        from mapg_robot.grounding.orchestrator.parser import _Parser

        try:
            from mapg_robot.grounding.orchestrator.antecedents import aside_after_command, with_antecedent
            from mapg_robot.grounding.orchestrator.context import speaker_place

            got = with_antecedent(text, separated=True) if aside_after_command(text) else None
            return got or speaker_place(_Parser(text).run())     # type: ignore[return-value]
        except Fail as f0:
            if f0.kind not in _DEGRADABLE:
                raise
            if f0.kind == "pronoun":                # "the manager said the heater ... is broken, so wait by it"
                got = with_antecedent(text, separated=True)
                if got is not None:
                    return got  # type: ignore[return-value]
            return _Parser(text, keep_context=True).run()   # "there is a leak by the sink, go 1 m from it"
    except Fail as f:
        if f.kind not in _DEGRADABLE:
            raise
        if _GOAL_CLAUSE.search(text.lower()):
            try:
                return _Parser(text, goal_clauses=True).run()
            except Fail:
                pass
        if f.kind == "pronoun":
            from mapg_robot.grounding.orchestrator.antecedents import with_antecedent

            from mapg_robot.grounding.orchestrator.cataphora import named_after

            got = with_antecedent(text) or named_after(text)    # "There's a puddle by the sink, go 1 m from it";
            if got is not None:                                 # "go to it, the big cupboard in the hall"
                return got  # type: ignore[return-value]
        got = _facing_only(text) if f.kind in ("gibberish", "leftover", "no_place") else None
        got = got or (_recover(text) if f.kind in ("gibberish", "leftover", "no_place") else None)
        if got is None and f.kind in ("gibberish", "leftover"):
            got = _salvage(text)
        if got is None:
            raise f from None
        return got


def _facing_only(text: str) -> "ParseOutcome | None":
    """ "wait facing the door": a heading is no place, unless it is the only one said: in front of it."""
    from mapg_robot.grounding.orchestrator.parser import _Parser

    low = text.lower()
    if not re.search(r"\bfacing\b", low):
        return None
    try:
        got = _Parser(re.sub(r"\bfacing\b", "in front of", low, count=1)).run()
    except Fail:
        return None
    got.query.query = text.strip()
    return got


def _recover(text: str) -> "ParseOutcome | None":
    """Fallback when the whole text does not parse: the command read from each place where a predicate
    starts ("... uh so yeah behind the sofa", "I mean the thing is next to the door go"), first up to the end,
    then up to the next boundary; the words before (and after) are ignored. None when no such reading parses."""
    from mapg_robot.grounding.orchestrator.degrade import segment_end
    from mapg_robot.grounding.orchestrator.parser import ParseOutcome, _Parser

    try:
        t = _Parser(text).t
    except Fail:
        return None
    starts = [k for k in range(1, len(t)) if t.match_any(k, lx.PRED_PHRASES) and t.at(k - 1) not in ("the", "a")]
    for k in starts[:6]:
        for end in (len(t), segment_end(t, k + 1)):
            words = [w for w in t.toks[k:end]]
            try:
                lead = "what is " if t.at(0) in ("what", "which") else "go "
                got = _Parser(lead + " ".join(words).replace(" 's", "'s"), correct=False).run()
            except Fail:
                continue
            q = got.query
            if not q.clauses:
                continue
            skipped = [w for w in t.toks[:k] + t.toks[end:] if w not in _PUNCT]
            q = ParsedQuery(query=text.strip(), type=q.type, clauses=q.clauses,
                            ignored=([" ".join(skipped)] if skipped else []) + list(q.ignored))
            return ParseOutcome(q, got.target, got.theme, got.verb)
    return None


def _salvage(text: str) -> "ParseOutcome | None":
    """Last resort: the one object the text names ("uh fridge uh thing yeah") -> near it, the rest ignored.
    Two different objects, or none, stay an error."""
    from mapg_robot.grounding.orchestrator.parser import ParseOutcome, _Parser

    p = _Parser(text)
    t, k, found = p.t, 0, []
    while k < len(t):
        np = parse_np(t, k, True) if t[k] not in _PUNCT else None
        if np is None or np.pronoun or np.viewer or np.end <= k:
            k += 1
            continue
        last = np.ref.head.split()[-1]
        said_of = t.at(k - 1) in _BE or t.at(k - 2) in _BE and t.at(k - 1) in ("very", "a", "an", "the", "so", "such")
        verb = np.ref.head in lx.NAV_VERBS or np.ref.head in lx.THEME_VERBS or np.ref.head in lx.COPULAS
        if last in lx.NOUNS and np.ref.head not in lx.FILLER_NOUNS | lx.TARGET_NOUNS and last not in phr.PART_NOUNS \
                and not said_of and not verb:                  # "you are a very good machine" says what, not where
            found.append(np)
        k = np.end
    if not found or len({n.ref.head for n in found}) > 1:
        return None
    np = found[0]
    words = [w for k2, w in enumerate(t.toks) if not np.start <= k2 < np.end and w not in _PUNCT]
    q = ParsedQuery(query=text.strip(), type="object_to_world",
                    clauses=[Clause(predicate=room_place(np.ref), anchor=np.ref)],  # type: ignore[arg-type]
                    ignored=[" ".join(words)] if words else [])
    return ParseOutcome(q)
