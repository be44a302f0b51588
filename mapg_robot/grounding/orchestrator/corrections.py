"""Self-corrections (issue 12 item 1): "X no wait Y" keeps Y in place of the X of the same kind (predicate,
distance, noun phrase, verb): "the sofa no wait the armchair" -> "the armchair", "go left no right of the desk"
-> "go right of the desk", "about half a metre no a metre" -> "a metre", "two metres, three, make it three" ->
"three m", "the blue chair, no, the other one" -> "the other chair"; a retraction and its reason ("hang on, not
the printer, it is jammed, ...") are skipped up to the new choice."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.word_classes import _DETS, _NP_LEFT, PUNCT, _kind, _verb
from mapg_robot.grounding.orchestrator.numbers import Metric, is_digits, parse_metric
from mapg_robot.grounding.orchestrator.tokens import Tokens

_CORRECTION_MARKERS = lx._p("no wait", "no sorry", "no no", "wait no", "sorry no", "no ,", "sorry ,", "i mean",
                            "or rather", "actually no", "actually", "no", "sorry", "oops", "i meant", "rather",
                            "make that", "scratch that", "correction", "change that to", "i mean to say",
                            "i meant to say", "let me rephrase", "my mistake", "my bad", "strike that", "or no",
                            "scrap that", "forget that", "make it", "hang on", "hold on", "say", "let us say",
                            "or actually", "or make that", "well actually", "no actually")
_ADVERBS = {"just", "please", "instead", "simply", "then", "now", "kindly"}
_PAUSE_MARKERS = {("hang", "on"), ("hold", "on")}       # a marker only before a pause: "hang on, ..."
_NOT_CORRECTED = {"more", "less", "closer", "further", "farther", "nearer", "later", "one", "need", "problem",
                  "thanks", "matter"}


def _rewind(t: Tokens, end: int, kind: str) -> int | None:
    """Where the words that a correction replaces begin (the last start of the same kind before `end`)."""
    if kind == "noun":                          # the start of the noun phrase said last
        p = end
        while p > 0 and t[p - 1] not in _NP_LEFT and t[p - 1] not in PUNCT and not _verb(t[p - 1]):
            p -= 1
        return p if p < end and p > 0 else None
    last = None
    k = 0
    while k < end:
        w = t[k]
        if kind == "pred":
            ph = t.match_any(k, lx.PRED_PHRASES) or t.match_any(k, lx.BARE_DIRECTIONS)
            if ph:
                last, k = k, k + len(ph)
                continue
        elif kind == "metric" and (is_digits(w) or w in lx.NUMBER_WORDS):
            last = k
        elif kind == "np" and w in _DETS or kind == "ordinal" and w in lx.ORDINALS:
            last = k
        elif kind == "verb" and _verb(w):
            last = k
        k += 1
    return last


def _after_marker(toks: list[str]) -> list[str]:
    """ "go to the bed uh the foot of the bed I mean": a correction marker said after the corrected words is
    moved before them ("go to the bed I mean the foot of the bed")."""
    for k in range(2, len(toks) - 1):
        if toks[k:k + 2] not in (["i", "mean"], ["i", "meant"]) or k + 2 < len(toks) and toks[k + 2] not in PUNCT:
            continue
        dets = [d for d in range(1, k) if toks[d] in _DETS and toks[d - 1] not in _DETS and toks[d - 1] != "of"]
        if len(dets) >= 2:
            d = dets[-1]
            return toks[:d] + ["i", "mean"] + toks[d:k] + toks[k + 2:]
    return toks


def _past_retraction(t: Tokens, j: int) -> int:
    """After a correction marker, the words that only take the old choice back or say why ("hang on, not the
    printer, it is jammed, wait by ...", "actually the van is coming, do not park there, park ..."): skipped
    up to the segment that says the new choice."""
    from mapg_robot.grounding.orchestrator.sentence_kinds import statement

    while True:
        e = j
        while e < len(t) and t[e] not in PUNCT:
            e += 1
        if e >= len(t) - 1:
            return j
        seg = t.toks[j:e]
        if not (seg and (seg[0] == "not" or seg[:2] == ["do", "not"] or statement(seg))):
            return j
        k = e
        while t.at(k) in PUNCT:
            k += 1
        if t.at(k) is None:
            return j
        j = k


def _metric_correction(t: Tokens, b: int, j: int) -> list[str] | None:
    """ "about half a metre no a metre from X", "two metres, three, make it three": the distance said last
    before the marker (at b) takes the corrected amount; a bare number keeps the old unit."""
    new = parse_metric(t, j)
    if new is None or isinstance(new, Metric) and new.value_m is None:
        return None
    old: tuple[int, Metric] | None = None
    k = 0
    while k < b:
        m = parse_metric(t, k)
        if isinstance(m, Metric) and m.value_m is not None and m.end <= b:
            old, k = (k, m), m.end
            continue
        k += 1
    if old is None:
        return None
    s, om = old
    alone = t.at(new.end) is None or t.at(new.end) in PUNCT or t.at(new.end) in ("and", "but", "then")
    if isinstance(new, Metric) and not alone:
        return t.toks[:s] + t.toks[j:]          # "about half a metre no a metre from the oven"
    while not isinstance(new, Metric) and isinstance(parse_metric(t, s + 1), Metric) and \
            parse_metric(t, s + 1).end == om.end:  # type: ignore[union-attr]
        s += 1                                  # keep the old hedge ("about two metres" -> "about three m")
    mid = t.toks[om.end:b]
    while mid and (mid[-1] in PUNCT or mid[-1] in lx.NUMBER_WORDS or is_digits(mid[-1])):
        mid.pop()                               # the amount echoed before the marker: ", three, make it three"
    unit = [] if isinstance(new, Metric) else [om.unit]
    rest = t.toks[new.end:]
    if not mid and rest[:1] == [","] and (len(rest) < 2 or rest[1] not in ("and", "but", "then")):
        rest = rest[1:]                         # "about two metres, say three metres, from the oven"
    return t.toks[:s] + t.toks[j:new.end] + unit + mid + rest         # the new amount in the old one's place


def _one_named(t: Tokens, start: int, b: int, j: int) -> list[str]:
    """ "the blue chair, no, the other one": the corrected "one" is the noun said before (the tokens from j)."""
    from mapg_robot.grounding.orchestrator.noun_phrase import parse_np

    k = next((n for n in range(j, min(j + 4, len(t))) if t[n] in ("one", "ones")), None)
    if k is None or t.at(k + 1) not in (None, *PUNCT, "and", "by", "near", "next", "in", "on", "from", "with"):
        return t.toks[j:]
    old = parse_np(Tokens(t.toks[start:b]), 0, False)
    if old is None or old.pronoun or old.viewer or not old.ref.head or old.ref.head in ("one", "ones"):
        return t.toks[j:]
    return t.toks[j:k] + old.ref.head.split() + t.toks[k + 1:]


def self_corrections(toks: list[str]) -> list[str]:
    """ "X no wait Y" -> Y replaces the X of the same kind (predicate, distance, noun phrase, verb)."""
    if "mean" in toks or "meant" in toks:
        toks = _after_marker(toks)
    for _ in range(4):
        t = Tokens(toks)
        done = True
        for k in range(1, len(toks)):
            m = t.match_any(k, _CORRECTION_MARKERS)
            if not m:
                continue
            j = k + len(m)
            while t.at(j) in PUNCT or t.match_any(j, _CORRECTION_MARKERS):
                j += len(t.match_any(j, _CORRECTION_MARKERS) or ("",))
            if m[0] in ("no", "sorry", "rather") and (t.at(j) in _NOT_CORRECTED or t.at(k - 1) in ("say",)):
                continue
            if m in _PAUSE_MARKERS and t.at(k + 2) not in PUNCT and t.at(k + 2) not in ("not", "no", "sorry", "actually",
                                                                                       "i", "it", "that", "wait"):
                continue
            j = _past_retraction(t, j)
            while t.at(j) in _ADVERBS and _kind(t, j + 1) == "verb":
                j += 1                          # "actually no, just leave it at ...": the new verb
            kind = _kind(t, j)
            if kind is None or m in (("make", "it"), ("say",), ("let", "us", "say")) and kind != "metric" or \
                    m[-1] == "say" and t.at(k - 1) not in PUNCT:
                continue
            b = k
            while b > 0 and toks[b - 1] in PUNCT:
                b -= 1
            if kind == "metric":
                fixed = _metric_correction(t, b, j)
                if fixed is None and m[-1] == "say":
                    fixed = toks[:k] + toks[j:]     # ", say a metre from it": the distance said first
                if fixed is not None:
                    toks = fixed
                    done = False
                    break
            start = _rewind(t, b, kind)
            if start is None:
                if m == ("actually",):
                    toks = toks[:k] + toks[j:]
                    done = False
                    break
                continue
            toks = toks[:start] + (_one_named(t, start, b, j) if kind == "np" else toks[j:])
            done = False
            break
        if done:
            break
    return toks
