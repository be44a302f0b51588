"""Quantities in the embedded Orchestrator's word lists: units (to metres, exact fractions), number words,
fractions, vague quantities ("a couple of" ~ 2, "a few" ~ 3) and hedges ("about", "or so"). Re-exported by
lexicon.py, which keeps the other tables."""

from __future__ import annotations

from fractions import Fraction

Phrase = tuple[str, ...]


def _p(*texts: str) -> list[Phrase]:
    return [tuple(t.split()) for t in texts]


UNITS: dict[str, Fraction] = {}
for _names, _factor in (
    (("m", "meter", "meters", "metre", "metres", "mtr", "mtrs", "mt", "mts", "meter s"), Fraction(1)),
    (("cm", "cms", "centimeter", "centimeters", "centimetre", "centimetres", "centi"), Fraction(1, 100)),
    (("mm", "millimeter", "millimeters", "millimetre", "millimetres"), Fraction(1, 1000)),
    (("dm", "decimeter", "decimeters", "decimetre", "decimetres"), Fraction(1, 10)),
    (("km", "kilometer", "kilometers", "kilometre", "kilometres"), Fraction(1000)),
    (("ft", "foot", "feet", "feets", "foots"), Fraction(3048, 10000)),
    (("in", "inch", "inches", "ins"), Fraction(254, 10000)),
    (("yd", "yds", "yard", "yards"), Fraction(9144, 10000)),
):
    for _n in _names:
        UNITS[_n] = _factor
UNIT_SYMBOL = {Fraction(1): "m", Fraction(1, 100): "cm", Fraction(1, 1000): "mm", Fraction(1, 10): "dm",
               Fraction(1000): "km", Fraction(3048, 10000): "ft", Fraction(254, 10000): "in",
               Fraction(9144, 10000): "yd"}

NUMBER_WORDS: dict[str, int] = {w: i for i, w in enumerate(
    "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen sixteen "
    "seventeen eighteen nineteen".split())}
NUMBER_WORDS.update({"twenty": 20, "thirty": 30, "forty": 40, "fourty": 40, "fifty": 50, "sixty": 60, "seventy": 70,
                     "eighty": 80, "ninety": 90})
MULTIPLIERS = {"hundred": 100, "thousand": 1000}
FRACTION_WORDS: dict[str, Fraction] = {"half": Fraction(1, 2), "halves": Fraction(1, 2), "quarter": Fraction(1, 4),
                                       "quarters": Fraction(1, 4), "third": Fraction(1, 3), "thirds": Fraction(1, 3),
                                       "fourth": Fraction(1, 4), "fourths": Fraction(1, 4),
                                       "fifth": Fraction(1, 5), "tenth": Fraction(1, 10), "tenths": Fraction(1, 10)}
#: "a couple of meters" ~ 2 and "a few" ~ 3: vague quantities, always hedged.
VAGUE_QUANTITIES: dict[Phrase, Fraction] = {ph: v for v, texts in (
    (Fraction(2), ("a couple of", "a couple", "couple of", "couple", "a pair of")),
    (Fraction(3), ("a few", "few", "several", "a handful of")),
) for ph in _p(*texts)}
HEDGES_BEFORE: set[Phrase] = set(_p(
    "about", "around", "roughly", "approximately", "approx", "appr", "circa", "ca", "some", "nearly", "almost",
    "close to", "approximatly", "aproximately", "aprox", "roughly about", "just about", "more or less",
    "something like", "maybe", "perhaps", "like", "give or take", "around about", "in the region of",
    "on the order of", "just over", "just under", "a little over", "a little under", "a bit over", "a bit under",
    "a little more than", "a little less than", "a bit more than", "a bit less than", "slightly more than",
    "slightly less than", "at least", "at most", "up to", "no more than", "no less than", "not more than",
    "an estimated", "estimated", "abt", "approximate", "roughly around", "somewhere around", "somewhere about",
    "about roughly", "vaguely", "almost exactly", "about maybe", "minimum", "a minimum of", "at minimum", "min"))
EXACT_BEFORE: set[Phrase] = set(_p("exactly", "precisely", "just", "a distance of", "at a distance of", "at",
                                   "a good", "a full", "full", "an exact", "exact", "a total of", "by", "distance", "distance of",
                                   "at the distance", "the distance", "at distance", "at distance of", "in distance of",
                                   "in a distance of", "on a distance of", "on distance of",
                                   "a distance", "with distance", "with a distance of", "keeping a distance of",
                                   "with distance of", "keep distance", "keep a distance of"))
HEDGES_AFTER: set[Phrase] = set(_p("or so", "ish", "at least", "minimum", "at minimum", "or thereabouts", "give or take", "more or less", "roughly",
                                   "approximately", "approx", "or around that", "or something", "or about that",
                                   "and a bit", "and a little", "or thereabout"))
