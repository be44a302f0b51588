"""What a command text must be before any backend parses it, and what its distances may be after.

One sentence per refusal (ParseError), never a silent guess:
- longer than MAX_CHARS: refused (a command names one goal; 10 kB of text is a paste accident);
- control characters: replaced by spaces (a terminal or a speech front end leaks them);
- no Latin letter at all: refused, naming the text (the embedded parser reads English);
- a negative, NaN or infinite distance ("-2 m", "minus 2 metres", "nan m"): refused;
- arithmetic-looking or absurd numbers ("1/0", "0/0", "3+4 m", a 400-digit number): refused, naming them;
- scientific notation ("1e3 m"): read as the number it is; beyond MAX_DISTANCE_M refused;
- a parsed distance beyond MAX_DISTANCE_M (any backend): refused.
"""

from __future__ import annotations

import re
import unicodedata

from mapg_robot.grounding.clauses import ParsedQuery
from mapg_robot.grounding.orchestrator.errors import ParseError
from mapg_robot.grounding.orchestrator.schema import MAX_DISTANCE_M

MAX_CHARS = 1000
_UNIT = r"(?:m|cm|mm|ft|in|yd|meters?|metres?|centimet(?:er|re)s?|millimet(?:er|re)s?|feet|foot|inch(?:es)?|yards?)\b"
_NEGATIVE = re.compile(r"(?<![\w.])(?<!\d\s)[-−]\s*(\d+(?:[.,]\d+)?\s*" + _UNIT + ")", re.IGNORECASE)
_NOT_A_NUMBER = re.compile(r"\b(nan|inf|infinity|infinite)\s*" + _UNIT, re.IGNORECASE)
_NEGATIVE_WORD = re.compile(r"\b(?:minus|negative)\s+(?:(?:\d[\d.,]*|[a-z]+)\s*(?:m|cm|mm|ft|in|yd|met|cent|mill|fe|fo|inch|yard)"
                            r"[a-z]*\b|\d[\d.,]*\s*(?:$|[,.;]|(?:to|left|right|behind|from|away|north|south|east|west|"
                            r"towards|in|of|before|past)\b))", re.IGNORECASE)   # (not "the minus 80 freezer": its name)
_ZERO_DENOMINATOR = re.compile(r"(?<![\w.])\d+\s*/\s*0+(?![\d.])")
_ARITHMETIC = re.compile(r"(?<![\w.])\d+(?:\.\d+)?\s*[+*×^]\s*\d+(?:\.\d+)?\s*" + _UNIT, re.IGNORECASE)
_HUGE = re.compile(r"(?<![\w.])0*[1-9]\d{6,}")  # seven or more significant integer digits: no room is 1,000 km
_SCIENTIFIC = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?)e([+-]?\d+)\b", re.IGNORECASE)
_EXAMPLE = ["go 2 m to the right of the fridge"]


def _short(text: str, n: int = 60) -> str:
    t = " ".join(text.split())
    return t if len(t) <= n else t[: n - 1] + "…"


def _plain_number(m: re.Match[str]) -> str:
    mant, exp = m.group(1), int(m.group(2))
    if exp > 6:
        raise ParseError(f"'{m.group(0)}' is too far: a command can ask for at most {MAX_DISTANCE_M:g} m",
                         [], m.string)
    return f"{float(mant) * 10.0 ** exp:.6f}".rstrip("0").rstrip(".")


def clean_text(text: str) -> str:
    """The text with control characters replaced and scientific numbers written out; raises ParseError."""
    if len(text) > MAX_CHARS:
        raise ParseError(f"the command is {len(text):,} characters long; say one goal in at most {MAX_CHARS} "
                         "characters", _EXAMPLE, text[:MAX_CHARS], examples=True)
    text = "".join(" " if unicodedata.category(c) in ("Cc", "Cf") else c for c in text)
    if text.strip() and not any(c.isascii() and c.isalpha() for c in text):
        raise ParseError(f"the command '{_short(text)}' has no English word; the embedded parser reads English "
                         "(an LLM backend can be configured for other languages)", _EXAMPLE, text, examples=True)
    m = _NEGATIVE.search(text) or _NEGATIVE_WORD.search(text)
    if m:
        raise ParseError(f"a distance cannot be negative ('{_short(m.group(0))}'); name the side instead, for "
                         "example '2 m to the left of the sofa'", [], text)
    m = _ZERO_DENOMINATOR.search(text) or _ARITHMETIC.search(text)
    if m:
        raise ParseError(f"'{_short(m.group(0))}' is not a distance I can use; give one number of metres, for "
                         "example '1.5 m'", [], text)
    m = _HUGE.search(text)
    if m:
        raise ParseError(f"'{_short(m.group(0), 20)}' is too large a number for a command; a command can ask for "
                         f"at most {MAX_DISTANCE_M:g} m", [], text)
    m = _NOT_A_NUMBER.search(text)
    if m:
        raise ParseError(f"'{m.group(0)}' is not a distance; give a number of metres", [], text)
    return _SCIENTIFIC.sub(_plain_number, text)


def check_distances(q: ParsedQuery) -> ParsedQuery:
    """Refuse a parsed distance beyond MAX_DISTANCE_M (the map is never that large)."""
    for c in q.clauses:
        if c.distance_m is not None and c.distance_m > MAX_DISTANCE_M:
            raise ParseError(f"{c.distance_m:g} m is too far: a command can ask for at most {MAX_DISTANCE_M:g} m",
                             [], q.query)
    return q
