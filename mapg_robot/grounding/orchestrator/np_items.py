"""The words of a noun phrase by kind (`items`): attributes (colours and shades, "l shaped", "2 seater", ordinals,
"-ish" and "-ed" words), positional attributes ("the left chair"), counts ("two chairs") and nouns."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.numbers import is_digits, parse_number
from mapg_robot.grounding.orchestrator.tokens import Tokens

_SHAPE_NOUNS = {"shaped", "shape"}


def _number_text(t: Tokens, k: int) -> tuple[str, int]:
    got = parse_number(t, k)
    assert got is not None
    v = got[0]
    return (str(v.numerator) if v.denominator == 1 else str(float(v))), got[1]


def items(t: Tokens, i: int, j: int) -> list[tuple[str, str]]:
    """(kind, text) for the words of a noun phrase: kind in attr | noun | pos:<predicate> | count."""
    out: list[tuple[str, str]] = []
    k = i
    while k < j:
        w = t[k]
        if is_digits(w) or (w in lx.NUMBER_WORDS and not (w == "one" and k + 1 == j)):
            n, k2 = _number_text(t, k)
            if t.at(k2) in lx.SEAT_WORDS:
                word = t[k2]
                word = "seater" if word in ("seat", "seats", "seaters", "person", "people") else word
                out.append(("attr", f"{n} {word}"))
                k = k2 + 1
            else:
                out.append(("count", n))
                k = k2
            continue
        if t.at(k + 1) in _SHAPE_NOUNS and k + 1 < j:
            out.append(("attr", f"{w} shaped"))
            k += 2
            continue
        if w in lx.SHADES and t.at(k + 1) in lx.COLOURS and k + 1 < j:
            out.append(("attr", f"{w} {'grey' if t[k + 1] == 'gray' else t[k + 1]}"))
            k += 2
            continue
        if w in lx.COLOURS and t.at(k + 1) == "and" and t.at(k + 2) in lx.COLOURS and k + 2 < j:
            out.append(("attr", f"{w} and {t[k + 2]}"))
            k += 3
            continue
        if w in lx.POSITIONAL_ATTRS and k + 1 < j:
            out.append(("pos:" + lx.POSITIONAL_ATTRS[w], w))
        elif w == "first" and t.at(k + 1) == "aid":
            out.append(("noun", w))               # "the first aid kit"
        elif w in lx.ATTRIBUTES or w in lx.ORDINALS or w.endswith("ish") and len(w) > 5 or (
                w.endswith("ed") and len(w) > 4 and w not in lx.NOUNS):
            out.append(("attr", "grey" if w == "gray" else w))
        else:
            out.append(("noun", w))
        k += 1
    return out
