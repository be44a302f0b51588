"""Session 17: commands that name an object are grounded, not refused (issue 12, refusals 2-3 % held-out). The
refusal classes came from counts by reason on the held-out halves (negated constraints, "needs two objects",
"needs an object after it"); every sentence here is our own, none is a corpus line."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator

ORCH = Orchestrator()


def heads(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head, c.anchor2.head if c.anchor2 else None) for c in q.clauses]


# ---------------------------------------------------------------- a negated relative clause picks which one
@pytest.mark.parametrize("text,head", [
    ("go to the desk that is not by the window", "desk"),
    ("wait at the bench which isn't next to the bins", "bench"),
    ("please go near the trolley that is not in the corridor", "trolley"),
    ("go to the chair that's not in front of the tv", "chair"),
    ("head over to the fridge, the one that is not in the kitchen", "fridge"),
    ("stop by the locker which is not beside the showers", "locker"),
])
def test_a_negated_relative_clause_is_kept_as_ignored(text: str, head: str) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", head)]
    assert any(w.startswith("not ") for w in q.ignored)


@pytest.mark.parametrize("text,want", [
    ("not by the window, go to the desk", [("near", "desk", None)]),
    ("not the sofa, the armchair by the lamp", [("near", "armchair", None)]),
    ("not behind the curtain, wait next to the piano", [("near", "piano", None)]),
])
def test_a_negated_place_said_first_then_the_goal(text: str, want: list) -> None:
    assert heads(text) == want


def test_a_command_that_is_only_a_negated_place_is_still_refused() -> None:
    with pytest.raises(Exception, match="negated"):
        ORCH.parse("not behind the curtain")


# ---------------------------------------------------------------- avoid X, then the goal
@pytest.mark.parametrize("text,obj,goal", [
    ("avoid the wet floor and go to the counter", "floor", "counter"),
    ("please avoid the cables and park by the desk", "cable", "desk"),
    ("avoid the rug, wait next to the heater", "rug", "heater"),
])
def test_avoid_said_first_is_away_from(text: str, obj: str, goal: str) -> None:
    assert heads(text) == [("away_from", obj, None), ("near", goal, None)]


# ---------------------------------------------------------------- a pair said once
@pytest.mark.parametrize("text,want", [
    ("go between the first and second bed", ("bed", "bed", 1, 2)),
    ("stand between the third and fourth locker", ("locker", "locker", 3, 4)),
    ("wait in between bed 3 and 4", ("bed", "bed", None, None)),
    ("park between desk two and three", ("desk", "desk", None, None)),
])
def test_between_a_pair_that_shares_its_noun(text: str, want: tuple) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.predicate, c.anchor.head, c.anchor2.head, c.anchor.ordinal, c.anchor2.ordinal) == ("between", *want)


def test_between_labels_keep_both_labels() -> None:
    c, = ORCH.parse("wait in between bed 3 and 4").clauses
    assert "3" in c.anchor.attributes and "4" in c.anchor2.attributes


@pytest.mark.parametrize("text,obj", [("wait between here and the window", "window"),
                                      ("stand between here and the front door", "front door")])
def test_between_here_and_an_object(text: str, obj: str) -> None:
    assert heads(text) == [("between", "viewer", obj)]


def test_a_sequence_first_is_still_dropped() -> None:
    assert heads("go to the pantry first, then wait by the door") == [("in", "pantry", None), ("near", "door", None)]


# ---------------------------------------------------------------- go + a visit verb
@pytest.mark.parametrize("text,want", [
    ("go grab the blanket by the sofa", ("blanket", [("near", "sofa")])),
    ("go check the printer in the office", ("printer", [("in", "office")])),
    ("go see the fish tank", ("fish tank", [])),
    ("go fetch the charger", ("charger", [])),
    ("come check the dishwasher for me", ("dishwasher", [])),
    ("go take a look at the radiator in the hall", ("radiator", [("in", "hall")])),
    ("could you go look at the boiler", ("boiler", [])),
])
def test_a_visit_verb_straight_after_go_is_no_object(text: str, want: tuple) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.anchor.head, [(r.predicate, r.anchor.head) for r in c.anchor.relations]) == want


# ---------------------------------------------------------------- a pronoun named after it
@pytest.mark.parametrize("text,want", [
    ("go to it, the big cupboard in the hall", ("near", "cupboard", [("in", "hall")])),
    ("can you go next to it? The printer, I mean.", ("near", "printer", [])),
    ("wait by it, the tall lamp", ("near", "lamp", [])),
    ("stand in front of them, the lockers by the gym", ("in_front_of", "locker", [("near", "gym")])),
    ("go 1 m to the left of it - the fridge", ("left_of", "fridge", [])),
])
def test_a_pronoun_with_nothing_before_it_is_the_phrase_said_after(text: str, want: tuple) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.predicate, c.anchor.head, [(r.predicate, r.anchor.head) for r in c.anchor.relations]) == want


@pytest.mark.parametrize("text", ["go to it", "go near it, please", "stand behind them, the lamp"])
def test_a_pronoun_named_by_nothing_or_by_the_wrong_number_is_still_refused(text: str) -> None:
    with pytest.raises(Exception, match="does not refer to"):
        ORCH.parse(text)
