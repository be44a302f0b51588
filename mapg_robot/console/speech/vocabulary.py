"""What the speech grammar can name: object labels, synonyms, attributes and rooms.

From a scene graph (`from_scene_graph`) or, without a map, from the simulator's object
catalogue (`builtin_vocabulary`: the common indoor objects, their synonyms, colours and rooms).
Phrases are normalised to spoken words: lower case, hyphens and underscores as spaces, digits
spelled out ("2 seater sofa" -> "two seater sofa").
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Iterable

if TYPE_CHECKING:
    from mapg_robot.scenegraph.model import SceneGraph

_DIGIT_WORDS = "zero one two three four five six seven eight nine".split()
_TEENS_TENS = {10: "ten", 11: "eleven", 12: "twelve", 13: "thirteen", 14: "fourteen", 15: "fifteen",
               16: "sixteen", 17: "seventeen", 18: "eighteen", 19: "nineteen", 20: "twenty", 30: "thirty",
               40: "forty", 50: "fifty", 60: "sixty", 70: "seventy", 80: "eighty", 90: "ninety"}


def spell_integer(n: int) -> str:
    """0..99 as words ("two", "twenty five"); larger numbers digit by digit."""
    if n < 10:
        return _DIGIT_WORDS[n]
    if n in _TEENS_TENS:
        return _TEENS_TENS[n]
    if n < 100:
        return f"{_TEENS_TENS[n // 10 * 10]} {_DIGIT_WORDS[n % 10]}"
    return " ".join(_DIGIT_WORDS[int(d)] for d in str(n))


def spoken_phrase(text: str) -> str:
    """A label as it is spoken: "L-shaped_sofa 2" -> "l shaped sofa two"; "" when nothing is left."""
    text = re.sub(r"[_\-/]+", " ", text.lower())
    text = re.sub(r"(\d+)", lambda m: f" {spell_integer(int(m.group(1)))} ", text)
    text = re.sub(r"[^a-z' ]+", " ", text)
    return " ".join(w.strip("'") for w in text.split() if w.strip("'"))


@dataclass(frozen=True)
class Vocabulary:
    """Spoken phrases for the grammar: `objects` (labels + synonyms), `attributes` (colours and
    other attribute values), `rooms` (room labels). `source` says where they came from."""

    objects: frozenset[str]
    attributes: frozenset[str] = frozenset()
    rooms: frozenset[str] = frozenset()
    source: str = "builtin"
    labels: tuple[str, ...] = field(default=(), compare=False)

    @property
    def key(self) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
        """Cache key of the grammar: the sorted phrase sets (the map's positions do not matter)."""
        return tuple(sorted(self.objects)), tuple(sorted(self.attributes)), tuple(sorted(self.rooms))

    @property
    def completions(self) -> list[str]:
        """Object and room phrases for tab completion, sorted."""
        return sorted(self.objects | self.rooms)


def _clean(phrases: Iterable[str]) -> frozenset[str]:
    return frozenset(p for p in (spoken_phrase(x) for x in phrases) if p)


def from_scene_graph(graph: "SceneGraph") -> Vocabulary:
    """Labels (every label with votes), synonyms and attribute values of the graph's objects,
    and its room labels."""
    objects: set[str] = set()
    attributes: set[str] = set()
    for obj in graph.objects.values():
        objects.update(obj.labels)
        objects.update(obj.synonyms)
        attributes.update(obj.attributes.values())
    rooms = {r.label for r in graph.rooms.values()}
    labels = tuple(sorted({o.label for o in graph.objects.values()}))
    return Vocabulary(_clean(objects), _clean(attributes), _clean(rooms), "map", labels)


def builtin_vocabulary() -> Vocabulary:
    """Common indoor objects without a map: the simulator catalogue's labels, synonyms, colours, rooms."""
    from mapg_robot.sim.catalog import CATALOG, COLORS

    objects = {c.label for c in CATALOG} | {s for c in CATALOG for s in c.synonyms}
    rooms = {r for c in CATALOG for r in c.rooms}
    return Vocabulary(_clean(objects), _clean(COLORS), _clean(rooms), "builtin",
                      tuple(sorted(c.label for c in CATALOG)))
