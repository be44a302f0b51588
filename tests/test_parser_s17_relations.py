"""Session 17: what picks out a room is a relation of the room, not a clause of the goal (GUIDE.md: ordinals count
from a relation `closest_to`; "relations: modifiers that pick the anchor by another object"). A room's own
"near X" still becomes a clause ("in bathroom near mirror"); only a relation that says which room or which part
of it stays on it. Sentences of our own, none is a corpus line."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator

ORCH = Orchestrator()


def clauses(text: str) -> list[tuple]:
    return [(c.predicate, c.anchor.head, c.anchor.part, [(r.predicate, r.anchor.head) for r in c.anchor.relations])
            for c in ORCH.parse(text).clauses]


@pytest.mark.parametrize("text,want", [
    ("go to the third room from the lift", [("in", "room", None, [("closest_to", "lift")])]),
    ("please wait in the second office from the stairs", [("in", "office", None, [("closest_to", "stairs")])]),
    ("take me to the ward closest to the lifts", [("in", "ward", None, [("closest_to", "lift")])]),
    ("go to the classroom farthest from the entrance", [("in", "classroom", None, [("farthest_from", "entrance")])]),
    ("go to the end of the aisle near the bakery", [("near", "aisle", "end", [("near", "bakery")])]),
    ("wait at the far end of the corridor by the lifts", [("near", "corridor", "end", [("near", "lift")])]),
    ("go to the far corner of the stockroom, the one furthest from the loading door",
     [("near", "stockroom", "corner", [("farthest_from", "loading door")])]),
])
def test_a_relation_that_picks_the_room_or_its_part_stays_on_it(text: str, want: list) -> None:
    assert clauses(text) == want


@pytest.mark.parametrize("text,want", [
    ("in bathroom near mirror", [("in", "bathroom", None, []), ("near", "mirror", None, [])]),
    ("go into the kitchen, near the fridge", [("in", "kitchen", None, []), ("near", "fridge", None, [])]),
])
def test_a_place_in_the_room_is_still_its_own_clause(text: str, want: list) -> None:
    assert clauses(text) == want


# ---------------------------------------------------------------- being "in" what is no place
@pytest.mark.parametrize("text,want", [
    ("stand behind the camera, so you're in the shot but not in the way", [("behind", "camera", None, [])]),
    ("park next to the shelf so that you're in view of the camera", [("near", "shelf", None, [])]),
    ("wait east of the stand, in the shade of the awning", [("east_of", "stand", None, [])]),
    ("wait by the door, in the dark", [("near", "door", None, [])]),
])
def test_in_an_act_or_state_is_no_clause(text: str, want: list) -> None:
    assert clauses(text) == want


@pytest.mark.parametrize("text,want", [
    ("go to the kitchen and wait in the pantry", [("in", "kitchen", None, []), ("in", "pantry", None, [])]),
    ("stand in the shade", [("in", "shade", None, [])]),
])
def test_a_room_or_a_lone_place_stays(text: str, want: list) -> None:
    assert clauses(text) == want
