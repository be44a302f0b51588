"""Constructions of long errands and non-native speech (issue 12): sequence markers, return legs, route
segments that end at a goal, subject pronouns before imperatives, storeys, compound places, non-native
prepositions. Each test varies the words around one mechanism; none is a sentence of the phrasing corpus."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator

ORCH = Orchestrator()


def summary(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head if c.anchor else None, c.distance_m) for c in q.clauses]


# ---------------------------------------------------------------- sequence markers ("first ..., then ...")
@pytest.mark.parametrize("first,then", [
    ("first go to the pantry", "then wait by the freezer"),
    ("go to the pantry first", "and then wait by the freezer"),
    ("go to the pantry first,", "then wait by the freezer"),
    ("go to the pantry,", "next wait by the freezer"),
    ("go to the pantry,", "after that wait by the freezer"),
    ("go to the pantry and", "afterwards wait by the freezer"),
    ("go to the pantry,", "and finally wait by the freezer"),
    ("go to the pantry.", "Once you are there, wait by the freezer"),
    ("go to the pantry and", "when you get there wait by the freezer"),
    ("to start with, go to the pantry,", "then wait by the freezer"),
    ("go to the pantry,", "then after that wait by the freezer"),
])
def test_sequence_markers_join_the_steps_of_one_errand(first: str, then: str) -> None:
    assert summary(f"{first} {then}") == [("in", "pantry", None), ("near", "freezer", None)]


@pytest.mark.parametrize("step", ["go over to the armchair", "walk to the armchair", "find the armchair",
                                  "head for the armchair"])
def test_an_intermediate_step_to_the_anchor_is_one_clause(step: str) -> None:
    assert summary(f"go into the den, {step} and stop 1 m behind it") == [("in", "den", None),
                                                                          ("behind", "armchair", 1.0)]


@pytest.mark.parametrize("back", ["then come back", "and come back to me", "and then come back here",
                                  "then return to me", "and after that come back to me", ", then head back"])
def test_a_return_leg_after_the_goal_is_ignored(back: str) -> None:
    q = ORCH.parse(f"go to the printer by the window and wait there {back}")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "printer")]
    assert any("back" in w or "return" in w for w in q.ignored)


@pytest.mark.parametrize("text,want", [
    ("come back to me", [("near", "viewer", None)]),
    ("come back here", [("near", "viewer", None)]),
    ("go back to the kitchen", [("in", "kitchen", None)]),
])
def test_a_return_alone_is_the_goal(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


# ---------------------------------------------------------------- route segments that end at a goal
@pytest.mark.parametrize("route", ["go down the corridor", "walk along the hallway", "go through the double doors",
                                   "head across the lobby", "go past the lifts", "go up the ramp"])
@pytest.mark.parametrize("goal,want", [("to the laundry room", ("in", "laundry room")),
                                       ("into the laundry room", ("in", "laundry room")),
                                       ("to the vending machine", ("near", "vending machine"))])
def test_a_route_then_a_goal_keeps_the_goal(route: str, goal: str, want: tuple) -> None:
    q = ORCH.parse(f"{route} {goal} and stop 2 m from the dryer")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [(*want, None), ("at_distance", "dryer", 2.0)]


# ---------------------------------------------------------------- subject pronouns (non-native imperatives)
@pytest.mark.parametrize("you", ["you", "you must", "you should", "you need to", "you have to", "robot you"])
def test_a_subject_before_each_imperative(you: str) -> None:
    assert summary(f"{you} go in kitchen and {you} wait near of fridge") == [("in", "kitchen", None),
                                                                              ("near", "fridge", None)]


# ---------------------------------------------------------------- storeys name no place on the map
@pytest.mark.parametrize("storey", ["on the second floor", "on the ground floor", "on floor 3", "on level two",
                                    "on the top floor", "upstairs", "downstairs", "on the 4th floor"])
def test_a_storey_is_no_clause_and_no_relation(storey: str) -> None:
    q = ORCH.parse(f"go to the meeting room {storey} and wait by the projector")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("in", "meeting room"), ("near", "projector")]
    assert q.clauses[0].anchor.relations == []


# ---------------------------------------------------------------- compound places and noun homographs
@pytest.mark.parametrize("area", ["waiting area", "seating area", "loading area", "reception area", "dining area",
                                  "smoking area"])
def test_a_modified_filler_noun_is_a_place(area: str) -> None:
    assert summary(f"go to the {area}") == [("in", area, None)]
    assert summary(f"go to the {area} and stand behind the bench") == [("in", area, None), ("behind", "bench", None)]


@pytest.mark.parametrize("text", ["wait by the till", "wait next to the till, the one nearest the door",
                                  "go to the till and wait there until the manager comes"])
def test_till_after_a_determiner_is_a_noun(text: str) -> None:
    assert summary(text)[0][:2] == ("near", "till")


# ---------------------------------------------------------------- between
@pytest.mark.parametrize("closer", ["a little closer to", "a bit closer to", "slightly closer to", "closer to",
                                    "nearer to"])
def test_between_a_pair_then_closer_to_one_of_them(closer: str) -> None:
    assert summary(f"stand between the two beds, {closer} the window") == [
        ("between", "bed", None), ("closest_to", "window", None)]


@pytest.mark.parametrize("text", ["go between sofa with tv", "go in the middle from sofa and tv",
                                  "go in middle between sofa and tv", "stand between of sofa and of tv"])
def test_non_native_between(text: str) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head, c.anchor2.head if c.anchor2 else None) for c in q.clauses] == [
        ("between", "sofa", "tv")]


# ---------------------------------------------------------------- non-native question order and prepositions
@pytest.mark.parametrize("text,want", [
    ("go where is the sofa", [("near", "sofa", None)]),
    ("you go, where is table", [("near", "table", None)]),
    ("go to there where is the printer", [("near", "printer", None)]),
    ("go over of the table", [("above", "table", None)]),
    ("which object is most near of window?", [("closest_to", "window", None)]),
    ("go at the near of window", [("near", "window", None)]),
    ("go to door, stand front", [("in_front_of", "door", None)]),
    ("go to sofa, stay left side 1 meter", [("left_of", "sofa", 1.0)]),
])
def test_non_native_orders(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


# ---------------------------------------------------------------- pronouns and requests among clauses
@pytest.mark.parametrize("group,head", [("the vending machines", "vending machine"), ("the bins", "bin"),
                                        ("the two lockers", "locker")])
def test_them_is_a_group_named_by_one_noun_phrase(group: str, head: str) -> None:
    q = ORCH.parse(f"go to {group} by the entrance and wait about two metres to the right of them")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("right_of", head, 2.0)]


@pytest.mark.parametrize("want", ["I'd like you to", "I need you to", "we want you to", "I would like you to"])
def test_a_want_you_request_before_a_comma_is_kept(want: str) -> None:
    assert summary(f"{want} park about 30 cm from the wall, just right of the radiator") == [
        ("at_distance", "wall", 0.3), ("right_of", "radiator", None)]


@pytest.mark.parametrize("what", ["the one with the glass top", "the small one", "the ones by the window"])
def test_an_apposition_after_between_a_pair_is_not_the_second_anchor(what: str) -> None:
    q = ORCH.parse(f"what's on the little table between the two armchairs in the lounge, {what}?")
    assert [(c.predicate, c.anchor.head, c.anchor2.head if c.anchor2 else None) for c in q.clauses] == [
        ("on", "table", None), ("between", "armchair", "armchair"), ("in", "lounge", None)]


# ---------------------------------------------------------------- relative clauses and anaphoric "one"
@pytest.mark.parametrize("rel", ["that was", "that was left", "that used to be", "which was put", "that's usually",
                                 "that is"])
def test_a_relative_clause_with_a_past_verb_is_a_relation(rel: str) -> None:
    c = ORCH.parse(f"where is the box {rel} on the counter next to the sink?").clauses
    assert [(x.predicate, x.anchor.head) for x in c] == [("near", "box")]
    r = c[0].anchor.relations
    assert [(x.predicate, x.anchor.head) for x in r] == [("on", "counter")]
    assert [(x.predicate, x.anchor.head) for x in r[0].anchor.relations] == [("near", "sink")]


@pytest.mark.parametrize("one,ordinal", [("the last one", -1), ("the second one", 2), ("the first one", 1),
                                         ("the third one from the left", 3)])
def test_one_names_a_member_of_the_group_said_before(one: str, ordinal: int) -> None:
    c = ORCH.parse(f"head to the lockers opposite the staff room and wait by {one}").clauses
    assert len(c) == 1 and (c[0].predicate, c[0].anchor.head, c[0].anchor.ordinal) == ("near", "locker", ordinal)


@pytest.mark.parametrize("near", ["next to", "by", "beside", "near"])
def test_near_then_a_distance_from_it_is_one_clause(near: str) -> None:
    assert summary(f"could you stand {near} the trolley, about a metre from it?") == [("at_distance", "trolley", 1.0)]


# ---------------------------------------------------------------- bounds and hedges of distances
@pytest.mark.parametrize("text,want", [
    ("go maximum 1 meter from door", [("near", "door", 1.0)]),
    ("stay at most 1 m from the door", [("near", "door", 1.0)]),
    ("go no further than 1 m from the door", [("near", "door", 1.0)]),
    ("stay minimum 2 meter from oven", [("at_distance", "oven", 2.0)]),
    ("go 2 meter at least from oven", [("at_distance", "oven", 2.0)]),
    ("go not too far from door", [("near", "door", None)]),
    ("wait not so far from the lift", [("near", "lift", None)]),
])
def test_distance_bounds(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


# ---------------------------------------------------------------- more non-native imperatives
@pytest.mark.parametrize("text,want", [
    ("where can i to find the printer?", [("near", "printer", None)]),
    ("you must to go near sofa", [("near", "sofa", None)]),
    ("can go to fridge?", [("near", "fridge", None)]),
    ("could go near the sofa please?", [("near", "sofa", None)]),
    ("go near at fridge", [("near", "fridge", None)]),
    ("go to the fridge, there stop 1 meter before", [("in_front_of", "fridge", 1.0)]),
    ("go closer of fridge", [("closest_to", "fridge", None)]),
    ("which thing is more far from door?", [("farthest_from", "door", None)]),
])
def test_more_non_native_forms(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


# ---------------------------------------------------------------- several destinations in sequence
@pytest.mark.parametrize("text", ["go to the fridge, then to the sink", "first go to the fridge, then to the sink",
                                  "go to fridge and after to sink", "bring me to fridge, after to the sink",
                                  "go to the fridge and after that to the sink", "go to the fridge and go to the sink",
                                  "walk to the fridge and then walk over to the sink"])
def test_the_last_of_several_destinations_in_sequence_is_the_goal(text: str) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "sink")]
    assert any("fridge" in w for w in q.ignored)


def test_two_destinations_joined_by_and_are_still_refused() -> None:
    with pytest.raises(Exception, match="more than one destination"):
        ORCH.parse("go to the fridge and the sofa")


# ---------------------------------------------------------------- asides that carry the place
@pytest.mark.parametrize("where,want", [("I'm next to the stairs", ("near", "stairs")),
                                        ("I am in the living room", ("in", "living room")),
                                        ("we are sitting by the window", ("near", "window"))])
@pytest.mark.parametrize("order", ["{w}, come to me", "could you come to me? {w}.", "come over to me, {w}"])
def test_where_the_speaker_says_they_are_is_the_goal(where: str, want: tuple, order: str) -> None:
    q = ORCH.parse(order.format(w=where))
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [want]


@pytest.mark.parametrize("looking", ["I'm looking for the toilets", "I need the toilets", "I want the toilets"])
def test_the_thing_looked_for_is_the_antecedent_of_there(looking: str) -> None:
    assert summary(f"Hi there! {looking}, could you take me there?") == [("near", "toilet", None)]


@pytest.mark.parametrize("cue", ["as I'm looking at it", "as I look at it", "when I'm facing it",
                                 "while you are looking at it"])
def test_a_viewer_cue_after_a_comma_is_no_aside(cue: str) -> None:
    q = ORCH.parse(f"go left of the bookcase, {cue}")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("left_of", "bookcase", "relative")]


# ---------------------------------------------------------------- ordinals counted from the end, parts, "next"
@pytest.mark.parametrize("text,ordinal", [("go to the second last chair", -2), ("go to the last but one chair", -2),
                                          ("go to the second-to-last chair", -2), ("go to the third last chair", -3),
                                          ("go to the last but two chair", -3)])
def test_ordinals_counted_from_the_end(text: str, ordinal: int) -> None:
    c = ORCH.parse(text).clauses
    assert [(x.predicate, x.anchor.head, x.anchor.ordinal) for x in c] == [("near", "chair", ordinal)]


@pytest.mark.parametrize("part", ["start", "beginning"])
def test_the_start_of_a_corridor_is_a_part(part: str) -> None:
    c = ORCH.parse(f"wait at the {part} of the corridor").clauses
    assert [(x.predicate, x.anchor.head, x.anchor.part) for x in c] == [("in", "corridor", part)]


@pytest.mark.parametrize("text,head", [("go to the next room", "room"), ("wait by the next door", "door"),
                                       ("stop at the next bench on the left", "bench")])
def test_next_after_a_determiner_is_an_adjective(text: str, head: str) -> None:
    c = ORCH.parse(text).clauses
    assert len(c) == 1 and c[0].anchor.head == head and "next" in c[0].anchor.attributes


# ---------------------------------------------------------------- whom to wait for, bare parts of a room, named bays
@pytest.mark.parametrize("who", ["the porter", "my mum", "the guests", "a nurse", "him"])
def test_the_person_waited_for_is_no_place(who: str) -> None:
    q = ORCH.parse(f"go to the reception desk in the lobby and wait for {who} there")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "reception desk")]
    assert any(who in w for w in q.ignored)


@pytest.mark.parametrize("part", ["back", "front", "far end", "corner", "middle"])
def test_a_bare_part_after_a_room_is_the_room_s_part(part: str) -> None:
    c = ORCH.parse(f"go to the conference room and stand at the {part}, next to the coffee table").clauses
    assert [(x.predicate, x.anchor.head, x.anchor.part) for x in c] == [
        ("in", "conference room", part.split()[-1]), ("near", "coffee table", None)]


@pytest.mark.parametrize("name", ["three", "3", "twelve"])
def test_a_number_naming_an_object_before_in(name: str) -> None:
    c = ORCH.parse(f"take this trolley to bay {name} in the warehouse").clauses
    assert [(x.predicate, x.anchor.head, [(r.predicate, r.anchor.head) for r in x.anchor.relations]) for x in c] == [
        ("near", "bay", [("in", "warehouse")])]


# ---------------------------------------------------------------- non-native word order with distances and verbs
@pytest.mark.parametrize("text,want", [
    ("fridge 2 meter right side stop", [("right_of", "fridge", 2.0)]),
    ("go 2 meter sofa left", [("left_of", "sofa", 2.0)]),
    ("door 2 meter from stay", [("at_distance", "door", 2.0)]),
    ("in kitchen near fridge wait please", [("in", "kitchen", None), ("near", "fridge", None)]),
    ("go bathroom and wait door near", [("in", "bathroom", None), ("near", "door", None)]),
    ("wait door", [("near", "door", None)]),
    ("stand window please", [("near", "window", None)]),
    ("go window near, in bedroom", [("near", "window", None)]),
])
def test_non_native_postpositions_with_distances_and_verbs(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


# ---------------------------------------------------------------- terse operator abbreviations and bare directions
@pytest.mark.parametrize("text,want", [
    ("left fridge 1m", [("left_of", "fridge", 1.0)]),
    ("2 m north door", [("north_of", "door", 2.0)]),
    ("go btw sofa and tv", [("between", "sofa", None)]),
    ("go nr window", [("near", "window", None)]),
    ("go to rm 3", [("in", "room", None)]),
    ("go to charging stn", [("near", "charging station", None)]),
    ("go to table 4 in room 2", [("near", "table", None)]),
])
def test_terse_operator_forms(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


@pytest.mark.parametrize("text", ["btw, go to the fridge", "by the way, go to the fridge", "go to bed nr 3 please"])
def test_abbreviations_keep_their_other_readings(text: str) -> None:
    assert summary(text)[0][0] == "near" and summary(text)[0][1] in ("fridge", "bed")


# ---------------------------------------------------------------- speech: fillers, late correction markers, appositions
@pytest.mark.parametrize("text,want", [
    ("go to the bed uh the foot of the bed I mean", [("near", "bed", None)]),
    ("go to the sofa, the armchair I mean", [("near", "armchair", None)]),
    ("so like I need you to go to the uh kitchen yeah and stand near the oven", [("in", "kitchen", None),
                                                                                 ("near", "oven", None)]),
    ("right so go to the uh let me think the bathroom", [("in", "bathroom", None)]),
])
def test_speech_fillers_and_late_corrections(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


@pytest.mark.parametrize("filler", ["you know", "uh", "like", "I think"])
def test_an_apposition_without_a_comma(filler: str) -> None:
    c = ORCH.parse(f"um the printer {filler} the one by the window go there").clauses
    assert [(x.predicate, x.anchor.head, [r.anchor.head for r in x.anchor.relations]) for x in c] == [
        ("near", "printer", ["window"])]


@pytest.mark.parametrize("frame", ["is it okay if you", "is it ok if you", "would it be alright if you",
                                   "is it all right if you"])
@pytest.mark.parametrize("when", ["", " tonight", " for a while", " this afternoon"])
def test_polite_if_you_frames_and_time_words(frame: str, when: str) -> None:
    assert summary(f"{frame} stay about two metres from my bed{when}?") == [("at_distance", "bed", 2.0)]


@pytest.mark.parametrize("verb", ["wait", "park", "stand"])
@pytest.mark.parametrize("facing", ["facing the door", "face to face with the door"])
def test_a_heading_that_is_the_only_place_is_in_front_of_it(verb: str, facing: str) -> None:
    assert summary(f"{verb} {facing}") == [("in_front_of", "door", None)]
    q = ORCH.parse(f"{verb} 1 m from the sofa, facing the door")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("at_distance", "sofa")]


@pytest.mark.parametrize("text,want", [
    ("go to the cot and wait at its foot, about a metre away", [("at_distance", "cot", 1.0)]),
    ("go to the cot and wait at its foot", [("near", "cot", None)]),
    ("stand in front of the second shelf, about half a metre back from it", [("in_front_of", "shelf", 0.5)]),
    ("stand left of the cabinet, 1 m from it", [("left_of", "cabinet", 1.0)]),
    ("park at the end of the corridor but keep out of the way of the trolleys", [("near", "corridor", None),
                                                                                 ("away_from", "trolley", None)]),
])
def test_parts_of_it_and_distances_from_it(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


# ---------------------------------------------------------------- purposes, conditions, durations
@pytest.mark.parametrize("tail", ["in order to help me with the dishes", "unless it is raining",
                                  "for about ten minutes", "for a couple of minutes", "so as to let the guests in"])
def test_purposes_conditions_and_durations_are_no_place(tail: str) -> None:
    q = ORCH.parse(f"wait by the sink {tail}")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "sink")]


@pytest.mark.parametrize("text", ["wait 2 minutes by the door", "go to the door and wait 5 min",
                                  "wait by the door 30 seconds"])
def test_a_duration_is_no_distance(text: str) -> None:
    assert summary(text) == [("near", "door", None)]


def test_unless_a_place_is_still_refused() -> None:
    with pytest.raises(Exception, match="not supported"):
        ORCH.parse("go to the window unless near the door")


@pytest.mark.parametrize("nearer", ["a little nearer", "nearer", "slightly nearer"])
def test_between_then_nearer_one(nearer: str) -> None:
    assert summary(f"stand between the bookcase and the window, {nearer} the window") == [
        ("between", "bookcase", None), ("closest_to", "window", None)]


@pytest.mark.parametrize("side", ["on the left", "on the right"])
def test_a_side_after_an_ordinal_picks_the_object(side: str) -> None:
    c = ORCH.parse(f"stop at the third locker from the door, {side}").clauses
    assert [(x.predicate, x.anchor.head, x.anchor.ordinal) for x in c] == [("near", "locker", 3)]


def test_the_side_facing_an_object_is_near_it() -> None:
    assert summary("wait in front of the fish tank, on the side facing the reception") == [
        ("in_front_of", "fish tank", None), ("near", "reception", None)]


@pytest.mark.parametrize("text,head", [("in storage room is big shelf, go in front of it 1 meter", "shelf"),
                                       ("in the lobby is a sofa, wait behind it", "sofa")])
def test_an_existential_names_the_antecedent(text: str, head: str) -> None:
    c = ORCH.parse(text).clauses
    assert (c[-1].anchor.head, c[-1].predicate) == (head, "behind" if "behind" in text else "in_front_of")


@pytest.mark.parametrize("this", ["this one", "that one"])
def test_this_one_apposition(this: str) -> None:
    c = ORCH.parse(f"go to chair, {this} near window").clauses
    assert [(x.predicate, x.anchor.head, [r.anchor.head for r in x.anchor.relations]) for x in c] == [
        ("near", "chair", ["window"])]


# ---------------------------------------------------------------- halfway, a start point, a distance after towards
@pytest.mark.parametrize("text,want", [
    ("go half way from the sofa to the tv", ("between", "sofa", "tv", None)),
    ("go to the point halfway from the bed to the door", ("between", "bed", "door", None)),
    ("go halfway to the door", ("between", "viewer", "door", None)),
    ("start at the sink and go 2 metres towards the oven", ("towards", "sink", "oven", 2.0)),
    ("starting from the bench, walk 3 m towards the lift", ("towards", "bench", "lift", 3.0)),
    ("go toward the window 2 meter from the bed", ("towards", "bed", "window", 2.0)),
])
def test_halfway_start_points_and_towards(text: str, want: tuple) -> None:
    c = ORCH.parse(text).clauses
    assert [(x.predicate, x.anchor.head, x.anchor2.head if x.anchor2 else None, x.distance_m) for x in c] == [want]


@pytest.mark.parametrize("text,want", [
    ("stay within reach of the bed, on the window side", [("near", "bed", None), ("near", "window", None)]),
    ("wait by the bed, on the door side", [("near", "bed", None), ("near", "door", None)]),
    ("wait on the side of the bed", [("near", "bed", None)]),
    ("go to where the old piano used to be, next to the bookshelf", [("near", "piano", None),
                                                                       ("near", "bookshelf", None)]),
])
def test_sides_named_by_an_object_and_former_places(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


@pytest.mark.parametrize("lead", ["The thing is,", "Here's what I need:", "So the plan is:", "The problem is,"])
def test_discourse_leads_are_no_place(lead: str) -> None:
    assert summary(f"{lead} go to the kitchen and wait by the sink") == [("in", "kitchen", None), ("near", "sink", None)]


@pytest.mark.parametrize("see", ["See that door at the end?", "You see this door at the end?"])
def test_a_question_aside_with_that_introduces_the_antecedent(see: str) -> None:
    assert summary(f"{see} Stop in front of it.")[0][:2] == ("in_front_of", "door")


@pytest.mark.parametrize("lead", ["", "Ok so, ", "Hey robot, ", "Sorry to bother you. ", "First, "])
def test_a_where_question_after_a_lead_keeps_its_modifiers_on_the_object(lead: str) -> None:
    c = ORCH.parse(f"{lead}where is the spare monitor on the desk by the window, next to the dead plant?").clauses
    assert [(x.predicate, x.anchor.head) for x in c] == [("near", "monitor")]
    assert sorted(r.anchor.head for r in c[0].anchor.relations) == ["desk", "plant"]


@pytest.mark.parametrize("tail", ["", ", please", ", thanks!", " please"])
def test_stay_out_of_is_no_route(tail: str) -> None:
    assert summary(f"go to the centre of the hall, and stay out of the spotlight{tail}") == [
        ("in", "hall", None), ("away_from", "spotlight", None)]


# ---------------------------------------------------------------- article drops (non-native, speech)
@pytest.mark.parametrize("text,want", [
    ("go to kitchen actually dining room", [("in", "dining room", None)]),
    ("go to vending machine no wait water fountain", [("near", "water fountain", None)]),
    ("go to sofa sorry armchair", [("near", "armchair", None)]),
    ("go to nearest seating", [("near", "seating", None)]),
    ("where's nearest fire extinguisher", [("near", "fire extinguisher", None)]),
    ("stop foot from door", [("at_distance", "door", 0.3048)]),
    ("stand about metre in front of the tv", [("in_front_of", "tv", 1.0)]),
    ("go to foot of bed", [("near", "bed", None)]),
    ("stand between bust and fountain but bit closer to bust", [("between", "bust", None), ("closest_to", "bust", None)]),
])
def test_article_drops(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


def test_an_ordinal_corrected_without_articles() -> None:
    c = ORCH.parse("what's on second no third shelf").clauses
    assert [(x.predicate, x.anchor.head, x.anchor.ordinal) for x in c] == [("on", "shelf", 3)]


@pytest.mark.parametrize("one", ["big one in second gallery", "the big one in the second gallery"])
def test_an_apposition_one_without_its_article(one: str) -> None:
    c = ORCH.parse(f"take me to painting, {one}, and stop two metres in front of it").clauses
    assert [(x.predicate, x.anchor.head, [r.anchor.head for r in x.anchor.relations]) for x in c] == [
        ("in_front_of", "painting", ["gallery"])]


@pytest.mark.parametrize("cue", ["how i see it from here", "how i see it", "as i see it"])
def test_a_viewer_cue_without_a_comma_ends_the_noun_phrase(cue: str) -> None:
    q = ORCH.parse(f"go left from desk {cue}")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("left_of", "desk", "relative")]


@pytest.mark.parametrize("idiom", ["hang around", "stick around", "hang about", "wait around"])
def test_waiting_idioms(idiom: str) -> None:
    assert summary(f"{idiom} right behind my chair") == [("behind", "chair", None)]
    assert summary(f"{idiom} near the door") == [("near", "door", None)]


def test_around_a_place_is_no_idiom() -> None:
    assert summary("wait around the corner")[0][:2] == ("near", "corner")


# ---------------------------------------------------------------- speech transcripts without punctuation
@pytest.mark.parametrize("text,want", [
    ("go stand between the sofa and the tv while i look for the toner and keep clear of the fire exit",
     [("between", "sofa", None), ("away_from", "fire exit", None)]),
    ("hover a metre from the stove while i'm cooking but keep away from the bin",
     [("at_distance", "stove", 1.0), ("away_from", "bin", None)]),
    ("go through the living room past the aquarium into the study and wait about 2 m from the desk",
     [("in", "study", None), ("at_distance", "desk", 2.0)]),
])
def test_clauses_after_a_subordinate_without_commas(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


def test_an_apposition_without_a_comma_after_a_long_noun_phrase() -> None:
    c = ORCH.parse("take me to the painting of the woman the big one in the second gallery").clauses
    assert [(x.predicate, x.anchor.head, [r.anchor.head for r in x.anchor.relations]) for x in c] == [
        ("near", "painting", ["gallery"])]


@pytest.mark.parametrize("verb", ["walk", "go", "head"])
def test_a_motion_verb_after_the_origin_without_a_comma(verb: str) -> None:
    c = ORCH.parse(f"from the elevators {verb} about five metres towards the break room").clauses
    assert [(x.predicate, x.anchor.head, x.anchor2.head, x.distance_m) for x in c] == [
        ("towards", "elevator", "break room", 5.0)]


# ---------------------------------------------------------------- an aside sentence before any kind of command
@pytest.mark.parametrize("aside", ["The guests arrive at six.", "The kettle is broken again.", "It is raining outside, so",
                                   "My feet are killing me,", "My sister left her bag somewhere."])
@pytest.mark.parametrize("command,want", [
    ("1 yd behind swivel chair", [("behind", "swivel chair", 0.9144)]),
    ("bed, foot of it, wait there", [("near", "bed", None)]),
    ("could you take me to the last desk by the window?", [("near", "desk", None)]),
    ("stand 1 m behind the sofa", [("behind", "sofa", 1.0)]),
    ("head to the meeting room and wait by the door", [("in", "meeting room", None), ("near", "door", None)]),
    ("go to the left of the piano, for someone sitting at it", [("left_of", "piano", None)]),
])
def test_an_aside_before_any_command(aside: str, command: str, want: list[tuple]) -> None:
    assert summary(f"{aside} {command}") == want


@pytest.mark.parametrize("near", ["close to", "near", "next to", "beside"])
def test_an_apposition_one_close_to(near: str) -> None:
    c = ORCH.parse(f"stop at the second door on the left, the one {near} the fire extinguisher").clauses
    assert [(x.predicate, x.anchor.head, [r.anchor.head for r in x.anchor.relations if r.anchor.head != "viewer"])
            for x in c] == [("near", "door", ["fire extinguisher"])]
