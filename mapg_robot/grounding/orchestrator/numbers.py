"""Distances in commands: digits, decimals, fractions, number words, vague quantities, hedges, units.

Values are exact (`fractions.Fraction`) until the final conversion to metres, so "3 feet" is
the float nearest to 0.9144 and "one and a half feet" the one nearest to 0.4572.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from fractions import Fraction

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.tokens import Tokens

_NUM = re.compile(r"^(?:\d+(?:\.\d+)?|\d+/\d+)$")
_HEDGE_ONLY = set(lx._p("roughly", "approximately", "approx", "more or less", "about", "somewhere", "kind of",
                        "sort of", "vaguely", "loosely", "somewhere about", "somewhere around", "around about"))


_SUB_UNITS = {"m": (Fraction(1, 100), 100), "ft": (Fraction(254, 10000), 12)}


@dataclass
class Metric:
    """A parsed distance: `value_m` None for a bare hedge ("roughly in front of")."""

    value_m: float | None
    hedged: bool
    text: str
    end: int
    unit: str = "m"


@dataclass
class UnitlessNumber:
    """A number with no unit ("go 2 right of the fridge"): the parser turns it into a ParseError."""

    value: Fraction
    text: str
    end: int


def is_digits(tok: str) -> bool:
    return bool(_NUM.match(tok))


def _number_words(t: Tokens, i: int) -> tuple[Fraction, int] | None:
    total, cur, j, seen = 0, 0, i, False
    while j < len(t):
        w = t[j]
        if w in lx.NUMBER_WORDS:
            val = lx.NUMBER_WORDS[w]
            if seen and cur % 10 == 0 and cur % 100 >= 20 and val < 10:
                cur += val            # twenty five
            elif seen and cur and not (cur % 100 == 0 and val < 100):
                break                 # "two three" is not one number
            else:
                cur += val
            seen, j = True, j + 1
        elif w in lx.MULTIPLIERS and (seen or t.at(j - 1) in ("a", "one")):
            cur = max(cur, 1) * lx.MULTIPLIERS[w]
            if w == "thousand":
                total, cur = total + cur, 0
            seen, j = True, j + 1
        elif w == "and" and seen and cur >= 100 and t.at(j + 1) in lx.NUMBER_WORDS:
            j += 1
        else:
            break
    if not seen:
        return None
    value = Fraction(total + cur)
    if t.at(j) == "point":                 # one point five
        digits, k = "", j + 1
        while k < len(t) and (t[k] in lx.NUMBER_WORDS and lx.NUMBER_WORDS[t[k]] < 10 or t[k].isdigit()):
            digits += str(lx.NUMBER_WORDS.get(t[k], t[k]))
            k += 1
        if digits:
            value += Fraction(int(digits), 10 ** len(digits))
            j = k
    return value, j


def parse_number(t: Tokens, i: int) -> tuple[Fraction, int] | None:
    """A number at i: "2", "1.5", "1 1/2", "two", "twenty five", "one point five", "a hundred", "point five"."""
    w = t.at(i)
    if w and is_digits(w):
        value, j = Fraction(w), i + 1
        if "/" not in w and "." not in w and t.at(j) and "/" in t.at(j) and is_digits(t.at(j)):
            value, j = value + Fraction(t[j]), j + 1
        if t.at(j) == "point" and t.at(j + 1) and t.at(j + 1).isdigit():
            value, j = value + Fraction(f"0.{t[j + 1]}"), j + 2
        return value, j
    if w == "point" and t.at(i + 1) and (t.at(i + 1).isdigit() or t.at(i + 1) in lx.NUMBER_WORDS):
        got = _number_words(t, i + 1) if not t.at(i + 1).isdigit() else (Fraction(int(t[i + 1])), i + 2)
        if got:
            digits = str(int(got[0]))
            return Fraction(int(digits), 10 ** len(digits)), got[1]
    if w in ("a", "an") and t.at(i + 1) in lx.MULTIPLIERS:
        return _number_words(t, i + 1)
    return _number_words(t, i)


def _fraction_suffix(t: Tokens, j: int) -> tuple[Fraction, int]:
    """ "and a half", "and a quarter", "and three quarters", "and one half" after a whole number."""
    if t.at(j) != "and":
        return Fraction(0), j
    k = j + 1
    n = Fraction(1)
    if t.at(k) in ("a", "an", "one"):
        k += 1
    elif t.at(k) in lx.NUMBER_WORDS:
        n, k = Fraction(lx.NUMBER_WORDS[t[k]]), k + 1
    if t.at(k) in lx.FRACTION_WORDS:
        return n * lx.FRACTION_WORDS[t[k]], k + 1
    return Fraction(0), j


def _unit_at(t: Tokens, j: int) -> tuple[Fraction, str, int] | None:
    w = t.at(j)
    if w is None or w not in lx.UNITS:
        return None
    if w == "in":   # inches, unless "in" starts a relation: "2 in front of", "2 in the kitchen"
        ph = t.match_any(j, lx.PRED_PHRASES)
        if ph and len(ph) > 1 or t.at(j + 1) in lx.DETERMINERS or t.at(j + 1) in lx.ROOM_WORDS or \
                t.at(j + 1) in lx.ORDINALS:
            return None                 # ("table 4 in room 2": a room, not inches)
    if w == "m" and t.at(j + 1) == "s":
        return lx.UNITS[w], "m", j + 2
    return lx.UNITS[w], lx.UNIT_SYMBOL[lx.UNITS[w]], j + 1


_ONE_UNITS = {"meter", "metre", "foot", "yard", "inch", "centimeter", "centimetre"}


def _quantity(t: Tokens, i: int) -> tuple[Fraction, Fraction, str, int, bool] | UnitlessNumber | None:
    """(amount, unit factor, unit symbol, end, vague) at i."""
    vague = t.match_any(i, lx.VAGUE_QUANTITIES)
    if vague:
        j = i + len(vague)
        if t.at(j) == "of":
            j += 1
        u = _unit_at(t, j)
        if u:
            return lx.VAGUE_QUANTITIES[vague], u[0], u[1], u[2], True
    # fraction first: "half a meter", "a quarter of a meter", "three quarters of a metre", "one half meter"
    j, mult = i, Fraction(1)
    if t.at(j) in ("a", "an", "one"):
        j += 1
    elif t.at(j) in lx.NUMBER_WORDS and t.at(j + 1) in lx.FRACTION_WORDS:
        mult, j = Fraction(lx.NUMBER_WORDS[t[j]]), j + 1
    w = t.at(j)
    if w in lx.FRACTION_WORDS and (w in ("half", "halves", "quarter", "quarters", "third", "thirds") or j > i):
        frac, k = mult * lx.FRACTION_WORDS[w], j + 1
        if t.at(k) == "of":
            k += 1
        if t.at(k) in ("a", "an", "the", "one"):
            k += 1
        u = _unit_at(t, k)
        if u:
            return frac, u[0], u[1], u[2], False
    # "about metre from", "stop foot from the door": the article dropped (one unit)
    if t.at(i) in _ONE_UNITS and t.at(i + 1) in ("from", "away", "to", "behind", "left", "right", "past", "in") and \
            (t.at(i - 1) in lx.NAV_VERBS or (t.at(i - 1),) in lx.HEDGES_BEFORE) and not (
                t.at(i + 1) == "in" and t.at(i + 2) == "front") or \
            t.at(i) in _ONE_UNITS and t.at(i + 1) == "in" and t.at(i + 2) == "front" and \
            (t.at(i - 1),) in lx.HEDGES_BEFORE:
        u = _unit_at(t, i)
        if u:
            return Fraction(1), u[0], u[1], u[2], False
    # "a meter", "a meter and a half", "an inch"
    if t.at(i) in ("a", "an") and t.at(i + 1) not in lx.MULTIPLIERS:
        u = _unit_at(t, i + 1)
        if not u:
            return None
        extra, k = _fraction_suffix(t, u[2])
        return 1 + extra, u[0], u[1], k, False
    got = parse_number(t, i)
    if not got:
        return None
    value, j = got
    extra, j = _fraction_suffix(t, j)
    value += extra
    if t.at(j) in ("to", "or") and parse_number(t, j + 1):          # 2 to 3 m, 2 or 3 feet
        hi, k = parse_number(t, j + 1)  # type: ignore[misc]
        u = _unit_at(t, k)
        if u and hi >= value:
            return (value + hi) / 2, u[0], u[1], u[2], True
    u = _unit_at(t, j)
    if not u:
        if t.at(j) in lx.SEAT_WORDS or t.at(j) in ("th", "st", "nd", "rd"):
            return None
        return UnitlessNumber(value, t.text(i, j), j)
    factor, sym, j = u
    extra, j = _fraction_suffix(t, j)                                # two meters and a half
    amount = (value + extra) * factor
    k = j + (1 if t.at(j) == "and" else 0)                           # 1 m 20 cm, 5 feet 6 inches
    got2 = parse_number(t, k)
    if got2:
        u2 = _unit_at(t, got2[1])
        if u2 and u2[0] < factor:
            return amount + got2[0] * u2[0], Fraction(1), sym, u2[2], False
        sub = _SUB_UNITS.get(sym)                                    # "1 m 50", "one metre twenty", "5 feet 6"
        if sub and k == j and not u2 and 0 < got2[0] < sub[1] and got2[0].denominator == 1 and \
                t.at(got2[1]) not in ("to", "or", "and", "by"):
            return amount + got2[0] * sub[0], Fraction(1), sym, got2[1], False
    return amount, Fraction(1), sym, j, False


def parse_metric(t: Tokens, i: int) -> Metric | UnitlessNumber | None:
    """A distance at i with its hedges ("about 2 m", "a couple of meters", "2 m or so"), or None."""
    hedged, j = False, i
    while True:
        h = t.match_any(j, lx.HEDGES_BEFORE)
        e = t.match_any(j, lx.EXACT_BEFORE)
        if h and (not e or len(h) >= len(e)):
            hedged, j = True, j + len(h)
        elif e:
            j += len(e)
        else:
            break
    q = _quantity(t, j)
    if q is None:
        if hedged and j > i and t.match_any(i, _HEDGE_ONLY) and len(t.match_any(i, _HEDGE_ONLY)) == j - i:
            return Metric(None, True, t.text(i, j), j)
        return None
    if isinstance(q, UnitlessNumber):
        return q
    amount, factor, sym, end, vague = q
    if t.at(end) == "or" and (t.at(end + 1) in lx.NUMBER_WORDS or is_digits(t.at(end + 1) or "")):
        other = parse_number(t, end + 1)        # "a metre or two": between the two, hedged
        if other and other[0] > 0 and t.at(other[1]) not in lx.UNITS:
            unit = next((f for f, name in lx.UNIT_SYMBOL.items() if name == sym), Fraction(1))
            amount, end, vague = (amount * factor + other[0] * unit) / 2, other[1], True
            factor = Fraction(1)
    h = t.match_any(end, lx.HEDGES_AFTER)
    if h:
        hedged, end = True, end + len(h)
    return Metric(float(amount * factor), hedged or vague, t.text(i, end), end, sym)


def format_distance(m: float) -> str:
    """ "2 m", "0.5 m", "1.25 m" for suggestions."""
    return f"{m:.3g} m" if m < 10 else f"{m:.4g} m"
