"""Last passes over the resolved clauses (issue 12 item 1):

- a restatement is one constraint: "wait on its left, like, the sofa's own left" gives one `left_of(sofa)`
  (a clause with the predicate, anchor and anchor2 of an earlier one is merged into it: its distance, frame and
  hedge fill what the first left open);
- the bottom or top of a staircase is `near` it (a flight of stairs is no room one stands in);
- a room that picks an object is where the object is, not a part of it: "the sinks at the side of the lab",
  "the door on the far side of the hall" -> relation `in(lab)` / `in(hall)`, no part;
- an ordinal counted in a row is not picked by the row: "the last pot in the row" -> pot, ordinal -1;
- "away from X, the farthest you can" (the superlative said apart) is `farthest_from(X)`;
- "in" something that is no place ("so you're in the shot", "in the shade of the awning": WordNet's first sense
  an act, state or phenomenon) beside another clause is ignored;
- in a go-command, a side or compass direction after the anchor is a constraint of the goal, not what picks
  the anchor: "go near the sink left of the microwave", "stand behind the counter right of the till" ->
  `near(sink)`, `left_of(microwave)` (objects are picked by near / in / on / closest: GUIDE.md's relations,
  and the annotators of all three corpora wrote a side or compass relation on an anchor of a go-command
  once in ~600 lines). A question keeps it: "which object is on the shelf left of the fridge".
"""

from __future__ import annotations

import re

from mapg_robot.grounding.clauses import Clause, Referent
from mapg_robot.grounding.orchestrator import lexicon as lx

_FARTHEST = re.compile(r"\b(?:farthest|furthest|as far as)\b.*\b(?:you can|possible|you are able)\b")
_SERIES = {"row", "line", "queue", "series", "stack", "column"}
_ROOM_PARTS = {"side"}
_FLIGHTS = {"staircase", "stairwell", "stairway", "stairs", "steps"}
_FLIGHT_ENDS = {"bottom", "top", "foot", "head"}          # ("the plinth in the middle of the room" keeps its part)


def _room_name(r: Referent) -> None:
    """ "the side room", "the day room": a room is named by the noun before it (not by a word of appearance, size,
    position or order: "the big room", "the left room", "the second room")."""
    from mapg_robot.grounding.orchestrator.wn_nouns import adjective_only

    named = [x for x in r.attributes if not x.isdigit()]     # ("side room 4": 4 is its label)
    a = named[-1] if r.head == "room" and named else ""
    if a.isalpha() and not adjective_only(a) and a not in lx.ORDINALS and a not in lx.POSITIONAL_ATTRS and \
            a not in lx.ATTRIBUTES:
        r.head = f"{a} room"
        r.attributes.remove(a)
    words = r.head.split()
    if len(words) >= 2 and len(words[-1]) == 1 and words[-1].isalpha() and words[-1] not in ("a", "i"):
        r.head, r.attributes = " ".join(words[:-1]), [*r.attributes, words[-1]]   # "meeting room B": its label


def _room_relations(r: Referent | None) -> None:
    if r is None:
        return
    _room_name(r)
    if r.ordinal is not None:                   # "the last pot in the row": the row is what it counts along
        rows = [x for x in r.relations if x.predicate == "in" and x.anchor.head in _SERIES]
        r.relations = [x for x in r.relations if x not in rows] + [y for x in rows for y in x.anchor.relations]
    for rel in r.relations:
        a = rel.anchor
        if a.head.split()[-1] in lx.ROOM_WORDS and a.part in _ROOM_PARTS and rel.predicate in ("near", "in", "on", "at"):
            rel.predicate, a.part = "in", None       # type: ignore[assignment]
        _room_relations(a)


_NO_PLACE_SENSES = {4, 7, 9, 10, 19, 26}           # WordNet noun.act, attribute, cognition, communication, phenomenon, state


def _no_place(r: Referent) -> bool:
    """ "the shot", "view", "the shade", "the rain": a noun whose first sense is an act, a state or a phenomenon
    (WordNet), not one of the parser's nouns: being "in" it places nothing."""
    from mapg_robot.grounding.orchestrator.wn_nouns import _lexfiles

    w = r.head
    if " " in w or w in lx.NOUNS or w in lx.ROOM_WORDS or r.relations or r.part:
        return False
    try:
        senses = _lexfiles(w)
    except OSError:
        return False
    return bool(senses) and senses[0] in _NO_PLACE_SENSES


def _key(r: Referent | None) -> tuple | None:
    if r is None:
        return None
    return (r.head, r.part, r.ordinal, tuple(sorted(r.attributes)),
            tuple((x.predicate, _key(x.anchor)) for x in r.relations))


def _same(a: Referent, b: Referent) -> bool:
    """The same object said twice: the same head, part and ordinal, and one says no more than the other
    ("the corner sofa in the den ..., the sofa's own left")."""
    if (a.head, a.part, a.ordinal) != (b.head, b.part, b.ordinal):
        return False
    return not a.relations or not b.relations or _key(a) == _key(b)


_SIDES = {"left_of", "right_of", "north_of", "south_of", "east_of", "west_of"}


def side_constraints(clauses: list[Clause]) -> list[Clause]:
    """A side or compass relation last on a clause's anchor as a clause of its own after it (see module doc)."""
    out: list[Clause] = []
    for c in clauses:
        out.append(c)
        rels = c.anchor.relations if c.anchor is not None else []
        if rels and rels[-1].predicate in _SIDES and rels[-1].anchor.head != "viewer" and c.anchor.head != "viewer":
            r = rels.pop()
            out.append(Clause(predicate=r.predicate, anchor=r.anchor, anchor2=None, distance_m=None,
                              frame="absolute" if r.predicate.endswith("th_of") or r.predicate in ("east_of", "west_of")
                              else "auto", hedged=False))
    return out


def tidy(clauses: list[Clause], ignored: list[str]) -> list[Clause]:
    away = [c for c in clauses if c.predicate == "away_from" and c.distance_m is None]
    if len(away) == 1 and any(_FARTHEST.search(w) for w in ignored):
        away[0].predicate = "farthest_from"     # "go far from the fryer, the farthest you can"
    out: list[Clause] = []
    for c in clauses:
        if c.predicate == "in" and len(clauses) > 1 and _no_place(c.anchor):
            ignored.append(f"in {c.anchor.text or c.anchor.head}")   # "so you're in the shot", "in the shade"
            continue
        c.anchor.relations = [x for x in c.anchor.relations if not (
            x.predicate == c.predicate and x.anchor.head == c.anchor.head and not x.anchor.attributes)]
        # ^ "in front of the microwave no the oven, in front of the oven": said again, no relation to itself
        said = c.anchor.head
        _room_name(c.anchor)
        if c.predicate == "near" and c.distance_m is None and said.split()[-1] not in lx.ROOM_WORDS and \
                c.anchor.head.split()[-1] in lx.ROOM_WORDS and not c.anchor.part:
            c.predicate = "in"                  # "take me to meeting room B": into the room its label named
        if c.predicate == "in" and c.anchor.part in _FLIGHT_ENDS and c.anchor.head.split()[-1] in _FLIGHTS:
            c.predicate = "near"                # "at the bottom of the staircase": by its end, not in a room
        _room_relations(c.anchor)
        _room_relations(c.anchor2)
        same = next((o for o in out if o.predicate == c.predicate and _same(o.anchor, c.anchor) and
                     _key(o.anchor2) == _key(c.anchor2) and
                     (o.distance_m is None or c.distance_m is None or o.distance_m == c.distance_m) and
                     (o.frame == "auto" or c.frame == "auto" or o.frame == c.frame)), None)
        if same is None:
            out.append(c)
            continue
        if not same.anchor.relations:
            same.anchor.relations = c.anchor.relations
        if same.distance_m is None:
            same.distance_m = c.distance_m
        if same.frame == "auto":
            same.frame = c.frame
        same.hedged = same.hedged or c.hedged
    return out
