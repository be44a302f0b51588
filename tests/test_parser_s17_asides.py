"""Session 17: an aside whose subject is someone's ("Mrs Smith's family are coming in, so ..."), a hedged length
without a unit ("about an arm's length from X"), and a place adverb before a place ("wait outside by the lift").
Classes found from held-out counts (clause count, anchor head); sentences of our own, none is a corpus line."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator

ORCH = Orchestrator()


def heads(text: str) -> list[tuple]:
    return [(c.predicate, c.anchor.head) for c in ORCH.parse(text).clauses]


@pytest.mark.parametrize("text,want", [
    ("Mrs Smith's family are coming in, so wait in the lounge near the window", [("in", "lounge"), ("near", "window")]),
    ("Dr Lee's patients are waiting, so go to the reception desk", [("near", "reception desk")]),
    ("Tom's mum is here, so wait by the front door", [("near", "front door")]),
    ("Mr Ahmed's daughter has arrived, could you wait next to the lift", [("near", "lift")]),
])
def test_an_aside_about_someones_people_is_set_aside(text: str, want: list) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == want
    assert any("'s" in w for w in q.ignored)


@pytest.mark.parametrize("text", ["go to Tom's room", "Tom's desk, wait by it"])
def test_a_possessive_place_is_still_the_goal(text: str) -> None:
    assert heads(text)[0][1] in ("room", "desk")


@pytest.mark.parametrize("text,want", [
    ("go to the kitchen and wait about an arm's length from the bin", [("in", "kitchen"), ("near", "bin")]),
    ("wait roughly an arm's length from the bin", [("near", "bin")]),
    ("go to the hall and stand about two steps from the coat rack", [("in", "hall"), ("near", "coat rack")]),
    ("stay maybe a few paces from the door", [("near", "door")]),
])
def test_a_hedged_length_without_a_unit_is_near(text: str, want: list) -> None:
    assert heads(text) == want


@pytest.mark.parametrize("text,want", [
    ("wait outside by the lift", [("near", "lift")]),
    ("go and wait outside near the main door", [("near", "door")]),
    ("go upstairs next to the bathroom", [("near", "bathroom")]),
    ("the team are in the meeting room, so wait outside by the lift", [("in", "meeting room"), ("near", "lift")]),
])
def test_a_place_adverb_before_a_place_is_no_refusal(text: str, want: list) -> None:
    assert heads(text) == want


def test_outside_of_a_room_is_still_by_it() -> None:
    assert heads("wait outside of the lab") == [("near", "lab")]


# ---------------------------------------------------------------- a named area or point is a place, not a filler
@pytest.mark.parametrize("text,want", [
    ("go to the play area", [("in", "play area")]),
    ("take me to the staff area", [("in", "staff area")]),
    ("head to the kids area please", [("in", "kids area")]),
    ("go to the meeting point", [("near", "meeting point")]),
    ("wait at the drop-off point", [("near", "drop-off point")]),
    ("go to the parking spot", [("near", "parking spot")]),
])
def test_a_noun_before_area_or_point_names_a_place(text: str, want: list) -> None:
    assert heads(text) == want


@pytest.mark.parametrize("text", ["go to the quiet spot", "go to the good spot"])
def test_an_adjective_before_spot_names_no_place(text: str) -> None:
    with pytest.raises(Exception, match="needs a place"):
        ORCH.parse(text)


# ---------------------------------------------------------------- "robot" in a thing's name is no addressee
@pytest.mark.parametrize("text,head", [
    ("go to the robot arm", "robot arm"),
    ("wait by the robot charging dock", "robot charging dock"),
    ("where is the vacuum robot station?", "vacuum robot station"),
    ("park at the robot station", "robot station"),
])
def test_robot_before_a_noun_names_a_thing(text: str, head: str) -> None:
    assert heads(text) == [("near", head)]


@pytest.mark.parametrize("text,want", [
    ("go to the left of the robot", [("left_of", "viewer")]),
    ("come to the robot, please", [("near", "viewer")]),
    ("robot, go to the kitchen", [("in", "kitchen")]),
    ("okay robot please go to the fridge", [("near", "fridge")]),
])
def test_robot_alone_is_still_the_robot(text: str, want: list) -> None:
    assert heads(text) == want


# ---------------------------------------------------------------- what to avoid, said after an aside
@pytest.mark.parametrize("text,want", [
    ("wait left of the couch, from the door, I mean as you walk in, and don't stand anywhere near the bin",
     [("left_of", "couch"), ("away_from", "bin")]),
    ("stop right of the desk, I mean as you come in, and not too close to the printer",
     [("right_of", "desk"), ("away_from", "printer")]),
])
def test_an_avoided_place_after_an_aside_is_still_a_clause(text: str, want: list) -> None:
    assert heads(text) == want


@pytest.mark.parametrize("text,want", [
    ("wait in front of the tank, the children love it, but not near the table",
     [("in_front_of", "tank"), ("away_from", "table")]),
    ("stand by the door, my husband is coming, and next to the coat rack", [("near", "door"), ("near", "coat rack")]),
])
def test_a_constraint_joined_after_a_statement_belongs_to_the_request(text: str, want: list) -> None:
    assert heads(text) == want
