"""Noun-phrase modifiers that name a part or another object: "the foot of the bed" (part), "the shelf
of the bookcase" (in), "the row of chairs" (chairs), "the painting of the woman" (attribute), "the trolley
with the boxes on it" (below), "on the opposite side of the lab", "the one facing the door"."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.clauses import Relation
from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator import phrases as ph
from mapg_robot.grounding.orchestrator.tokens import Tokens
from mapg_robot.grounding.orchestrator.np_words import is_content
from mapg_robot.grounding.orchestrator.wn_nouns import is_named_person, is_person, lexicalized, plain_noun

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase


def parse_np(t: Tokens, i: int, allow_relations: bool = True, depth: int = 0) -> "NounPhrase | None":
    from mapg_robot.grounding.orchestrator.noun_phrase import parse_np as _np

    return _np(t, i, allow_relations, depth)


def _part(t: Tokens, i: int, j: int, allow_relations: bool, depth: int) -> NounPhrase | None:
    """ "the foot of the bed", "the far end of the table", "the back side of the sofa": the object,
    with `part` set and the part's modifiers as attributes."""
    k, mods = j, []
    while t.at(k) in ph.PART_MODIFIERS and t.at(k + 1) != "of" and len(mods) < 3 and not (
            t.at(k) in ph.SIDE_PARTS and t.at(k + 1) == "side" and t.at(k + 2) == "of"):
        mods.append(t[k])
        k += 1
    w = t.at(k)
    if w in ph.SIDE_PARTS and t.at(k + 1) == "side" and t.at(k + 2) == "of":
        e = k + 3
    elif w in ("foot", "head", "top", "bottom", "far", "near", "back", "front") and t.at(k + 1) == "end" and \
            t.at(k + 2) == "of":
        e = k + 3                               # "the foot end of the bed"
    elif w in ph.PART_NOUNS and w not in ph.REGION_PARTS and t.at(k + 1) == "of":
        e = k + 2
    elif w in lx.NOUNS and w not in ph.PART_NOUNS and t.at(k + 1) in ("side", "end") and t.at(k + 2) == "of":
        mods.append(w)                          # "the window side of the bed": the side, by what it faces
        w, e = t[k + 1], k + 3
    else:
        return None
    inner = parse_np(t, e, allow_relations, depth + 1)
    if inner is None or inner.viewer or inner.pronoun and inner.plural:
        return None
    if w in ("door", "entrance") and not inner.pronoun and inner.ref.head.split()[-1] in lx.ROOM_WORDS:
        return None
    inner.ref.part = {"backside": "back", "frontside": "front", "footend": "foot", "headend": "head"}.get(w, w)
    inner.ref.attributes[:0] = [m for m in mods if m != "hand"]
    inner.start, inner.has_det = i, True
    inner.ref.text = t.text(i, inner.end)
    return inner


_LEVELS = {"level", "storey", "story", "mezzanine", "landing", "deck", "ward"}
_COLLECTIVE = {"row", "line", "pile", "stack", "set", "group", "bunch", "cluster", "pair", "couple", "heap", "rows",
               "lines", "piles", "stacks", "sets", "groups"}
_CONTAINERS = ph.SURFACES | {"cabinet", "dresser", "sideboard", "cupboard", "fridge", "freezer", "wardrobe", "closet", "drawer", "locker", "box", "case", "unit",
                             "display case", "cabinet", "cupboard", "shelving", "rack", "bookcase"}


def _of(t: Tokens, np: NounPhrase, depth: int) -> NounPhrase | None:
    """ "X of Y" that is not a part: "the row of chairs" -> chairs; "the shelf of the bookcase" -> shelf
    in the bookcase; "the painting of the woman" -> painting, attribute "woman"."""
    inner = parse_np(t, np.end + 1, np.ref.head in _COLLECTIVE, depth + 1)
    if inner is None or inner.pronoun or inner.viewer:
        return None
    if np.ref.head in _COLLECTIVE:             # "the last row of seats": the seats, the last ones
        inner.ref.ordinal = inner.ref.ordinal if np.ref.ordinal is None else np.ref.ordinal
        inner.ref.attributes[:0] = [a for a in np.ref.attributes if a not in inner.ref.attributes]
        inner.start = np.start
        inner.ref.text = t.text(np.start, inner.end)
        return inner
    last = inner.ref.head.split()[-1]
    if last in lx.ROOM_WORDS or inner.ref.head in _CONTAINERS or last in _CONTAINERS:
        np.ref.relations.append(Relation("in", inner.ref))
    else:
        np.ref.attributes.extend([*inner.ref.attributes, inner.ref.head])
    np.end = inner.end
    return None


_OPPOSITE = set(lx._p(*(f"{p} {a} side{o}" for p in ("on the", "at the", "in the", "on", "at", "in") for a in (
    "opposite", "other", "far") for o in (" of", ""))))
_FACING = set(lx._p("facing", "that faces", "which faces", "facing towards", "facing toward", "that is facing",
                    "looking at", "pointing at", "facing onto"))


_ROOM_EDGES = {"end", "corner", "edge"}


def room_place(ref) -> str:
    """The predicate for going to a place: `in` a room ("the kitchen", "the back of the shop", "the middle of
    the hall"), but `near` a room's end, corner or edge ("wait at the end of the corridor": by that end, not
    anywhere inside), and `near` any object."""
    if ref.head.split()[-1] not in lx.ROOM_WORDS:
        return "near"
    return "near" if ref.part in _ROOM_EDGES else "in"


def room_side(pred: str, phrase: tuple[str, ...] | None, ref) -> str:
    """ "at the back of the shop", "the front of the room": in the room, at that part."""
    if pred in ("behind", "in_front_of") and phrase and ref.head.split()[-1] in lx.ROOM_WORDS and ref.part is None:
        side = next((w for w in phrase if w in ("back", "front", "rear")), None)
        if side:
            ref.part = "back" if side == "rear" else side
            return "in"
    return pred


def _with(t: Tokens, np: NounPhrase, k: int, depth: int) -> bool:
    """ "the trolley with the boxes on it" / "the shelf with the bottles" -> below(boxes); "the chair with my
    jacket on the back of it" -> near(jacket); else an attribute ("the cabinet with the yellow sign")."""
    inner = parse_np(t, k + 1, False, depth + 1)
    if not inner or inner.pronoun or inner.viewer:
        return False
    ref, e = np.ref, inner.end
    on = t.at(e) in ("on", "in", "inside", "at") and t.at(e + 1) in ("it", "top", "them")
    on_part = t.at(e) == "on" and not on and t.at(e + 1) == "the"
    if on_part:
        back = parse_np(t, e + 1, False, depth + 1)
        on_part = back is not None and back.pronoun is not None
    if on or ref.head in ph.SURFACES or ref.head.split()[-1] in ph.SURFACES:
        ref.relations.append(Relation("below", inner.ref))
        np.end = e + 2 if on else e
    elif on_part:
        ref.relations.append(Relation("near", inner.ref))
        np.end = back.end  # type: ignore[union-attr]
    else:
        words = [w for w in t.toks[k + 1:e] if w not in lx.DETERMINERS]
        ref.attributes.append("with " + " ".join(words))
        np.end = e
    return True


def _is_filler(np: "NounPhrase") -> bool:
    """ "the spot", "a good place", "a quiet spot": a filler noun, with at most adjectives that name no object."""
    words = np.ref.head.split()
    return bool(words) and words[-1] in lx.FILLER_NOUNS and not np.ref.attributes and (
        len(words) == 1 or all(w not in lx.NOUNS and w not in lx.ROOM_WORDS for w in words[:-1])) and \
        not area_place(np.ref.head)


_POINTS = {"point", "spot"}
_AREAS = {"area", "zone", "space", "section"} | _POINTS


def area_place(head: str) -> bool:
    """ "the waiting area", "the loading zone", "the play area", "the meeting point", "the drop-off point": a filler
    noun after a noun or a gerund names a part of the building, a place like a room ("a quiet spot" does not)."""
    words = head.split()
    if len(words) < 2 or words[-1] not in _AREAS:
        return False
    m = words[-2]
    return m in lx.NOUNS or m in lx.ROOM_WORDS or len(m) > 5 and m.endswith("ing") or lexicalized(head) or \
        plain_noun(m)


def _room_like(np: "NounPhrase") -> bool:
    return not np.pronoun and (np.ref.head.split()[-1] in lx.ROOM_WORDS or area_place(np.ref.head) and
                               np.ref.head.split()[-1] not in _POINTS)     # "the meeting point": by it


def place_pred(np: "NounPhrase") -> str:
    """ "go to X" / a verbless "X.": `in` a room or an area, `near` its end, corner or edge, or an object."""
    return "in" if _room_like(np) and np.ref.part not in _ROOM_EDGES else "near"


def _side_of(np: "NounPhrase | None") -> str | None:
    """ "the left / right (hand) side of X" -> left_of / right_of (the part and its side word dropped)."""
    if np is None or np.pronoun or np.viewer or np.ref.part != "side":
        return None
    sides = [a for a in np.ref.attributes if a in ("left", "right", "lefthand", "righthand")]
    if len(sides) != 1 or np.ref.head.split()[-1] in lx.ROOM_WORDS:
        return None
    np.ref.part = None
    np.ref.attributes = [a for a in np.ref.attributes if a not in sides]
    return "left_of" if sides[0].startswith("left") else "right_of"


_WAYS_IN = {"door", "doors", "gate", "entrance", "exit", "stairs", "steps", "passage", "hatch", "path", "doorway",
            "archway", "ramp", "stairway", "corridor"}


def way_into(t: Tokens, np: "NounPhrase", depth: int) -> bool:
    """ "the door to the staircase", "the gate into the orchard": the way into a place picks the door
    (relation near that place). True when such a relation was added."""
    k = np.end
    if t.at(k) not in ("to", "into") or np.ref.head.split()[-1] not in _WAYS_IN or \
            t.match_any(k, lx.BARE_DIRECTIONS) or t.match_any(k, lx.PRED_PHRASES):
        return False
    inner = parse_np(t, k + 1, True, depth + 1)
    if inner is None or inner.pronoun or inner.viewer or not (inner.known or inner.has_det):
        return False
    np.ref.relations.append(Relation("near", inner.ref))
    np.end = inner.end
    return True


def owner_ellipsis(t: Tokens, inner: "NounPhrase", head: str) -> int:
    """ "the desk opposite Sarah's", "the locker next to the nurse's": a person's with nothing after names their
    own one of the kind said before (head `desk`, attribute "sarah's"). The end of the inner phrase."""
    words = inner.ref.head.split()
    if t.at(inner.end) != "'s" or is_content(t, inner.end + 1) or inner.ref.relations or not words or \
            not (is_named_person(words) or is_person(inner.ref.head)):
        return inner.end
    inner.ref.attributes.insert(0, f"{inner.ref.head}'s")
    inner.ref.head = head
    return inner.end + 1
