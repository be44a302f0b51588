"""A JSGF grammar of robot commands from a Vocabulary and the Orchestrator's word lists.

The predicates, distance phrases, bare directions, hedges, number words, units,
verbs and preambles are the embedded Orchestrator's (`grounding/orchestrator/lexicon.py`), so
every sentence the grammar accepts is one the Orchestrator parses the same way as typed text.
Object labels, synonyms, attributes and rooms come from the Vocabulary (the map, or the
built-in catalogue). Phrases with a word that has no pronunciation are dropped and listed in
`Grammar.skipped`. Pure: no I/O, no decoder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable

from mapg_robot.console.speech.vocabulary import Vocabulary

#: Longest phrase (in words) taken over from a lexicon list: the longer combinations the
#: lexicon generates ("over to the left hand side of") are rare in speech and only add confusions.
MAX_PHRASE_WORDS = 4
#: Spoken unit names (the lexicon's abbreviations "m", "cm", "ft" and typo forms are not spoken).
_MIN_UNIT_CHARS = 4
#: Words that are only typed, never said (kept out of the grammar).
#: Verbs an operator says to send the robot somewhere (a subset of the lexicon's NAV_VERBS).
_SPOKEN_VERBS = {"go", "move", "navigate", "drive", "head", "come", "stand", "park", "stop", "wait", "stay",
                 "approach", "find", "take", "get", "walk", "return"}
_TYPED_ONLY = {"pls", "plz", "u", "ur", "abt", "approx", "appr", "ca", "handside", "thx", "pov", "tha", "da", "teh",
               "aprox", "approximatly", "aproximately", "fourty", "feets", "foots", "lets", "wanna"}


@dataclass(frozen=True)
class Grammar:
    """`jsgf`: the grammar text (top rule `<command>`); `words`: every word it uses;
    `skipped`: vocabulary phrases dropped because a word has no pronunciation."""

    jsgf: str
    words: frozenset[str]
    skipped: tuple[str, ...]


def _alt(phrases: Iterable[str]) -> str:
    """Alternatives as a JSGF prefix tree: "to the left of | to the right of" ->
    "to the (left | right) of". The JSGF compiler does not share prefixes itself, and parallel
    copies of the same word make the FSG search slow and prone to losing the right path."""
    trie: dict = {}
    for p in set(phrases):
        node = trie
        for w in p.split():
            node = node.setdefault(w, {})
        node[""] = {}
    if not trie:
        raise ValueError("empty alternative")

    def render(node: dict) -> str:
        alts = []
        for w in sorted(k for k in node if k):
            rest = render(node[w])
            alts.append(f"{w} {rest}" if rest else w)
        if not alts:
            return ""
        body = " | ".join(alts)
        if "" in node:
            return f"[{body}]"
        return f"({body})" if len(alts) > 1 else body

    out = render(trie)
    return out


class _Builder:
    def __init__(self, speakable: Callable[[str], bool]):
        self.speakable = speakable
        self.skipped: list[str] = []
        self.words: set[str] = set()

    def keep(self, phrases: Iterable[str], note_skips: bool = False, max_words: int = MAX_PHRASE_WORDS) -> list[str]:
        out = []
        for p in phrases:
            ws = p.replace(" 's", "'s").split()      # the lexicon splits possessives off: "robot 's"
            if not ws or len(ws) > max_words or any(w in _TYPED_ONLY for w in ws):
                continue
            if all(self.speakable(w) for w in ws):
                out.append(" ".join(ws))
                self.words.update(ws)
            elif note_skips:
                self.skipped.append(p)
        return out


def _joined(phrases: Iterable[tuple[str, ...]]) -> list[str]:
    return [" ".join(p) for p in phrases]


def _orchestrator_reads(phrase: str) -> bool:
    """True when "go to the <phrase>" parses as an object (labels such as "looking glass" collide with
    the Orchestrator's heading words and would only ever be refused)."""
    from mapg_robot.grounding.orchestrator import ParseError, parse_embedded

    try:
        return bool(parse_embedded(f"go to the {phrase}").query.clauses)
    except ParseError:
        return False


def build_grammar(vocab: Vocabulary, speakable: Callable[[str], bool]) -> Grammar:
    """The command grammar for `vocab`; `speakable(word)` says whether a word can be pronounced
    (in the dictionary, or spelled from known words)."""
    from mapg_robot.grounding.orchestrator import lexicon as lx

    b = _Builder(speakable)
    readable = [o for o in sorted(vocab.objects) if _orchestrator_reads(o)]
    b.skipped.extend(o for o in sorted(vocab.objects) if o not in readable)
    objects = b.keep(readable, note_skips=True, max_words=4)
    if not objects:
        raise ValueError("no object label of the vocabulary can be pronounced")
    rooms = b.keep(sorted(vocab.rooms), note_skips=True, max_words=4)
    attrs = b.keep(sorted(vocab.attributes | set(lx.POSITIONAL_ATTRS) | {w for w in lx.ORDINALS if w.isalpha()}),
                   note_skips=True, max_words=2)
    # possessive objects "the sofa's": a word "<last word>'s" per label
    poss = b.keep(sorted({" ".join(o.split()[:-1] + [o.split()[-1] + "'s"]) for o in objects}))

    preds: dict[str, list[str]] = {"between": [], "plain": []}
    for ph, pred in lx.PRED_PHRASES.items():
        if pred == "ambiguous":
            continue
        preds["between" if pred in ("between*", "middle*") else "plain"].append(" ".join(ph))
    rel = b.keep([p for p in preds["plain"] if not p.endswith(" from") and "hand" not in p.split()])
    between = b.keep(preds["between"])
    at_dist = b.keep(_joined(lx.AT_DISTANCE_PHRASES))
    bare = b.keep(_joined(lx.BARE_DIRECTIONS))
    posdir = b.keep([p for p in _joined(lx.POSSESSIVE_DIRS) if len(p.split()) == 1])
    posprep = b.keep(sorted(lx.POSSESSIVE_PREPS))
    hedges = b.keep(_joined(lx.HEDGES_BEFORE), max_words=1)
    vague = b.keep([v for v in _joined(lx.VAGUE_QUANTITIES) if v.startswith("a ")])
    units = b.keep([u for u in lx.UNITS if len(u) >= _MIN_UNIT_CHARS and " " not in u])
    ones = b.keep([w for w, v in lx.NUMBER_WORDS.items() if 1 <= v <= 9])
    teens = b.keep([w for w, v in lx.NUMBER_WORDS.items() if 10 <= v <= 19])
    tens = b.keep([w for w, v in lx.NUMBER_WORDS.items() if v >= 20 and w != "fourty"])
    verbs = b.keep(sorted(lx.NAV_VERBS & _SPOKEN_VERBS))
    vobj = b.keep(sorted(lx.VERB_OBJECTS & {"me", "us", "over", "back"}))
    goprep = b.keep(sorted(lx.GOTO_PREPS & {"to", "towards", "toward", "into"}))
    b.keep(["and", "its", "of", "point", "where", "is", "what", "which", "object", "thing", "in", "near", "next",
            "to", "by", "within", "the", "zero"])

    rules = {
        "command": "[please] <body> [please]",
        "body": "<goto> | <verb> <place> | where is <np>",
        "goto": "<verb> [<vobj>] <goprep> <target>",
        "place": ("[<dist>] <rel> <target> | <dist> <atdist> <target> | within <dist> of <target> "
                  "| <dist> <bare> | <between> <np> and <np> | [<dist>] <posprep> <owner> <posdir>"),
        "owner": "the <poss>",
        "target": "<np>" + (" | the <room>" if rooms else ""),
        "np": "the [<attr>] <obj>",
        "dist": "[<hedge>] <amount> <unit>",
        "amount": "<num> [and a half] | <num> point <ones> | <vague> | half a | a",
        "num": "<ones> | <teens> | <tens> [<ones>]",
    }
    lists = {"verb": verbs, "vobj": vobj, "goprep": goprep,
             "rel": rel, "atdist": at_dist, "bare": bare, "between": between, "posprep": posprep, "posdir": posdir,
             "poss": poss, "attr": attrs, "obj": objects, "room": rooms, "hedge": hedges,
             "vague": vague, "unit": units, "ones": ones, "teens": teens, "tens": tens}
    lines = ["#JSGF V1.0;", "grammar mapg;", f"public <command> = {rules.pop('command')};"]
    lines += [f"<{name}> = {body};" for name, body in rules.items()]
    lines += [f"<{name}> = {_alt(items)};" for name, items in lists.items() if items]
    return Grammar("\n".join(lines) + "\n", frozenset(b.words), tuple(b.skipped))
