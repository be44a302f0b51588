"""The antecedent an aside gives a pronoun of the command ("There's a puddle by the sink, go 1 m from it", "The
manager said the heater by the lift needs fixing, so wait by it"): the thing or the place the aside introduced,
not its subject when something follows it, re-read in place of the pronoun (context.py segments the text)."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.context import _JOINERS, segments
from mapg_robot.grounding.orchestrator.sentence_kinds import _DISCOURSE, _PERSON_SUBJECTS, _finite, command_at, finite_at, statement
from mapg_robot.grounding.orchestrator.tokens import Tokens


def _context_nps(t: Tokens, a: int, b: int) -> tuple[list[str] | None, list[str] | None]:
    """(the thing, the place) an aside introduces: "there's a red chair by the window" -> (a red chair by the
    window, the window); "I left my keys on the table" -> (my keys on the table, the table); "the night shift left
    the cart in the hall" -> the cart (a subject is what an aside is about only when nothing follows it, or when the
    aside says where it is: "the assembly point is west of the car park" -> the assembly point west of it)."""
    from mapg_robot.grounding.orchestrator.noun_phrase import parse_np
    from mapg_robot.grounding.orchestrator.wn_nouns import is_person

    sub = Tokens(t.toks[:b])
    thing = place = None
    subject = 0         # the end of a thing that is the subject ("the night shift left the cart ..."): a later one wins
    for k in range(a, b):
        ph = sub.match_any(k, lx.PRED_PHRASES)
        if ph and k > a and sub.at(k - 1) not in _PERSON_SUBJECTS:       # "on the table" (not "I left")
            np = parse_np(sub, k + len(ph), False)
            aimed = str(lx.PRED_PHRASES[ph]).split(":")[-1] in _SAID_WITH_THERE
            if np is not None and not np.pronoun and not np.viewer and (np.known or aimed and np.has_det):
                place = t.toks[k + len(ph):np.end]
                np2 = parse_np(sub, np.end + 1, False) if ph == ("between",) and sub.at(np.end) == "and" else None
                if np2 is not None and not np2.pronoun and not np2.viewer:
                    place = t.toks[k:np2.end]   # "somewhere between the bed and the wardrobe": there
                elif aimed:
                    place = t.toks[k:np.end]    # "the warden told me to wait north of the car park": there
        if (thing is None or subject) and sub.at(k) in ("the", "a", "an", "my", "our", "your", "his", "her", "their",
                                                        "that", "this", "those", "these") and \
                not sub.match_any(k - 1, lx.PRED_PHRASES) and (thing is None or k >= subject):
            np = parse_np(sub, k, True)
            if np is None or np.pronoun or np.viewer or not np.ref.head:
                continue
            e = next((j for j in range(k + 2, np.end) if _verb_after_np(t, j)), np.end)
            if e < np.end:                      # "the manager said the heater ...": the manager
                np = parse_np(Tokens(t.toks[:e]), k, True)
                if np is None or np.pronoun or np.viewer or not np.ref.head:
                    continue
            if is_person(np.ref.head):
                continue
            thing = t.toks[k:e]                 # ("the heater by the lift needs fixing": the heater by the lift)
            subject = e if _finite(t.at(e) or "") and (k == _first_word(t, a) or t.at(k - 1) in _JOINERS) else 0
            if subject and t.at(e) in _BE:      # "the cold frames are along the north wall": the frames
                where = sub.match_any(e + 1, lx.PRED_PHRASES)
                at = parse_np(sub, e + 1 + len(where), True) if where else None
                if at is not None and not at.pronoun and not at.viewer:
                    thing = t.toks[k:e] + t.toks[e + 1:at.end]   # "the point is west of the car park": there
                return thing, thing if at is not None else place
    return thing, place


_BE = {"is", "are", "was", "were"}
_SAID_WITH_THERE = {"north_of", "south_of", "east_of", "west_of", "left_of", "right_of", "in_front_of", "behind"}
_CUT_LEADS = {"when", "whenever", "once", "if", "after", "before", "until", "till", "while", "as", "since"}


def _verb_after_np(t: Tokens, j: int) -> bool:
    """A verb that ends the noun phrase before it: a finite one ("said", "dropped", "needs fixing", not "left of"),
    a form of "be", or a participle before its object ("blocking the exit")."""
    w, nxt = t[j], t.at(j + 1) or ""
    return finite_at(t.toks, j) and nxt not in ("of", "side", "hand") and (w not in lx.NOUNS or nxt.endswith("ing")) or \
        w in ("is", "are", "was", "were") or \
        w.endswith("ing") and len(w) > 4 and w not in lx.NOUNS and nxt in ("the", "a", "an", "my", "your", "our")


def _first_word(t: Tokens, a: int) -> int:
    while t.at(a) in _DISCOURSE or t.at(a) in _JOINERS:
        a += 1
    return a


def aside_after_command(text: str) -> bool:
    """Whether an aside that introduces a thing comes after a request and before a pronoun of a later one ("Go to
    the utility room, the washing machine is beeping, and stand in front of it"): the pronoun names that thing
    (the nearest one said), not the request's anchor before the aside."""
    from mapg_robot.grounding.orchestrator.drafts import Fail
    from mapg_robot.grounding.orchestrator.parser import _Parser

    if not {"it", "them", "its"} & set(text.lower().replace(",", " ").replace(".", " ").split()):
        return False
    try:
        t = _Parser(text, keep_context=True).t
    except Fail:
        return False
    kinds = [("aside" if not command_at(t, a) and statement(t.toks[a:b]) and any(_context_nps(t, a, b)) else
              "command" if command_at(t, a) else "other", {"it", "them", "its"} & set(t.toks[a:b]))
             for a, b, _ in segments(t)]
    return any(k == "aside" and any(x == "command" for x, _ in kinds[:n]) and any(x == "command" and pro for x, pro in
                                                                               kinds[n + 1:])
               for n, (k, _) in enumerate(kinds))


def with_antecedent(text: str, separated: bool = False) -> "object | None":
    """Re-read a command whose pronoun names what an aside introduced ("There's a puddle by the sink, go 1 m
    from it", "I left my keys on the table, could you go there?"): the pronoun replaced by that noun phrase,
    the aside ignored. None when there is no such aside or the reading does not parse (or, `separated`, when
    the command after an aside is not set off from it by punctuation or "so"/"and": "the printer like the one by
    the window go there" is one noun phrase, not an aside)."""
    from mapg_robot.grounding.orchestrator.drafts import Fail
    from mapg_robot.grounding.orchestrator.parser import _Parser

    try:
        p = _Parser(text, keep_context=True)
    except Fail:
        return None
    t = p.t
    segs = segments(t)
    thing = place = None
    out: list[str] = []
    aside: list[str] = []
    cut_np: list[str] | None = None             # a leading clause the pre-passes cut: "when the sofa is free, sit on it"
    lead = text.lower().split()[:1]
    for cut in p.ignored:
        ct = Tokens(cut.split())
        if ct.at(0) in _CUT_LEADS and [ct.at(0)] == lead:
            th, pl = _context_nps(ct, 1, len(ct))
            cut_np = th or pl
            break
    for a, b, sep in segs:
        if not command_at(t, a) and statement(t.toks[a:b]) or t.at(b) == "?" and b < len(t) - 1:
            th, pl = _context_nps(t, a, b)
            thing, place = th or thing, pl or place
            aside.append(t.text(a, b))
            continue
        if cut_np and thing is None and place is None:
            thing = cut_np
        if separated and aside and sep is None and not (t.at(a) in ("can", "could", "would", "will") and
                                                         t.at(a + 1) == "you"):
            return None                         # ("... by the sofa can you go there": a request starts there)
        if out and sep is not None:
            out.append(t[sep])
        for k in range(a, b):
            w = t[k]
            if w == "there" and (place or thing) and t.at(k - 1) not in ("is", "are", "over", "hi", "hello", "hey"):
                said = bool(place) and bool(Tokens(place or []).match_any(0, lx.PRED_PHRASES))   # "between ..."
                out += (["to"] if t.at(k - 1) not in ("at", "to", "near", "by") and not said else []) + \
                    (place or thing or [])
            elif w in ("it", "them") and (thing or place) and t.at(k - 1) not in ("is", "make"):
                out += thing or place or []
            elif w == "its" and (thing or place):
                out += (thing or place or []) + ["'s"]
            else:
                out.append(w)
    if not out or (thing is None and place is None) or not aside and not p.ignored:
        return None
    try:
        again = _Parser(" ".join(out).replace(" 's", "'s"), correct=False)
        again.antecedent_read = True            # the aside's own words placed it: its relations stay
        got = again.run()
    except Fail:
        return None
    got.query.query = text.strip()
    got.query.ignored[:0] = aside + [c for c in p.ignored if c not in got.query.ignored]
    return got


def described(got: "object") -> "object":
    """ "There is a box on the shelf above the sink, so stand under that shelf": a demonstrative noun phrase of the
    command ("that shelf", "this microscope") with nothing said about it is the one an aside described there (its
    relations copied). `got` is a ParseOutcome; returned as it was or with the anchor completed."""
    q = got.query  # type: ignore[attr-defined]
    if not q.ignored:
        return got
    for c in q.clauses:
        for r in (c.anchor, c.anchor2):
            if r is not None and r.head in ("one", "ones") and (head := _aside_head(q.ignored)):
                r.head = head               # "the printer by the kitchen is broken, go to the one in the hall"
            if r is not None and not r.relations and r.head and any(w in ("that", "this") for w in r.text.split()[:-1]):
                rels = _described_in(r.head, q.ignored)
                if rels:
                    r.relations = rels
    return got


def _aside_head(asides: list[str]) -> str | None:
    """The kind of thing the first aside is about ("the printer next to the kitchen is broken": printer)."""
    from mapg_robot.grounding.orchestrator.drafts import Fail
    from mapg_robot.grounding.orchestrator.parser import _Parser

    toks = asides[0].split()
    k = next((n for n, w in enumerate(toks) if w in ("the", "a", "an", "my", "our", "your")), None)
    if k is None:
        return None
    try:
        seen = _Parser("go to " + " ".join(toks[k:]), correct=False).run().query.clauses
    except Fail:
        return None
    head = seen[0].anchor.head if seen and seen[0].anchor is not None else None
    return head if head and head not in ("one", "ones", "viewer") else None


def _described_in(head: str, asides: list[str]) -> list:
    import copy

    from mapg_robot.grounding.orchestrator.drafts import Fail
    from mapg_robot.grounding.orchestrator.parser import _Parser

    for aside in asides:
        toks = aside.split()
        for k, w in enumerate(toks):
            if w not in ("the", "a", "an") or head.split()[-1] not in toks[k + 1:k + 5]:
                continue
            try:
                seen = _Parser("go to " + " ".join(toks[k:]), correct=False).run().query.clauses
            except Fail:
                continue
            if seen and seen[0].anchor is not None and seen[0].anchor.head == head and seen[0].anchor.relations:
                return copy.deepcopy(seen[0].anchor.relations)
    return []


_SAID_LEADS = lx._p("someone said", "somebody said", "they said", "i think", "i believe", "i was told", "i heard",
                    "he said", "she said", "apparently", "i guess", "maybe", "probably")
_IT_IS = lx._p("it is", "is it", "the one", "it should be", "it might be", "it may be", "it must be", "that is", "it was")


def described_after(seg: list[str]) -> list[str] | None:
    """ "Someone said it's behind the lifts", "Is it by the security desk?", "The one next to the gift shop, I think":
    a sentence after the request that only says where its object is -> ", the one behind the lifts" (read as the
    anchor's relation); None for any other sentence."""
    from mapg_robot.grounding.orchestrator.noun_phrase import parse_np

    t, k = Tokens(seg), 0
    while t.at(k) in ("oh", "well", "and", "but", "um", "uh"):
        k += 1
    k += len(t.match_any(k, _SAID_LEADS) or ())
    k += t.at(k) == "that"
    it = t.match_any(k, _IT_IS)
    ph = t.match_any(k + len(it or ()), lx.PRED_PHRASES) if it else None
    if not ph:
        return None
    np = parse_np(t, k + len(it or ()) + len(ph), True)
    if np is None or np.pronoun or np.viewer:
        return None
    rest = [w for w in seg[np.end:] if w not in (",", ".", "?", "!")]
    if rest and Tokens(rest).match_any(0, _SAID_LEADS) is None and rest not in (["right"], ["yes"]):
        return None
    return ["the", "one"] + seg[k + len(it or ()):np.end]
