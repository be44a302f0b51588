"""The command grammar of a map, built directly as a compact word automaton (`fsa.Automaton`).

The phrases are the spoken subsets of the Orchestrator's lexicon (`spoken.py`: predicates and their
synonyms, distance phrases, directions, hedges, number words, units, frame cues, verbs), so every
sentence the grammar accepts is one the Orchestrator parses as typed text. Object labels, synonyms,
attributes and rooms come from the Vocabulary (the map, or the built-in catalogue). The language
([x] is optional):

    [preamble] (VERB GOTO | VERB PLACE | where is (PLACE | TARGET)) [frame cue] [please]
    GOTO   = [me|us|back] (to|towards|toward|into) TARGET
    PLACE  = [DIST] PREDICATE TARGET | DIST (from|away from) TARGET | within DIST of TARGET | [DIST] BARE
           | BETWEEN NP and TARGET | [DIST] (to|on|at|by) OWNER (left|front|...)
    TARGET = the ROOM | NP [MODIFIER NP | in the (ROOM | [ATTR] OBJECT)];   NP = the [ATTR] OBJECT
    DIST   = [HEDGE] (one | a | half a) UNIT | [HEDGE] (NUMBER [and a half | point DIGIT] | a couple of) UNITS
    NUMBER = one .. ninety nine;  OWNER = the [ATTR] OBJECT's | my | your

Each list exists once per continuation (the objects five times: target, modifier anchor, first
anchor of "between", possessive owner, "in the X"), so the automaton has a few thousand arcs for a
map of a hundred labels. Arc weights (`P`) are the grammar's prior. Homophones within a list
("bookshelf"/"book shelf") are kept once: a recogniser cannot tell them apart. Phrases with a
word that has no pronunciation are dropped and listed in `Grammar.skipped`. Pure: no decoder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

from mapg_robot.console.speech.fsa import Automaton
from mapg_robot.console.speech.spoken import lexicon_phrases
from mapg_robot.console.speech.vocabulary import Vocabulary
from mapg_robot.errors import MapgError

#: Longest phrase (words) of a vocabulary slot.
MAX_PHRASE_WORDS = 6
Pronounce = Callable[[str], "str | None"]


@dataclass(frozen=True)
class Grammar:
    """`automaton`: the command language; `words`: every word it uses; `skipped`: vocabulary phrases
    dropped (no pronunciation, or not read as an object by the Orchestrator)."""

    automaton: Automaton
    words: frozenset[str]
    skipped: tuple[str, ...]

    def accepts(self, text: str) -> bool:
        return self.automaton.accepts(text)


def _orchestrator_reads(phrase: str) -> bool:
    """True when "go to the <phrase>" parses as an object (labels such as "looking glass" collide with
    the Orchestrator's heading words and would only ever be refused)."""
    from mapg_robot.grounding.orchestrator import ParseError, parse_embedded

    try:
        return bool(parse_embedded(f"go to the {phrase}").query.clauses)
    except ParseError:
        return False


class _Lists:
    """Phrase filtering: spoken, pronounceable, one phrase per pronunciation."""

    def __init__(self, pronounce: Pronounce):
        self.pronounce = pronounce
        self.skipped: list[str] = []

    def keep(self, phrases: Iterable[str | tuple[str, ...]], note_skips: bool = False,
             max_words: int = MAX_PHRASE_WORDS, prefer: Iterable[str] = ()) -> list[str]:
        """The phrases to put in a slot; `prefer` wins a homophone tie, then fewer words, then A-Z."""
        first = set(prefer)
        norm = {" ".join(p).replace(" 's", "'s") if isinstance(p, tuple) else p for p in phrases}
        order = sorted(norm, key=lambda p: (p not in first, len(p.split()), p))
        out, seen = [], set()
        for p in order:
            ws = p.split()
            if not ws or len(ws) > max_words:
                continue
            phones = [self.pronounce(w) for w in ws]
            if any(ph is None for ph in phones):
                if note_skips:
                    self.skipped.append(p)
                continue
            key = " ".join(phones)   # type: ignore[arg-type]
            if key not in seen:
                seen.add(key)
                out.append(p)
        return out


#: The grammar's prior: the probability of each way on at a choice point (the ways at a point sum to 1;
#: the phrases of a list share their way's probability equally). Plain commands are the common case;
#: hedges, modifiers and frame cues are possible but rarer, so they do not win on weak acoustic evidence.
P = {"preamble": 0.15, "where": 0.1, "where_place": 0.5, "goto": 0.45, "vobj": 0.1,
     "dist": 0.45, "rel": 0.3, "bare": 0.05, "within": 0.05, "between": 0.1, "possessive": 0.05,
     "d_rel": 0.75, "d_atdist": 0.1, "d_bare": 0.1, "viewer": 0.3,
     "hedge": 0.15, "one": 0.25, "a": 0.1, "vague": 0.05, "zero": 0.02, "tens": 0.15, "tens_ones": 0.6,
     "half": 0.1, "point": 0.1, "after": 0.05,
     "attr": 0.2, "room": 0.15, "modifier": 0.1, "in_room": 0.05, "cue": 0.1, "please": 0.1}


def _number(a: Automaton, src: int, dst: int, w: dict[str, list[str]]) -> None:
    """two .. ninety nine ("one" is its own way: a singular unit follows it) from src to dst."""
    a.phrases(src, dst, [x for x in w["ones"] + w["teens"] if x != "one"], 1 - P["tens"])
    t = a.state()
    a.phrases(src, t, w["tens"], P["tens"])
    a.skip(t, dst, 1 - P["tens_ones"])
    a.phrases(t, dst, w["ones"], P["tens_ones"])


def _distance(a: Automaton, entry: int, exit_: int, w: dict[str, list[str]]) -> None:
    """[HEDGE] AMOUNT UNIT [or so] from entry to exit_, the unit agreeing with the amount."""
    h, num, one, n, sing, plur, x, point, zero = (a.state() for _ in range(9))
    a.skip(entry, h, 1 - P["hedge"])
    a.phrases(entry, h, w["hedge"], P["hedge"])
    a.word(h, one, "one", P["one"])
    a.phrases(h, sing, ["a", "half a"], P["a"])
    a.phrases(h, plur, w["vague"], P["vague"])
    a.word(h, zero, "zero", P["zero"])
    a.skip(h, num, 1 - P["one"] - P["a"] - P["vague"] - P["zero"])
    _number(a, num, n, w)
    a.word(zero, point, "point")
    for src, to in ((one, sing), (n, plur)):
        a.skip(src, to, 1 - P["half"] - P["point"])
        a.phrases(src, plur, ["and a half"], P["half"])
        a.word(src, point, "point", P["point"])
    a.phrases(point, plur, w["digits"])
    a.phrases(sing, x, w["unit_singular"])
    a.phrases(plur, x, w["unit_plural"])
    a.skip(x, exit_, 1 - P["after"])
    a.phrases(x, exit_, w["hedge_after"], P["after"])


def _noun_phrase(a: Automaton, entry: int, exit_: int, w: dict[str, list[str]], room_exit: int | None = None,
                 objects: str = "obj", prob: float = 1.0) -> None:
    """the [ATTR] OBJECT from entry to exit_ (and the ROOM from entry to room_exit when given)."""
    the, attr = a.state(), a.state()
    a.word(entry, the, "the", prob)
    p_room = P["room"] if room_exit is not None and w["room"] else 0.0
    a.skip(the, attr, (1 - p_room) * (1 - P["attr"]))
    if w["attr"]:
        a.phrases(the, attr, w["attr"], (1 - p_room) * P["attr"])
    a.phrases(attr, exit_, w[objects])
    if p_room:
        a.phrases(the, room_exit, w["room"], p_room)


def _word_lists(vocab: Vocabulary, ls: _Lists) -> dict[str, list[str]]:
    from mapg_robot.console.speech.spoken import SLOTS
    from mapg_robot.grounding.orchestrator import lexicon as lx

    readable = [o for o in sorted(vocab.objects) if _orchestrator_reads(o)]
    ls.skipped.extend(o for o in sorted(vocab.objects) if o not in readable)
    objects = ls.keep(readable, note_skips=True, prefer=set(vocab.labels))
    if not objects:
        raise MapgError(f"no object label of the {vocab.source} vocabulary can be pronounced, so speech has no "
                        "grammar; type the command instead")
    w = {slot: ls.keep(lexicon_phrases(slot)) for slot in SLOTS}
    w.update({
        "obj": objects,
        "poss": ls.keep(sorted({" ".join(o.split()[:-1] + [o.split()[-1] + "'s"]) for o in objects})),
        "room": ls.keep(sorted(vocab.rooms), note_skips=True),
        "attr": ls.keep(sorted(vocab.attributes), note_skips=True, max_words=2) + w["positional"],
        "ones": ls.keep(n for n, v in lx.NUMBER_WORDS.items() if 1 <= v <= 9),
        "teens": ls.keep(n for n, v in lx.NUMBER_WORDS.items() if 10 <= v <= 19),
        "tens": ls.keep(n for n, v in lx.NUMBER_WORDS.items() if v >= 20 and n != "fourty"),
        "digits": ls.keep(n for n, v in lx.NUMBER_WORDS.items() if 0 <= v <= 9),
    })
    return w


def build_grammar(vocab: Vocabulary, pronounce: Pronounce) -> Grammar:
    """The command grammar for `vocab`; `pronounce(word)` gives a word's phones or None (in the
    dictionary, or spelled from known words: `Pronouncer.phones`)."""
    ls = _Lists(pronounce)
    w = _word_lists(vocab, ls)
    a = Automaton()
    s1, verb, where, place, goto, target, after, end, cued, final = (a.state() for _ in range(10))
    a.skip(a.start, s1, 1 - P["preamble"])
    a.phrases(a.start, s1, w["preamble"], P["preamble"])
    a.phrases(s1, verb, w["verb"], 1 - P["where"])
    a.phrases(s1, where, ["where is"], P["where"])
    a.skip(where, place, P["where_place"])
    a.skip(where, target, 1 - P["where_place"])
    # GOTO = [me|us|back] to TARGET
    a.skip(verb, place, 1 - P["goto"])
    a.skip(verb, goto, P["goto"] * (1 - P["vobj"]))
    a.phrases(verb, goto, w["verb_object"], P["goto"] * P["vobj"])
    a.phrases(goto, target, w["goto_prep"])
    # PLACE
    d_in, dist, within, within_d, first, second, owner, owned = (a.state() for _ in range(8))
    a.skip(place, d_in, P["dist"])
    _distance(a, d_in, dist, w)
    a.phrases(place, target, w["predicate"], P["rel"])
    a.phrases(place, cued, w["bare"], P["bare"])
    a.phrases(dist, target, w["predicate"], P["d_rel"])
    a.phrases(dist, target, w["at_distance"], P["d_atdist"])
    a.phrases(dist, cued, w["bare"], P["d_bare"])
    a.phrases(dist, owner, w["possessive_prep"], 1 - P["d_rel"] - P["d_atdist"] - P["d_bare"])
    a.phrases(place, within, w["within"], P["within"])
    _distance(a, within, within_d, w)
    a.word(within_d, target, "of")
    a.phrases(place, first, w["between"], P["between"])
    _noun_phrase(a, first, second, w)
    a.word(second, target, "and")
    a.phrases(place, owner, w["possessive_prep"], P["possessive"])
    _noun_phrase(a, owner, owned, w, objects="poss", prob=1 - P["viewer"])
    a.phrases(owner, owned, w["viewer_owner"], P["viewer"])
    a.phrases(owned, cued, w["possessive_dir"])          # intrinsic already: no frame cue after "the sofa's left"
    # TARGET [MODIFIER NP | in the ROOM]
    _noun_phrase(a, target, after, w, room_exit=end)
    a.skip(after, end, 1 - P["modifier"] - P["in_room"])
    modified, in_room = a.state(), a.state()
    a.phrases(after, modified, [m for m in w["modifier"] if m != "in"], P["modifier"])
    _noun_phrase(a, modified, cued, w)           # no frame cue after a modified anchor: "the lamp next to
    a.word(after, in_room, "in", P["in_room"])   # the bed from my point of view" misreads "of view"
    _noun_phrase(a, in_room, cued, w, room_exit=cued)
    # [cue] [please]
    a.skip(end, cued, 1 - P["cue"])
    a.phrases(end, cued, w["frame_cue"], P["cue"])
    a.skip(cued, final, 1 - P["please"])
    a.word(cued, final, "please", P["please"])
    a.finish(final)
    return Grammar(a, a.words, tuple(ls.skipped))
