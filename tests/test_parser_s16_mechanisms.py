"""Session 16's parser mechanisms (issue 12), found by writing errands and non-native commands of our own before
an independent corpus 4 was read, each tested here on sentences of our own (none is a corpus line)."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator

ORCH = Orchestrator()


def heads(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head) for c in q.clauses]

# ---------------------------------------------------------------- "so" before a request is no purpose clause
@pytest.mark.parametrize("ask", ["so I need you to wait", "so I'd like you to wait", "so could you wait",
                                     "so can you please wait"])
def test_so_before_a_request_keeps_the_request(ask: str) -> None:
    """ "..., so I need you to wait by X" is the request; "so I can see you" is still a purpose set aside."""
    assert heads(f"the plumber is coming at noon, {ask} in the utility room by the boiler") == [
        ("in", "utility room"), ("near", "boiler")]


def test_so_with_a_subject_and_no_request_is_still_a_purpose() -> None:
    q = ORCH.parse("wait next to the piano so we can take a photo")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "piano")]
    assert any("so we can take a photo" in w for w in q.ignored)


# ---------------------------------------------------------------- a statement with a plural subject
@pytest.mark.parametrize("aside", ["the bins go out tonight", "my parents arrive at six",
                                   "the cleaners come on tuesdays", "our guests need a hand"])
def test_a_plural_subject_and_a_plain_verb_is_an_aside(aside: str) -> None:
    """A plain verb form after "the/my ... <plural noun>" is a statement (no imperative starts with a subject)."""
    assert heads(f"{aside}, so go to the porch and wait by the umbrella stand") == [
        ("in", "porch"), ("near", "umbrella stand")]


def test_a_singular_subject_before_a_plain_verb_is_not_made_an_aside() -> None:
    assert heads("the lamps by the sofa, go to them") != []


# ---------------------------------------------------------------- the rival of the one meant
@pytest.mark.parametrize("text", ["go to the stool, the tall one not the short one", "go to the stool not the bench",
                                  "go to the stool not the one by the bar"])
def test_not_the_rival_object_is_ignored_not_refused(text: str) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "stool")]
    assert any(w.startswith("not the") for w in q.ignored)


def test_a_negated_place_alone_is_still_refused() -> None:
    with pytest.raises(Exception, match="negated"):
        ORCH.parse("not behind the stool")


# ---------------------------------------------------------------- an aside between two requests
@pytest.mark.parametrize("aside, thing", [("the dryer is beeping", "dryer"), ("the kettle is on the worktop", "kettle"),
                                          ("there's a leak by the sink", "leak")])
def test_a_pronoun_after_an_aside_names_the_aside_s_thing(aside: str, thing: str) -> None:
    """ "Go to the X, <aside about Y>, and stand in front of it": "it" is Y, the nearer one said."""
    q = ORCH.parse(f"go to the laundry room, {aside}, and stand in front of it")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("in", "laundry room"), ("in_front_of", thing)]


@pytest.mark.parametrize("aside", ["it is the blue one", "I am hungry", "Maria is working"])
def test_an_aside_with_no_thing_leaves_the_pronoun_to_the_request(aside: str) -> None:
    assert heads(f"go to the cabinet, {aside}, and wait left of it") == [("left_of", "cabinet")]


# ---------------------------------------------------------------- where to look is the place
@pytest.mark.parametrize("verb", ["look", "check", "search"])
def test_a_later_look_verb_before_a_place(verb: str) -> None:
    assert heads(f"go to the den and {verb} under the ottoman") == [("in", "den"), ("below", "ottoman")]


# ---------------------------------------------------------------- which part, said by another object
@pytest.mark.parametrize("which, rel", [("closest to the sink", "closest_to"), ("near the hob", "near"),
                                        ("farthest from the door", "farthest_from")])
def test_a_part_picked_by_another_object_is_the_part_of_the_object_before(which: str, rel: str) -> None:
    q = ORCH.parse(f"go to the workbench, stand at the end {which}")
    a = q.clauses[-1].anchor
    assert (len(q.clauses), a.head, a.part, [r.predicate for r in a.relations]) == (1, "workbench", "end", [rel])


def test_a_corner_of_a_room_picked_by_an_object_stays_a_place_in_the_room() -> None:
    q = ORCH.parse("go to the den, wait in the corner near the window")
    assert q.clauses[-1].anchor.head == "corner"


# ---------------------------------------------------------------- the place of an aside said with "between"
def test_there_after_an_aside_between_two_objects_is_between_them() -> None:
    q = ORCH.parse("I lost a ring somewhere between the dresser and the ottoman, could you go there")
    assert [(c.predicate, c.anchor.head, c.anchor2.head if c.anchor2 else None) for c in q.clauses] == [
        ("between", "dresser", "ottoman")]


# ---------------------------------------------------------------- "make sure you are" keeps the distance
@pytest.mark.parametrize("lead", ["make sure you are", "make sure you're", "make sure that you are"])
def test_make_sure_you_are_before_a_distance(lead: str) -> None:
    q = ORCH.parse(f"{lead} about two metres behind the easel")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("behind", "easel", 2.0)]


# ---------------------------------------------------------------- where someone is, as the viewer
@pytest.mark.parametrize("where", ["where you are now", "where you are", "where you're standing right now",
                                   "where I am", "where I'm sitting"])
def test_where_someone_is_is_the_viewer(where: str) -> None:
    q = ORCH.parse(f"move a metre to the left of {where}")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("left_of", "viewer", 1.0)]


def test_from_where_you_are_after_a_direction_stays_a_frame() -> None:
    q = ORCH.parse("go left of the easel from where you are")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("left_of", "easel", "relative")]


# ---------------------------------------------------------------- "the X where the Y is"
@pytest.mark.parametrize("text", ["go to the shelf where the vase is", "go to the shelf where is the vase",
                                  "go to shelf where is vase", "go to the shelf where the vases are kept",
                                  "go to the shelf where the vase lives, and wait"])
def test_a_where_clause_after_a_noun_picks_it_by_another_object(text: str) -> None:
    q = ORCH.parse(text)
    a = q.clauses[0].anchor
    assert (len(q.clauses), a.head, [(r.predicate, r.anchor.head) for r in a.relations]) == (1, "shelf", [("near", "vase")])


@pytest.mark.parametrize("text", ["could you show me where the vase is", "go to the shelf, where I left my book"])
def test_a_where_clause_not_after_a_noun_is_left_alone(text: str) -> None:
    assert all(c.anchor.relations == [] for c in ORCH.parse(text).clauses)


# ---------------------------------------------------------------- a vague word before the word found
@pytest.mark.parametrize("vague", ["the thingy", "the thing,", "the whatsit", "that doohickey"])
def test_a_vague_noun_before_the_word_found_is_dropped(vague: str) -> None:
    assert heads(f"go to {vague} the kettle by the sink") == [("near", "kettle")]


# ---------------------------------------------------------------- the way to a place; accented nouns
@pytest.mark.parametrize("ask", ["could you show me the way to", "can you lead the way to", "tell me the way to",
                                 "point me in the direction of"])
def test_the_way_to_a_place_is_the_place(ask: str) -> None:
    assert heads(f"{ask} the vending machine") == [("near", "vending machine")]


def test_an_accented_room_is_a_room_and_a_place_an_aside_names() -> None:
    assert heads("I am meeting a friend in the caf\u00e9, can you take me there?") == [("in", "caf\u00e9")]


# ---------------------------------------------------------------- distances said as idioms
def test_a_spoken_decimal_at_the_start_is_a_distance_not_a_question_about_one() -> None:
    q = ORCH.parse("one point five metres behind the easel")
    assert (q.type, [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses]) == (
        "object_to_world", [("behind", "easel", 1.5)])


@pytest.mark.parametrize("text, dist", [("stop 30 cm short of the kiln", 0.3), ("halt ~1m short of the kiln", 1.0)])
def test_a_distance_short_of_an_object_is_a_distance_from_it(text: str, dist: float) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("at_distance", "kiln", dist)]


def test_short_of_without_a_distance_stays_this_side_of_it() -> None:
    assert heads("stop short of the kiln") == [("in_front_of", "kiln")]


@pytest.mark.parametrize("text", ["go as far from the kiln as you can", "go as far away as you can from the kiln",
                                  "move as far away from the kiln as possible"])
def test_as_far_from_as_you_can_is_farthest_from(text: str) -> None:
    assert heads(text) == [("farthest_from", "kiln")]


@pytest.mark.parametrize("text", ["come round to the front of the kiln", "go around to the front of the kiln"])
def test_round_to_is_to(text: str) -> None:
    assert heads(text) == [("near", "kiln")]


def test_showing_me_the_way_to() -> None:
    assert heads("would you mind showing me the way to the vending machine") == [("near", "vending machine")]


@pytest.mark.parametrize("flight", ["staircase", "stairs", "back stairs"])
def test_the_bottom_of_a_staircase_is_near_it(flight: str) -> None:
    q = ORCH.parse(f"meet me at the bottom of the {flight}")
    assert [(c.predicate, c.anchor.part) for c in q.clauses] == [("near", "bottom")]


# ---------------------------------------------------------------- what an aside or a later sentence says of the place
@pytest.mark.parametrize("pred, where", [("north_of", "north of the bike shed"), ("left_of", "to the left of the kiosk")])
def test_there_keeps_the_direction_an_aside_said(pred: str, where: str) -> None:
    q = ORCH.parse(f"The porter told me to wait {where}. Could you take me there?")
    assert [c.predicate for c in q.clauses] == [pred]


@pytest.mark.parametrize("after", ["Someone said it's behind the lifts.", "I think it is behind the lifts.",
                                   "The one behind the lifts, I think."])
def test_a_later_sentence_saying_where_the_object_is_is_its_relation(after: str) -> None:
    q = ORCH.parse(f"Excuse me, where's the mop cupboard? {after}")
    a = q.clauses[0].anchor
    assert (len(q.clauses), a.head, [(r.predicate, r.anchor.head) for r in a.relations]) == (
        1, "mop cupboard", [("behind", "lift")])


def test_a_later_sentence_about_something_else_adds_nothing() -> None:
    q = ORCH.parse("Where's the mop cupboard? The lifts are behind the stairs, so it is a long walk.")
    assert q.clauses[0].anchor.relations == []


# ---------------------------------------------------------------- how near, negated, is avoided
@pytest.mark.parametrize("neg", [", but not too close to the kiln", ", but not near the kiln", ", not so near the kiln",
                                 "and don't stand anywhere near the kiln", "and stay off the kiln"])
def test_a_negated_nearness_is_away_from(neg: str) -> None:
    assert heads(f"wait by the easel {neg}") == [("near", "easel"), ("away_from", "kiln")]


@pytest.mark.parametrize("neg", [", not by the kiln", ", not next to the kiln", ", but not behind the kiln"])
def test_a_rejected_place_is_still_ignored(neg: str) -> None:
    assert heads(f"wait by the easel {neg}") == [("near", "easel")]


# ---------------------------------------------------------------- verbs that are no places
@pytest.mark.parametrize("text", ["where is the stapler kept?", "where's the stapler got to?", "where has the stapler gone",
                                  "where is the stapler usually stored?", "where is standing the stapler?"])
def test_how_a_thing_is_kept_is_no_part_of_its_name(text: str) -> None:
    assert heads(text) == [("near", "stapler")]


@pytest.mark.parametrize("text", ["what's been left in front of the kiln?", "what was left in front of the kiln"])
def test_left_after_be_is_the_verb(text: str) -> None:
    q = ORCH.parse(text)
    assert (q.type, [(c.predicate, c.anchor.head) for c in q.clauses]) == ("object_to_object", [("in_front_of", "kiln")])


# ---------------------------------------------------------------- carrying into a room; rooms named by a noun; "which is"
@pytest.mark.parametrize("verb", ["take the basket into", "bring the tray into", "take the parcel to"])
def test_carrying_a_thing_into_a_room_is_the_room_not_a_route(verb: str) -> None:
    assert heads(f"{verb} the den and wait by the ottoman") == [("in", "den"), ("near", "ottoman")]


@pytest.mark.parametrize("said, head", [("the side room", "side room"), ("the day room", "day room"),
                                        ("the big room", "room"), ("the second room", "room"), ("the left room", "room")])
def test_a_room_is_named_by_the_noun_before_it(said: str, head: str) -> None:
    assert heads(f"go to {said}") == [("in", head)]


@pytest.mark.parametrize("which", ["which is somewhere near the window", "which is next to the window",
                                   "that is just by the window"])
def test_which_is_near_something_picks_the_object(which: str) -> None:
    q = ORCH.parse(f"wait by the ironing board, {which}, and face the door")
    a = q.clauses[0].anchor
    assert (len(q.clauses), a.head, [(r.predicate, r.anchor.head) for r in a.relations]) == (
        1, "ironing board", [("near", "window")])


# ---------------------------------------------------------------- refusals that were not needed
def test_the_rival_said_after_an_aside_is_part_of_the_aside() -> None:
    q = ORCH.parse("I think I left my keys on the stool, the red one in the den, not the old one in the study, "
                   "so could you go and look there for me?")
    assert q.clauses and not any("not" in c.anchor.text for c in q.clauses)


@pytest.mark.parametrize("way", ["down the corridor", "along the wall", "through the hall"])
def test_the_way_between_a_distance_and_its_direction_is_left_out(way: str) -> None:
    q = ORCH.parse(f"go 2 metres {way} towards the kiln")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("towards", "kiln", 2.0)]


def test_a_unit_word_is_no_distance_without_a_number() -> None:
    q = ORCH.parse("the dog brings mud in through the back door, so could you wait on the mat in front of it")
    assert q.clauses[-1].anchor.head == "mat"


def test_minus_and_a_number_before_a_noun_names_it() -> None:
    assert heads("go to the minus 80 freezer") == [("near", "freezer")]
    for text in ("go minus 2 left of the bed", "go minus 2 m left of the bed", "go minus 2"):
        with pytest.raises(Exception, match="negative"):
            ORCH.parse(text)


@pytest.mark.parametrize("pair", ["beds 2 and 3", "beds two and three"])
def test_two_labels_of_one_plural_noun_are_two_objects(pair: str) -> None:
    q = ORCH.parse(f"go between {pair}")
    c = q.clauses[0]
    assert (c.predicate, c.anchor.head, c.anchor.attributes, c.anchor2.head, c.anchor2.attributes) == (
        "between", "bed", ["2"], "bed", ["3"])


# ---------------------------------------------------------------- asides: "X's late", "For the stocktake,"
@pytest.mark.parametrize("aside", ["the courier's late", "the kettle's hot", "the floor's wet"])
def test_an_s_before_an_adjective_is_is(aside: str) -> None:
    assert heads(f"{aside}, so wait by the umbrella stand") == [("near", "umbrella stand")]


@pytest.mark.parametrize("lead", ["For the stocktake,", "For the photo,", "For a laugh,"])
def test_what_a_request_is_for_is_set_aside(lead: str) -> None:
    assert heads(f"{lead} stand left of the easel") == [("left_of", "easel")]


def test_a_viewpoint_for_someone_is_kept() -> None:
    q = ORCH.parse("For someone sitting on the ottoman, go to the left of it")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("left_of", "ottoman", "intrinsic")]


# ---------------------------------------------------------------- labels, restatements, warnings
def test_a_room_label_after_a_number_and_a_letter_label() -> None:
    q = ORCH.parse("go to the end of the cot in side room 4")
    assert q.clauses[0].anchor.relations[0].anchor.head == "side room"
    q = ORCH.parse("would you take me to meeting room C?")
    assert [(c.predicate, c.anchor.head, c.anchor.attributes) for c in q.clauses] == [("in", "meeting room", ["c"])]


def test_a_corrected_anchor_said_again_is_no_relation_to_itself() -> None:
    q = ORCH.parse("behind the kettle no the kiln behind the kiln")
    assert [(c.predicate, c.anchor.head, c.anchor.relations) for c in q.clauses] == [("behind", "kiln", [])]


def test_the_same_noun_after_not_then_another_is_a_correction() -> None:
    assert heads("go to the den uh not the den the study") == [("in", "study")]


@pytest.mark.parametrize("warning", ["You'll get too hot.", "You will get very wet."])
def test_a_warning_after_the_request_is_no_place(warning: str) -> None:
    assert heads(f"Would you move away from the kiln, please? {warning}") == [("away_from", "kiln")]


@pytest.mark.parametrize("bit", ["a bit", "a little", "slightly", "a little bit"])
def test_a_bit_to_the_side_keeps_the_side(bit: str) -> None:
    q = ORCH.parse(f"stand at the foot of the cot, {bit} to the left")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("left_of", "cot", None)]


def test_outside_x_then_a_side_of_it_is_the_side() -> None:
    assert heads("wait outside the pantry door, just to the right of it") == [("right_of", "pantry door")]
    assert heads("wait outside the pantry door") == [("near", "pantry door")]
