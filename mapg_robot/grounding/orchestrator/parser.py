"""The embedded Orchestrator: a deterministic recursive-descent parser from command text to SDCs.

    command  := preamble* [frame-cue ","] intent clause (separator clause | metric | frame-cue)*
    intent   := "where is" | "what/which [object] is" | "is there" NP | verb [theme NP] | (nothing)
    clause   := [metric] (possessive | predicate anchor [and anchor2] | "to" NP | bare-direction)
                [metric] [frame-cue]
Separators are commas and conjunctions ("and", "while staying", "but"); "between A and B"
keeps both anchors in one clause. Text that does not parse raises `Fail` (see suggest.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from mapg_robot.grounding.clauses import Clause, ParsedQuery, Referent, Relation
from mapg_robot.grounding.orchestrator import intent
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as phr
from mapg_robot.grounding.orchestrator.drafts import Draft, Fail, resolve
from mapg_robot.grounding.orchestrator.embedded import embedded_question
from mapg_robot.grounding.orchestrator.rewrite import apposition, located, merge, merge_adjacent, rewrite
from mapg_robot.grounding.orchestrator.clause import parse_clause
from mapg_robot.grounding.orchestrator.trailing import attach_trailing
from mapg_robot.grounding.orchestrator.context import context_room, drop_context
from mapg_robot.grounding.orchestrator.cues import frame_cue
from mapg_robot.grounding.orchestrator.degrade import PUNCT, segment_end
from mapg_robot.grounding.orchestrator.normalize import closed_words
from mapg_robot.grounding.orchestrator.prepasses import pre_tokens
from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase, is_content, parse_np, viewer_ref
from mapg_robot.grounding.orchestrator.numbers import Metric, UnitlessNumber, parse_metric
from mapg_robot.grounding.orchestrator.possessive import possessive
from mapg_robot.grounding.orchestrator.preamble import VISIT_VERBS as _VISIT_VERBS, particles, preamble
from mapg_robot.grounding.orchestrator.tidy import side_constraints, tidy
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.wn_nouns import lexicalized

_PUNCT = {",", ";", ":", ".", "!", "?"}
_WHERE_SKIP = {"might", "may", "shall", "must", "stays", "stay", "lies", "sits", "stands", "lie", "is", "are", "was", "would", "will", "can", "could", "should", "do", "does", "i", "we", "you", "find",
               "see", "get", "locate", "be", "exactly", "located", "situated", "it", "go", "stand", "standing",
               "sitting", "lying", "kept", "stored", "has", "have"}
_WHERE_POSTURES = {"sit", "wait", "stand", "park", "put", "leave", "hang", "stay", "meet", "go"}
_STATIVE = {"keep", "stand", "stop", "park", "wait", "stay", "be", "sit", "hold", "rest", "remain", "halt", "end", "finish"}
_DEGRADABLE = intent._DEGRADABLE
_SAID_AROUND = {"there", "here", "please", "you", "now", "then", "and", "go", "ok", "okay"}
_RESTART_VERBS = {"go", "move", "walk", "drive", "stop", "wait", "stay", "park", "stand", "come", "navigate", "head"}
_OO_VERBS = {"name", "identify", "find", "locate", "show", "tell", "list", "give", "pick", "select", "choose"}


@dataclass
class ParseOutcome:
    """The clauses plus what the command said besides them: the thing to place ("the cup") or the
    kind of object asked for ("which chair ..."), and the verb."""

    query: ParsedQuery
    target: Referent | None = None
    theme: Referent | None = None
    verb: str | None = None


class _Parser:
    def __init__(self, text: str, correct: bool = True, goal_clauses: bool = False, keep_context: bool = False):
        self.text = text
        self.keep_context = keep_context
        toks, self.ignored, self.sequenced = pre_tokens(text, correct, goal_clauses)
        self.t = Tokens(toks)
        self.i = 0
        self.qtype = "object_to_world"
        self.target: Referent | None = None
        self.theme: Referent | None = None
        self.verb: str | None = None
        self.global_frame: str | None = None
        self.global_head: str | None = None
        self.drafts: list[Draft] = []
        self.origin: Referent | None = None
        self.asked_where = False
        self.antecedent_read = False          # a re-read with the antecedent of an aside (antecedents.py)
        self.context_room: Referent | None = None     # "Mum is resting in the lounge; ..." (context.py)

    # ------------------------------------------------------------------ top level
    def run(self) -> ParseOutcome:
        if not len(self.t):
            raise Fail("the command is empty" if not self.ignored else "the command names no place or object",
                       "empty" if not self.ignored else "gibberish")
        self._sentences()
        if not self.keep_context:
            drop_context(self)
        self._unsupported()
        while True:
            start = self.i
            try:
                self._preamble()
                cue = frame_cue(self.t, self.i, None)
                if cue and cue.frame == "other":
                    self.ignored.append(cue.text)
                    self.i = cue.end
                elif cue:
                    self.global_frame, self.global_head, self.i = cue.frame, cue.head, cue.end
                    self._preamble()
                mode = self._intent()
                self._clauses(mode)
            except Fail as f:
                # a first segment that names nothing ("When you leave the lift, go ..."): skip it
                end = segment_end(self.t, start)
                if self.drafts or f.kind not in _DEGRADABLE or end >= len(self.t) - 1:
                    raise
                self._ignore(start, end)
                self.i = end + 1
                self.qtype, self.target, self.theme, self.verb = "object_to_world", None, None, None
                continue
            break
        if self.origin is not None:
            for d in self.drafts:
                if d.predicate in ("towards", "away_from") and d.anchor2 is None and d.pronoun2 is None:
                    d.anchor2, d.pronoun2, d.anchor, d.pronoun = d.anchor, d.pronoun, self.origin, None
                    break
            else:
                self.ignored.insert(0, f"from {self.origin.text}")
        context_room(self)
        drafts = rewrite(self.drafts, self.ignored, self.asked_where or self.text.lower().lstrip().startswith("where"))
        clauses: list[Clause] = tidy(resolve(drafts, self.global_frame, self.global_head, self.ignored), self.ignored)
        if self.qtype == "object_to_world" and not self.antecedent_read:
            clauses = side_constraints(clauses)     # (not a relation an aside said: "the cart is north of X")
        q = ParsedQuery(query=self.text.strip(), type=self.qtype, clauses=clauses,  # type: ignore[arg-type]
                        ignored=[w for w in self.ignored if w])
        return ParseOutcome(q, self.target, self.theme, self.verb)

    def _ignore(self, i: int, j: int) -> None:
        words = [w for w in self.t.toks[i:j] if w not in PUNCT]
        if all(w in _SAID_AROUND or lx.GERUNDS.get(w, w) in lx.NAV_VERBS for w in words):
            return                          # "behind the sofa go", "..., there wait": nothing to place
        if words:
            self.ignored.append(Tokens(words).text(0, len(words)))

    def _sentences(self) -> None:
        intent.sentences_of(self)

    def _unsupported(self) -> None:
        from mapg_robot.grounding.orchestrator.negation import unsupported

        unsupported(self)

    def _object_query(self, np_first: bool = False) -> str:
        return intent.object_query(self, np_first)

    def _has_intent(self, a: int, b: int) -> bool:
        return intent.has_intent(self, a, b)

    def rest(self, i: int | None = None) -> str:
        return self.t.text(self.i if i is None else i, len(self.t))

    def _preamble(self) -> None:
        preamble(self)

    # ------------------------------------------------------------------ intent
    def _intent(self) -> str:
        t, i = self.t, self.i
        w = t.at(i) or ""
        if w == "you" and t.at(i - 1) in phr.WANT_YOU:        # "I'd like you at the window", "I need you over by"
            self.verb, self.i = "be", i + 1
            self._particles()
            return "goto"
        if w == "from" and self.origin is None:             # "From the elevators, walk 5 m towards the break room"
            np = parse_np(t, i + 1, True)
            v = lx.GERUNDS.get(t.at(np.end) or "", t.at(np.end)) if np is not None else None
            if np is not None and not np.pronoun and not np.viewer and (t.at(np.end) == "," or v in lx.NAV_VERBS):
                self.origin, self.i = np.ref, np.end + (t.at(np.end) == ",")
                self._preamble()
                return self._intent()
        if w == "where" or w == "which" and t.at(i + 1) == "way" and t.at(i + 2) in ("is", "to", "are"):
            self.asked_where = w == "where"     # ("Ok so, where is ...": later modifiers describe the object)
            self.i += 1 + (w == "which") + (w == "which" and t.at(i + 2) == "to")   # "which way is the cafeteria"
            while t.at(self.i) in _WHERE_SKIP or t.at(self.i - 1) in ("i", "we") and t.at(self.i) in _WHERE_POSTURES:
                self.i += 1                       # "where can I sit near the window"
            return "goto_np"
        if w in ("what", "which"):
            self.qtype, self.i = "object_to_object", i + 1
            return self._object_query()
        if w in ("anything", "something") and self._clause_starts(i + 1) or \
                w in lx.TARGET_NOUNS and i == self.i and self._clause_starts(i + 1) and \
                not isinstance(parse_metric(t, i), Metric):     # "obj on shelf?" (not "one point two metres ...")
            self.qtype, self.i = "object_to_object", i + 1
            return "none"
        if w not in ("is", "are") and (k := embedded_question(t, i, self._clause_starts)) is not None:
            self.i = k                          # "find out which object is next to the sink"
            return self._intent()
        for lead in (("do", "you", "know"), ("can", "you", "tell", "me"), ("could", "you", "tell", "me"), ("i", "wonder")):
            if t.starts(i, lead) and t.at(i + len(lead)) in ("if", "whether", "what", "which", "where"):
                self.i = i + len(lead) + (t.at(i + len(lead)) in ("if", "whether"))
                return self._intent()           # "do you know if there's anything under the bed?"
        for ph in (("there", "is", "anything"), ("there", "is", "something"), ("there", "are", "any")):
            k = i + (w in ("if", "whether"))
            if t.starts(k, ph) and (k > i or t.at(i - 1) in ("if", "whether", None)):
                self.qtype, self.i = "object_to_object", k + len(ph)
                return self._object_query(np_first=True)
        for ph in (("is", "there"), ("are", "there"), ("is", "anything"), ("is", "something"), ("do", "you", "see"),
                   ("can", "you", "see"), ("do", "we", "have"), ("is", "there", "anything")):
            if t.starts(i, ph):
                self.qtype, self.i = "object_to_object", i + len(ph)
                return self._object_query(np_first=True)
        v = lx.GERUNDS.get(w, w)
        if v != w and i == self.i and lexicalized(f"{w} {t.at(i + 1)}"):
            return "bare"                       # "Loading dock.", "waiting room": a compound noun, not a verb
        if v in ("show", "tell") and t.at(i + 1) in ("me", "us") and t.at(i + 2) in ("where", "what", "which") or \
                v in ("check", "see") and t.at(i + 1) in ("what", "which"):     # "could you check what's left of X"
            self.i = i + 2 - (v in ("check", "see"))
            return self._intent()
        if v in _OO_VERBS and self._target_noun_at(i + 1 + (t.at(i + 1) == "me")):
            self.qtype, self.i = "object_to_object", i + 1 + (t.at(i + 1) == "me")
            return self._object_query(np_first=True)
        if v in ("take", "bring", "lead", "guide", "show", "escort", "get", "direct", "walk", "accompany", "drive",
                 "point") and t.at(i + 1) in ("me", "us"):
            self.verb, self.i = v, i + 2
            self._particles()
            return "goto_np"
        if v in lx.THEME_VERBS and t.at(i + 1) in ("this", "that", "these", "those") and \
                t.match_any(i + 2, lx.PRED_PHRASES) or \
                v in lx.THEME_VERBS and t.at(i + 1) in ("this", "that", "these", "those") and t.at(i + 2) in ("to", "into"):
            self.verb, self.i = v, i + 2          # "bring this to the living room table"
            self.theme = Referent(text=t[i + 1], head=t[i + 1])
            return "goto_np" if t.at(i + 2) in ("to", "into") else "goto"
        if v in lx.THEME_VERBS and t.at(i + 1) not in ("yourself", "itself", "me", "us", "you", "to", "toward",
                                                         "towards") and not self._clause_starts(i + 1) \
                and not t.match_any(i + 1, phr.INTENSIFIERS) and not t.match_any(i + 1, lx.VIEWER_WORDS):
            np = parse_np(t, i + 1, allow_relations=False)
            if np is not None and not np.viewer and (np.has_det or np.pronoun or np.known):
                if np.pronoun:
                    np.ref.head = np.pronoun
                self.verb, self.theme, self.i = v, np.ref, np.end
                self._particles()                   # "take it back to the ward", "put the cup back on the shelf"
                return "goto"
        if v in lx.NAV_VERBS or v in lx.THEME_VERBS or v in ("keep", "remain", "hang"):
            self.verb, self.i = v, i + 1
            self._particles()
            return "goto" if v in _STATIVE else "goto_np"
        if v in _VISIT_VERBS and v not in ("have", "take", "open", "close") and (
                self._clause_starts(i + 1) or t.at(i + 1) in ("on", "at") and self._clause_starts(i + 2)):
            self.verb, self.i = v, i + 1 + (t.at(i + 1) in ("on", "at") and not self._clause_starts(i + 1))
            return "goto"                     # "could you check under the bed", "look behind the sofa"
        np = parse_np(t, i + 1, allow_relations=False) if t.at(i + 1) in ("the", "a", "an") else None
        if i == self.i and w.isalpha() and w not in lx.NOUNS and w not in closed_words() and np is not None and \
                (np.known or np.ref.head in lx.FILLER_NOUNS):
            self.verb, self.i = w, i + 1          # an imperative we do not know: "mark the spot 4 ft above ..."
            return "goto_np"
        return "bare"

    def _particles(self) -> None:
        particles(self)

    def _target_noun_at(self, k: int) -> bool:
        t = self.t
        while t.at(k) in ("the", "an", "a", "any", "all", "some", "which", "what"):
            k += 1
        return t.at(k) in lx.TARGET_NOUNS or t.starts(k, ("piece", "of", "furniture"))

    def _clause_starts(self, k: int) -> bool:
        t = self.t
        if t.at(k) is None:
            return False
        m = parse_metric(t, k)
        if isinstance(m, UnitlessNumber) and is_content(t, m.end) and t.at(m.end) not in lx.PRED_PHRASES_WORDS:
            return False                          # "put two cups on the table": a count
        if isinstance(m, (Metric, UnitlessNumber)) and not (isinstance(m, Metric) and m.value_m is None):
            return True
        return bool(t.match_any(k, lx.PRED_PHRASES) or self._possessive(k))

    # ------------------------------------------------------------------ clauses
    def _clauses(self, mode: str) -> None:
        t = self.t
        first = parse_clause(self, mode)
        if first is None and not self.drafts:
            self._no_clause(mode)
        self.drafts.extend(first or [])
        while True:
            j, sep, c, punct = self.i, False, None, False
            moved = True
            while moved:
                moved = False
                while t.at(j) in _PUNCT:
                    j, sep, moved, punct = j + 1, True, True, True
                f = t.match_any(j, lx.FILLERS)
                if f and f[-1] in lx.NAV_VERBS and t.at(j + len(f)) not in (None, *_PUNCT):
                    f = None                    # "and park yourself 2 m from ...": a clause, not a filler
                if f:
                    j, moved = j + len(f), True
                cj = t.match_any(j, lx.CONJUNCTIONS)
                if cj:
                    j, sep, moved, c = j + len(cj), True, True, cj
            room_goal = bool(self.drafts) and self.drafts[-1].predicate == "in" and self.drafts[-1].implicit is False \
                and self.drafts[-1].anchor is not None and self.drafts[-1].anchor.head.split()[-1] in lx.ROOM_WORDS
            mode2 = "to" if (sep or room_goal) and t.at(j) in ("to", "into") else "none"   # "... and then to X"
            if sep and t.at(j) in ("just", "simply", "then", "also", "please", "now") and \
                    lx.GERUNDS.get(t.at(j + 1) or "", t.at(j + 1)) in lx.NAV_VERBS:
                j += 1                          # "..., and just wait in front of the counter"
            v = lx.GERUNDS.get(t.at(j) or "", t.at(j))
            if sep and v in ("look", "check", "see", "search") and self._clause_starts(j + 1):
                j += 1                          # "..., and look under the sofa": where to look is the place
                v = None
            restarted = sep and v in ("go", "move", "walk", "drive", "head", "come", "proceed", "navigate")
            if sep and (v in lx.NAV_VERBS or v in lx.THEME_VERBS or v in ("keep", "end")):
                self.i = j + 1
                if v in lx.THEME_VERBS and t.at(self.i) in ("it", "them", "this", "that"):
                    self.i += 1
                self._particles()
                j, mode2 = self.i, ("goto" if v in _STATIVE else "goto_np")
            self.i = j
            if j >= len(t) or self._trailing_copula(j):
                self.i = len(t)
                return
            if not self.drafts:
                raise Fail(f"could not understand '{self.rest()}'", "leftover")
            one = t.at(j) in ("the", "a") and (t.at(j + 1) in ("one", "ones") or t.at(j + 2) in ("one", "ones"))
            # ^ "the printer you know the one by", "the painting ... the big one in the second gallery" (no comma)
            if (sep or one) and mode2 in ("none", "to") and apposition(self):
                continue
            if attach_trailing(self, sep, c if mode2 == "none" else None):
                continue
            at = self.i
            try:
                new = parse_clause(self, mode2 if sep or mode2 == "to" else "none")
            except Fail as f:
                if f.kind not in _DEGRADABLE:
                    raise
                new = None
            v = lx.GERUNDS.get(t.at(at) or "", t.at(at))
            if new is None and v in _RESTART_VERBS and t.at(at + 1) != "'s":   # "the desk by the window - go 1 m left of it"
                self.i = at + 1
                self._particles()
                try:
                    new = parse_clause(self, "goto" if v in _STATIVE else "goto_np")
                except Fail as f:
                    if f.kind not in _DEGRADABLE:
                        raise
                    new = None
            if new is None and sep and self.drafts[-1].anchor is not None:
                np = parse_np(t, at, False)     # "bed, foot of it, wait there": the part of the last anchor
                if np is not None and np.pronoun and np.ref.part:
                    self.drafts[-1].anchor.part, self.i = np.ref.part, np.end
                    continue
            if new is None and t.at(at - 1) in ("is", "are") and t.at(at - 2) not in _PUNCT:
                np = parse_np(t, at, True)      # "in storage room is big shelf, go in front of it": an antecedent
                if np is not None and np.known and not np.pronoun and not np.viewer and \
                        (t.at(np.end) is None or t.at(np.end) in _PUNCT):
                    self.drafts.append(Draft("near", located(self.drafts, np.ref), superseded=True, phrase="named"))
                    self.i = np.end
                    continue
            if new is None:                 # words it cannot place: kept in `ignored`, up to the next boundary
                self.i = at
                end = segment_end(t, self.i + 1)
                self._ignore(self.i, end)
                self.i = end
                continue
            last = self.drafts[-1]
            n0 = new[0]
            if n0.bare and n0.distance is None and n0.predicate in ("left_of", "right_of") and len(new) == 1 and \
                    last.anchor is not None and last.anchor.ordinal is not None and t.at(at) == "on":
                last.anchor.relations.append(Relation(n0.predicate, viewer_ref()))  # type: ignore[arg-type]
                continue                    # "the third locker from the door, on the right": which one
            if (punct or self.sequenced or restarted) and n0.implicit:
                n0.step = True              # "go to the table, to the chair near it": a later step
            if merge(self, last, new, sep, c):
                continue
            if merge_adjacent(last, new, sep):
                continue
            self.drafts.extend(new)

    def _trailing_copula(self, j: int) -> bool:
        """ "where would 3 m left of the sofa be?": a final "be" (+ "located") ends a where-question."""
        t = self.t
        if not self.text.lower().lstrip().startswith("where") or t.at(j) not in ("be", "lie", "sit", "end up"):
            return False
        rest = [w for w in t.toks[j + 1:] if w not in _PUNCT]
        return all(w in ("located", "situated", "exactly", "then", "up") for w in rest)

    def _no_clause(self, mode: str) -> None:
        t = self.t
        if self.i >= len(t):
            if self.theme is not None:
                raise Fail(f"the command does not say where to {self.verb} '{self.theme.text}'", "no_place",
                           theme=self.theme.text, verb=self.verb)
            if self.verb:
                raise Fail(f"'{self.verb}' needs a place, for example 'to the fridge' or '2 m left of the sofa'",
                           "no_place")
            if self.qtype == "object_to_object":
                raise Fail("the question does not say where to look, for example 'what is to the left of the oven'",
                           "no_place")
            raise Fail("the command names no place or object", "gibberish")
        raise Fail(f"could not find a place or an object in '{self.rest()}'", "gibberish")

    def _possessive(self, k: int) -> tuple[str, NounPhrase | None, str, int] | None:
        return possessive(self.t, k)


def parse_outcome(text: str) -> ParseOutcome:
    """Parse with spelling correction; raises Fail (see intent.read); "that shelf" is the one an aside described
    (antecedents.described)."""
    from mapg_robot.grounding.orchestrator.antecedents import described

    return described(intent.read(text))  # type: ignore[return-value]
