"""Session 15's parser mechanisms (issue 12), each found by perturbing the tune halves' correctly parsed
commands or by writing errands of our own, and tested here on sentences of our own (none is a corpus line):
asides and leading clauses, polite frames, embedded questions, sequences, fillers, sides of seats and of anchors,
non-native orders (the spelling ones: test_parser_s15_spelling.py)."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator
from mapg_robot.grounding.orchestrator.spelling import third_person_verb

ORCH = Orchestrator()


def heads(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head) for c in q.clauses]


# ---------------------------------------------------------------- discourse leads before a polite request
@pytest.mark.parametrize("lead", ["so", "okay so", "right, so", "and so"])
def test_a_discourse_word_before_can_you_is_dropped(lead: str) -> None:
    """"can" is a noun too (a can): it does not stop "so" from being a discourse word."""
    assert heads(f"{lead} can you go to the fridge and stand next to it") == [("near", "fridge")]


# ---------------------------------------------------------------- questions embedded in a request
@pytest.mark.parametrize("frame", ["find out which object is", "find out what is", "look what is",
                                   "have a look at what is", "go and see what is", "go see what is",
                                   "could you find out what is", "let me know what is", "figure out which thing is",
                                   "please report what is"])
def test_a_question_embedded_in_a_request_is_the_question(frame: str) -> None:
    q = ORCH.parse(f"{frame} to the left of the kettle")
    assert q.type == "object_to_object"
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("left_of", "kettle")]


@pytest.mark.parametrize("text", ["go to what is next to the sink", "find the sofa which is next to the sink"])
def test_a_place_or_an_object_before_the_wh_word_is_no_embedded_question(text: str) -> None:
    assert ORCH.parse(text).type == "object_to_world"


# ---------------------------------------------------------------- a destination with its verb left out
@pytest.mark.parametrize("seq", [", then the meeting room,", " and then the meeting room and", ", after that the meeting room,",
                                 ", next the meeting room,"])
def test_a_bare_noun_phrase_after_a_sequence_marker_is_the_next_destination(seq: str) -> None:
    q = ORCH.parse(f"go to the office{seq} stand by the whiteboard")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("in", "meeting room"), ("near", "whiteboard")]
    assert any("office" in w for w in q.ignored)


def test_the_last_bare_destination_is_the_goal() -> None:
    assert heads("go to the fridge and then the sink") == [("near", "sink")]
    assert heads("go to the fridge, then the sink is on your left") == [("near", "fridge")]   # a statement


# ---------------------------------------------------------------- whom to wait for is no place
@pytest.mark.parametrize("text,want", [
    ("go to the sofa and wait for me", [("near", "sofa")]),
    ("stand by the bin and wait for us", [("near", "bin")]),
    ("go stand in the corner of the garage, by the bin, and wait for me", [("in", "garage"), ("near", "bin")]),
    ("wait for me by the lifts", [("near", "lift")]),
    ("wait for me", [("near", "viewer")]),                    # alone it is the place: where I am
])
def test_wait_for_me_after_a_place_names_no_place(text: str, want: list[tuple]) -> None:
    assert heads(text) == want


# ---------------------------------------------------------------- manner words before the goal
@pytest.mark.parametrize("adv", ["forward", "forwards", "ahead", "onwards"])
def test_forward_before_a_goal_is_how_to_go_not_where(adv: str) -> None:
    assert heads(f"go {adv} to the desk and stop at the right side of it") == [("right_of", "desk")]


def test_forward_alone_is_the_direction() -> None:
    assert heads("go forward 2 m") == [("in_front_of", "viewer")]


# ---------------------------------------------------------------- polite frames that read like statements
@pytest.mark.parametrize("frame", ["It is possible to go", "Is possible you go", "It would be great if you could go",
                                   "It would help if you could go", "I would appreciate it if you could go"])
def test_a_polite_frame_is_a_request_not_an_aside(frame: str) -> None:
    assert heads(f"{frame} to the patio, near the plant pots.") == [("in", "patio"), ("near", "plant pot")]


def test_a_statement_that_names_the_place_stays_an_aside() -> None:
    q = ORCH.parse("I'm looking for the cloakroom, can you take me there?")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("in", "cloakroom")]
    assert any("looking for" in w for w in q.ignored)


# ---------------------------------------------------------------- escort requests with the place said elsewhere
@pytest.mark.parametrize("ask", ["can you take me?", "could you show me the way?", "would you lead the way?",
                                 "could you bring us, please?", "can you show me where it is?"])
def test_an_escort_request_without_a_place_goes_to_the_place_said_before(ask: str) -> None:
    assert heads(f"I need the coat rack, {ask}") == [("near", "coat rack")]


def test_an_escort_request_with_its_own_place_is_unchanged() -> None:
    assert heads("I need a coffee, can you take me to the cafe?") == [("in", "cafe")]
    assert heads("show me the kitchen") == [("in", "kitchen")]


# ---------------------------------------------------------------- asides whose subject has its own modifiers
@pytest.mark.parametrize("aside", ["The man in the green jacket is waiting", "The vase on the top shelf is fragile",
                                   "The lamp next to the armchair in the den needs a bulb",
                                   "The girl sitting by the aquarium wants a drink"])
def test_an_aside_whose_subject_has_modifiers_is_an_aside(aside: str) -> None:
    q = ORCH.parse(f"{aside}, so go to the bookcase and wait there.")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "bookcase")]
    assert q.ignored and q.ignored[0].startswith(aside.lower()[:12])


def test_a_possessive_or_a_verb_before_a_noun_that_is_also_a_verb_starts_no_command() -> None:
    """"her water jug", "needs water": "water" is no imperative there."""
    assert heads("The old man in room two needs his water jug, so go to the trolley.") == [("near", "trolley")]
    assert heads("The fern on the sill in the hall needs water, so go to the sink.") == [("near", "sink")]


def test_a_direction_phrase_inside_a_continuation_is_no_verb() -> None:
    """"to the left of": "left" is a finite verb elsewhere ("she left"), not inside a direction."""
    q = ORCH.parse("go stand in the den, right in front of the radiator, and a bit to the left of the lamp as you look "
                   "at it from the door")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("in", "den"), ("in_front_of", "radiator"),
                                                                ("left_of", "lamp")]


# ---------------------------------------------------------------- "the one" after an aside about a kind of thing
@pytest.mark.parametrize("text,want", [
    ("The kettle next to the sink is broken, so go to the one in the staff room.", ("kettle", "in", "staff room")),
    ("The big armchair is wet, so sit on the one by the window.", ("armchair", "near", "window")),
])
def test_the_one_is_the_kind_of_thing_the_aside_is_about(text: str, want: tuple) -> None:
    a = ORCH.parse(text).clauses[0].anchor
    assert (a.head, a.relations[0].predicate, a.relations[0].anchor.head) == want


# ---------------------------------------------------------------- a thing taken and put down
@pytest.mark.parametrize("text", ["take the jug and leave it on the bedside table, near the window",
                                  "take it over and leave it on the bedside table, near the window",
                                  "bring the mugs and put them on the bedside table, near the window"])
def test_take_and_put_it_on_is_one_errand_with_the_place_of_the_put(text: str) -> None:
    assert heads(text) == [("on", "bedside table"), ("near", "window")]


# ---------------------------------------------------------------- a time or condition clause before the request
@pytest.mark.parametrize("lead", ["When the courier at the gate has signed in", "Once the kids come in",
                                  "If the nurse on duty is busy", "After the porter has dropped off the trolley",
                                  "When he has checked in"])
@pytest.mark.parametrize("ask,want", [("could you wait by the lift?", [("near", "lift")]),
                                      ("please wait by the lift.", [("near", "lift")]),
                                      ("where is the lift?", [("near", "lift")]),
                                      ("between the lift and the stairs", [("between", "lift")])])
def test_a_leading_time_or_condition_clause_is_set_aside(lead: str, ask: str, want: list[tuple]) -> None:
    """A verb's particle before the comma ("signed in,", "come in,") keeps the comma that ends the clause."""
    q = ORCH.parse(f"{lead}, {ask}")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == want
    assert q.ignored and q.ignored[0].split()[0] == lead.split()[0].lower()


def test_a_comma_after_a_preposition_waiting_for_its_object_still_goes() -> None:
    assert heads("stop next to the, um, sofa") == [("near", "sofa")]
    assert heads("wait by, the door") == [("near", "door")]


@pytest.mark.parametrize("text,want", [("When the armchair is free, sit on it.", ("on", "armchair")),
                                       ("Once the printer has finished, wait next to it.", ("near", "printer")),
                                       ("If the shower is free, stand 1 m from it.", ("at_distance", "shower"))])
def test_a_pronoun_names_the_thing_of_a_clause_set_aside(text: str, want: tuple) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [want]
    assert q.ignored


def test_an_s_form_of_a_verb_ends_the_noun_phrase_before_it() -> None:
    """"boils" (WordNet's tagged corpus: a verb) ends "the kettle in the kitchen"; "lamps" (a noun) does not."""
    a = ORCH.parse("When the kettle in the kitchen boils, stand 1 m from it.").clauses[0].anchor
    assert (a.head, [(r.predicate, r.anchor.head) for r in a.relations]) == ("kettle", [("in", "kitchen")])
    assert third_person_verb("boils") and third_person_verb("arrives") and not third_person_verb("lamps")


# ---------------------------------------------------------------- a sentence of context before a polite request
@pytest.mark.parametrize("ask", ["I'd appreciate it if you could stand beside the wheelchair.",
                                 "Would you be kind enough to stand beside the wheelchair?",
                                 "I'd be grateful if you could stand beside the wheelchair.",
                                 "Please do stand beside the wheelchair."])
@pytest.mark.parametrize("aside", ["The tray on the counter by the sink is hot.", "The lift is out of order."])
def test_a_sentence_of_context_before_a_polite_request_is_context(aside: str, ask: str) -> None:
    q = ORCH.parse(f"{aside} {ask}")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "wheelchair")]
    assert q.ignored and q.ignored[0].startswith(aside.lower()[:8])


# ---------------------------------------------------------------- a side after the anchor of a go-command
@pytest.mark.parametrize("text,want", [
    ("go to the hall near the coat rack left of the mirror", [("in", "hall"), ("near", "coat rack"),
                                                              ("left_of", "mirror")]),
    ("stand behind the bar right of the till", [("behind", "bar"), ("right_of", "till")]),
    ("park 2 m north of the shed east of the pond", [("north_of", "shed"), ("east_of", "pond")]),
])
def test_a_side_or_compass_direction_after_the_anchor_constrains_the_goal(text: str, want: list[tuple]) -> None:
    assert heads(text) == want


def test_a_question_and_an_aside_keep_a_side_relation() -> None:
    a = ORCH.parse("which object is on the shelf left of the fridge").clauses[0].anchor
    assert [(r.predicate, r.anchor.head) for r in a.relations] == [("left_of", "fridge")]
    a = ORCH.parse("The ice cream van is west of the bandstand, so please go there").clauses[0].anchor
    assert [(r.predicate, r.anchor.head) for r in a.relations] == [("west_of", "bandstand")]


# ---------------------------------------------------------------- "one" of a distance after a filler noun
@pytest.mark.parametrize("text,d", [("find the spot one and a half meters to the left of the armchair", 1.5),
                                    ("go to the point one metre left of the armchair", 1.0)])
def test_one_that_starts_a_distance_is_no_pronoun_of_the_noun_before(text: str, d: float) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.predicate, c.anchor.head, c.distance_m) == ("left_of", "armchair", d)


# ---------------------------------------------------------------- a seated person's sides
@pytest.mark.parametrize("text,want", [
    ("My aunt is in the wing chair by the fire, please stand on her left side.", ("left_of", "wing chair")),
    ("Dad sits on the bench, go and wait on his right.", ("right_of", "bench")),
    ("The twins are sitting on the couch, so stand to their left, about a metre away.", ("left_of", "couch")),
])
def test_a_seated_persons_side_is_the_seats_own_side(text: str, want: tuple) -> None:
    c = ORCH.parse(text).clauses[0]
    assert (c.predicate, c.anchor.head, c.frame) == want + ("intrinsic",)


# ---------------------------------------------------------------- fillers of speech inside a phrase
@pytest.mark.parametrize("text", ["park by you know the vending machine", "park by like the vending machine",
                                  "park by the sort of vending machine", "park, kind of, by the vending machine"])
def test_a_filler_inside_a_phrase_is_dropped(text: str) -> None:
    assert heads(text) == [("near", "vending machine")]


@pytest.mark.parametrize("text,want", [
    ("do you know where the vending machine is", [("near", "vending machine")]),
    ("I'd like you to park by the vending machine", [("near", "vending machine")]),
    ("the cooler like the one by the vending machine go there", [("near", "cooler")]),
])
def test_the_same_words_as_words_of_the_command_stay(text: str, want: list[tuple]) -> None:
    assert heads(text) == want


def test_like_before_a_distance_is_a_hedge() -> None:
    c, = ORCH.parse("park like 2 m from the vending machine").clauses
    assert (c.predicate, c.distance_m) == ("at_distance", 2.0)


# ---------------------------------------------------------------- a stutter of a distance
@pytest.mark.parametrize("text,d", [("stop 3 3 feet in front of the whiteboard", 0.9144),
                                    ("stop two two metres in front of the whiteboard", 2.0),
                                    ("stop 2m 2m in front of the whiteboard", 2.0),
                                    ("stop two two and a half metres in front of the whiteboard", 2.5)])
def test_a_distance_said_twice_is_said_once(text: str, d: float) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.predicate, c.anchor.head, c.distance_m) == ("in_front_of", "whiteboard", d)


# ---------------------------------------------------------------- what to avoid after a distance from a thing
@pytest.mark.parametrize("avoid", ["out of the way of the hooks", "nowhere near the hooks", "not in the way of the hooks"])
def test_what_to_avoid_after_a_distance_from_a_thing_is_its_own_constraint(avoid: str) -> None:
    """Not the route "2 m from the door away from X" (one clause with the door as its origin)."""
    q = ORCH.parse(f"wait 2 m from the door {avoid}")
    assert [(c.predicate, c.anchor.head, c.anchor2, c.distance_m) for c in q.clauses] == [
        ("at_distance", "door", None, 2.0), ("away_from", "hook", None, None)]


def test_what_to_avoid_after_a_verb_is_the_constraint() -> None:
    assert heads("stay out of the way of the door") == [("away_from", "door")]


# ---------------------------------------------------------------- non-native orders of our own
@pytest.mark.parametrize("text,want", [
    ("the stool near window, please stand behind of it one meter", [("behind", "stool")]),   # "stand" is a verb here
    ("please go to garage, there you stand near from workbench", [("in", "garage"), ("near", "workbench")]),
    ("go to there where is the sofa and wait", [("near", "sofa")]),
    ("move to direction the door two meters", [("towards", "door")]),
])
def test_non_native_orders(text: str, want: list[tuple]) -> None:
    assert heads(text) == want


@pytest.mark.parametrize("frame", ["can you check if there's something", "go and see whether there is anything",
                                   "could you look if there are any"])
def test_an_embedded_is_there_anything_is_the_question(frame: str) -> None:
    q = ORCH.parse(f"{frame} under the bed in the guest room?")
    assert q.type == "object_to_object"
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("below", "bed")]


def test_can_you_starts_a_request_in_unpunctuated_speech() -> None:
    """"can" is a noun too: "the sofa can" is no compound before "you go there"."""
    q = ORCH.parse("um I think the remote is by the armchair can you go there")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "armchair")]
    assert heads("i am in the garage can you come to the bench") == [("in", "garage"), ("near", "bench")]


# ---------------------------------------------------------------- a leading clause without its comma
@pytest.mark.parametrize("text,want", [
    ("when you leave the lift go about ten metres towards the x-ray department", [("towards", "x ray department")]),
    ("once the kettle boils bring the tray to the lounge", [("in", "lounge")]),
    ("while i cook wait by the door", [("near", "door")]),
    ("when the guests arrive go to the front door", [("near", "front door")]),   # "arrive" is the clause's verb
])
def test_a_leading_time_clause_without_its_comma_ends_at_the_imperative(text: str, want: list[tuple]) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == want
    assert q.ignored


def test_please_before_an_imperative_starts_a_request_in_unpunctuated_speech() -> None:
    q = ORCH.parse("it's my first time in this building please wait about three feet north of the kiosk")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("north_of", "kiosk", "absolute")]
    assert q.ignored == ["it is my first time in this building"]


def test_a_trailing_clause_gives_no_antecedent_and_a_noun_before_a_semicolon_is_no_imperative() -> None:
    q = ORCH.parse("The fitter is coming to look at the boiler and he needs room, so wait about three feet to the "
                   "left of it, while I clean the table in the kitchen.")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("left_of", "boiler")]
    q = ORCH.parse("Listen: so I'm standing at the till and can't see past the display stand; go to the right of the "
                   "fridge, as I see it.")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("right_of", "fridge")]
