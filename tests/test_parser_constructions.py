"""Constructions, not sentences (issue 12 item 1): asides around the request, viewpoints of people and of
other objects, final headings, visit verbs. Each test varies the words around one mechanism."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator
from mapg_robot.grounding.orchestrator.wn_nouns import is_person

ORCH = Orchestrator()


def summary(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head if c.anchor else None, c.distance_m, c.frame) for c in q.clauses]


@pytest.mark.parametrize("aside", [
    "the electrician is coming at three",
    "my sister dropped her keys somewhere",
    "the floor was mopped this morning",
    "ok listen",
    "right",
])
@pytest.mark.parametrize("joiner", [", so", ",", ". So", ". Could you"])
def test_a_statement_or_discourse_before_the_request_is_ignored(aside: str, joiner: str) -> None:
    verb = "" if joiner.endswith("you") else " please"
    text = f"{aside}{joiner}{verb} wait 2 m from the radiator in the hall"
    assert summary(text) == [("at_distance", "radiator", 2.0, "auto")], text


@pytest.mark.parametrize("asking", ["I'd like you to", "I need you to", "could you", "we want you to"])
def test_a_statement_joined_by_and_before_a_request(asking: str) -> None:
    text = f"the parcel is late and {asking} stand behind the armchair"
    assert summary(text) == [("behind", "armchair", None, "auto")]


@pytest.mark.parametrize("lead", ["after lunch", "tomorrow", "before dinner", "at noon", "in ten minutes"])
def test_a_time_adverbial_before_the_request(lead: str) -> None:
    q = ORCH.parse(f"{lead} I need you to go near the heater")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "heater")]
    assert any(lead.split()[0] in w for w in q.ignored)


@pytest.mark.parametrize("verb,pred", [("check under", "below"), ("look behind", "behind"), ("check near", "near"),
                                       ("look on", "on")])
def test_a_visit_verb_before_a_place(verb: str, pred: str) -> None:
    assert summary(f"can you {verb} the bookcase")[0][:2] == (pred, "bookcase")


@pytest.mark.parametrize("who", ["the patient", "the driver", "my grandmother", "a nurse", "the pianist"])
def test_a_person_s_point_of_view_is_the_anchor_s_own(who: str) -> None:
    owner = who.split()[-1] + "'s"
    assert summary(f"go to the left of the bench from {' '.join(who.split()[:-1])} {owner} point of view") == \
        [("left_of", "bench", None, "intrinsic")]


@pytest.mark.parametrize("who", ["the driver", "a passenger", "the cook"])
def test_for_a_person_is_the_intrinsic_frame(who: str) -> None:
    assert summary(f"stand to the right of the cart for {who}") == [("right_of", "cart", None, "intrinsic")]


@pytest.mark.parametrize("posture", ["if you sit on it", "if someone lies in it", "when somebody sits on it"])
def test_an_if_clause_with_a_posture_is_the_intrinsic_frame(posture: str) -> None:
    assert summary(f"go to the left of the bed {posture}") == [("left_of", "bed", None, "intrinsic")]


@pytest.mark.parametrize("seen", ["as seen from the couch", "from the tv's point of view", "viewed from the door"])
def test_another_object_s_viewpoint_is_ignored_not_refused(seen: str) -> None:
    q = ORCH.parse(f"go to the left of the piano {seen}")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("left_of", "piano", "auto")]
    assert seen in q.ignored


@pytest.mark.parametrize("heading", ["facing the tv", "facing it", "looking towards the door", "turned towards the window"])
def test_a_final_heading_is_ignored_not_refused(heading: str) -> None:
    q = ORCH.parse(f"stop 1 m in front of the sofa, {heading}, and wait")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("in_front_of", "sofa", 1.0)]
    assert heading in q.ignored


def test_person_nouns_from_wordnet() -> None:
    assert all(is_person(w) for w in ("patient", "surgeon", "grandfather", "cashier", "doctors"))
    assert not any(is_person(w) for w in ("sofa", "bed", "window", "piano", "wheelchair", ""))


@pytest.mark.parametrize("noise", ["blah blah uh so yeah", "so um yeah okay well", "zorp flim"])
def test_the_command_is_recovered_from_where_a_predicate_starts(noise: str) -> None:
    q = ORCH.parse(f"{noise} behind the sofa 2 m")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("behind", "sofa", 2.0)]


@pytest.mark.parametrize("text,want", [
    ("stand at between of chair and table", [("between", "chair", None, "auto")]),
    ("go to behind of the wardrobe", [("behind", "wardrobe", None, "auto")]),
    ("wait on under the stairs", [("below", "stairs", None, "auto")]),
    ("go near printer right side 2 meter", [("right_of", "printer", 2.0, "auto")]),
    ("go to cupboard front side", [("in_front_of", "cupboard", None, "auto")]),
    ("sink left side stand", [("left_of", "sink", None, "auto")]),
    ("stay before the lift 1 meter", [("in_front_of", "lift", 1.0, "auto")]),
])
def test_non_native_prepositions_and_order(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


@pytest.mark.parametrize("text,n", [("go to the second of the three chairs", 2), ("wait by the last of the beds", -1),
                                    ("the first of those doors, go there", 1)])
def test_an_ordinal_among_a_group(text: str, n: int) -> None:
    c = ORCH.parse(text).clauses[0]
    assert c.anchor.ordinal == n and c.anchor.head in ("chair", "bed", "door")


@pytest.mark.parametrize("text,rel", [
    ("go to the bin, it's the blue one beside the fridge", ("near", "fridge")),
    ("take me to the toilets, they are next to the lifts", ("near", "lift")),
    ("go to the reception desk, the big round one by the entrance, and wait there", ("near", "entrance")),
    ("wait by the heater, it is under the window", ("below", "window")),
])
def test_an_apposition_or_pronoun_copula_describes_the_anchor(text: str, rel: tuple[str, str]) -> None:
    q = ORCH.parse(text)
    assert len(q.clauses) == 1
    assert [(r.predicate, r.anchor.head) for r in q.clauses[0].anchor.relations] == [rel]


@pytest.mark.parametrize("polite", ["if it's not too much trouble,", "if it is not a problem,", ""])
@pytest.mark.parametrize("idiom", ["make your way", "get yourself over", "pop over", "I'd love for you to go"])
def test_politeness_and_motion_idioms(polite: str, idiom: str) -> None:
    assert summary(f"{polite} {idiom} to the laundry room") == [("in", "laundry room", None, "auto")]


def test_a_negated_place_alone_is_still_refused() -> None:
    from mapg_robot.grounding.orchestrator import ParseError

    for text in ("not near the stove", "stand not 2 m from the door"):
        with pytest.raises(ParseError):
            ORCH.parse(text)


@pytest.mark.parametrize("neg", [", not in front of the screen", "and not behind the door", ", not by the window"])
def test_a_negated_constraint_after_a_positive_one_is_ignored_and_said(neg: str) -> None:
    """(How near, negated, is avoided: "but not (too) near / close to X" is away_from, test_parser_s16_mechanisms.py.)"""
    q = ORCH.parse(f"wait by the trolley {neg}")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "trolley")]
    assert any("not" in w for w in q.ignored)


@pytest.mark.parametrize("text,head", [
    ("uh go to the like the dishwasher", "dishwasher"),
    ("move about three feet behind the wardrobe yeah", "wardrobe"),
    ("go to the sofa no the armchair sorry", "armchair"),
    ("wait by the printer thingy", "printer"),
    ("go to the my desk", "desk"),
    ("stand near the heater um", "heater"),
])
def test_speech_fillers_do_not_become_part_of_the_head(text: str, head: str) -> None:
    assert ORCH.parse(text).clauses[0].anchor.head == head


@pytest.mark.parametrize("mid", ["centre", "center", "middle"])
@pytest.mark.parametrize("prep", ["near", "by", "at"])
def test_a_region_part_after_a_preposition(prep: str, mid: str) -> None:
    c = ORCH.parse(f"wait {prep} the {mid} of the rug").clauses[0]
    assert c.anchor.head == "rug"


@pytest.mark.parametrize("text,head,part", [("go to bed foot", "bed", "foot"), ("wait by the table edge", "table", "edge"),
                                            ("stand at the desk corner", "desk", "corner")])
def test_a_part_noun_after_its_object(text: str, head: str, part: str) -> None:
    a = ORCH.parse(text).clauses[0].anchor
    assert (a.head, a.part) == (head, part)


@pytest.mark.parametrize("text", ["take me to the lockers, past the gym", "past the gym, take me to the lockers",
                                  "go through the lobby and wait by the lockers, past the gym"])
def test_a_route_without_distance_before_or_after_the_goal_is_ignored(text: str) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "locker")]


@pytest.mark.parametrize("restate,frame", [("my left", "relative"), ("your left", "relative"),
                                           ("the cabinet's left", "intrinsic"), ("its left", "intrinsic")])
def test_a_restated_direction_sets_the_frame(restate: str, frame: str) -> None:
    assert summary(f"go to the left of the cabinet, {restate}") == [("left_of", "cabinet", None, frame)]


def test_a_viewer_possessive_before_of() -> None:
    assert summary("stand to your right of the door") == [("right_of", "door", None, "relative")]


@pytest.mark.parametrize("count", ["from", "after", "counting from", "past"])
def test_an_ordinal_counted_from_an_object(count: str) -> None:
    a = ORCH.parse(f"go to the third locker {count} the door").clauses[0].anchor
    assert (a.head, a.ordinal, [(r.predicate, r.anchor.head) for r in a.relations]) == \
        ("locker", 3, [("closest_to", "door")])


@pytest.mark.parametrize("text", ["go to bed number 4", "go to bed no 4", "go to bed 4"])
def test_a_number_names_the_object(text: str) -> None:
    a = ORCH.parse(text).clauses[0].anchor
    assert a.head == "bed" and "4" in a.attributes


def test_the_opposite_side_from_an_object() -> None:
    a = ORCH.parse("stand on the opposite side of the bed from the window").clauses[0].anchor
    assert (a.head, a.part, [(r.predicate, r.anchor.head) for r in a.relations]) == \
        ("bed", "side", [("farthest_from", "window")])


@pytest.mark.parametrize("filler", ["space", "gap", "area", "spot"])
def test_a_filler_noun_before_a_predicate_names_no_object(filler: str) -> None:
    assert summary(f"wait in the {filler} between the sofa and the armchair")[0][:2] == ("between", "sofa")


@pytest.mark.parametrize("was", ["used to be", "stood", "is", "was"])
def test_the_spot_where_an_object_was(was: str) -> None:
    assert summary(f"go to the spot where the old piano {was}")[0][:2] == ("near", "piano")


@pytest.mark.parametrize("adj", ["safe", "good", "respectful"])
def test_a_safe_distance_is_away_from(adj: str) -> None:
    assert summary(f"keep a {adj} distance from the cooker")[0][:2] == ("away_from", "cooker")


@pytest.mark.parametrize("text,pred,head", [("park in line with the bookshelf", "near", "bookshelf"),
                                            ("go to whichever table is closest to the window", "near", "table"),
                                            ("stand halfway along the corridor", "in", "corridor")])
def test_more_ways_to_name_a_place(text: str, pred: str, head: str) -> None:
    assert summary(text)[0][:2] == (pred, head)


@pytest.mark.parametrize("text,want", [
    ("go left the sofa", [("left_of", "sofa", None, "auto")]),
    ("stand right the window", [("right_of", "window", None, "auto")]),
    ("go to back the sofa", [("behind", "sofa", None, "auto")]),
    ("go there where is the lamp", [("near", "lamp", None, "auto")]),
])
def test_non_native_missing_of_and_where_is(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


@pytest.mark.parametrize("text,want", [
    ("1 meter left from sofa stand", [("left_of", "sofa", 1.0, "auto")]),
    ("door from 2 meter stop", [("at_distance", "door", 2.0, "auto")]),
    ("where is the tv stand", [("near", "tv stand", None, "auto")]),
])
def test_a_verb_or_a_distance_said_last(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


@pytest.mark.parametrize("text,pred", [("sofa left what is?", "left_of"), ("shelf on top is what?", "on"),
                                       ("oven behind what is", "behind")])
def test_a_question_word_said_last(text: str, pred: str) -> None:
    q = ORCH.parse(text)
    assert q.type == "object_to_object" and q.clauses[0].predicate == pred


@pytest.mark.parametrize("text,head,attr", [("the back corridor", "corridor", "back"), ("the corner office", "office",
                                                                                          "corner"),
                                            ("the rear entrance", "entrance", "rear")])
def test_a_position_word_before_a_noun_is_an_attribute(text: str, head: str, attr: str) -> None:
    a = ORCH.parse(f"go to {text}").clauses[0].anchor
    assert a.head == head and attr in a.attributes


@pytest.mark.parametrize("compound", ["back door", "side table", "front door", "front desk"])
def test_a_lexicalized_compound_stays_the_head(compound: str) -> None:
    assert ORCH.parse(f"go to the {compound}").clauses[0].anchor.head == compound


@pytest.mark.parametrize("owner", ["my mum's", "grandpa's", "the nurse's"])
def test_a_person_s_possession_is_not_a_place(owner: str) -> None:
    a = ORCH.parse(f"go to {owner} armchair").clauses[0].anchor
    assert a.head == "armchair" and not a.relations


def test_an_object_s_possession_is_a_relation() -> None:
    a = ORCH.parse("go to the kitchen's sink").clauses[0].anchor
    assert a.head == "sink" and [(r.predicate, r.anchor.head) for r in a.relations] == [("in", "kitchen")]


@pytest.mark.parametrize("participle", ["hanging above", "sitting on", "standing beside", "mounted over"])
def test_a_participle_before_a_predicate_ends_the_noun(participle: str) -> None:
    a = ORCH.parse(f"wait by the lamp {participle} the table").clauses[0].anchor
    assert a.head == "lamp" and len(a.relations) == 1


def test_wordnet_persons_that_are_household_objects_are_objects() -> None:
    assert not any(is_person(w) for w in ("monitor", "printer", "speaker", "ottoman"))
    assert is_person("mum") and is_person("grandmother")


@pytest.mark.parametrize("det", ["her", "his", "their"])
def test_a_possessive_determiner_before_a_noun(det: str) -> None:
    assert summary(f"sit to the right of {det} bed, about 50 cm away") == [("right_of", "bed", 0.5, "auto")]


@pytest.mark.parametrize("marker", ["make that", "scratch that", "correction", "my mistake", "strike that"])
def test_self_correction_markers(marker: str) -> None:
    assert summary(f"go to the kitchen, {marker}, the bathroom")[0][:2] == ("in", "bathroom")
    assert summary(f"stop 1 m, {marker} 2 m from the door") == [("at_distance", "door", 2.0, "auto")]


@pytest.mark.parametrize("frame", ["any chance you could", "can I get you to", "would it be possible for you to",
                                   "I was wondering if you could", "is there any way you could"])
def test_a_polite_frame_naming_the_robot_before_the_verb(frame: str) -> None:
    assert summary(f"{frame} park next to the vending machine")[0][:2] == ("near", "vending machine")


def test_which_way_is_a_where_question() -> None:
    assert summary("which way is the cafeteria?")[0][1] == "cafeteria"


@pytest.mark.parametrize("text,want", [
    ("go b/w sofa and tv", [("between", "sofa", None, "auto")]),
    ("stop @ door", [("near", "door", None, "auto")]),
    ("go near sink + left of stove", [("near", "sink", None, "auto"), ("left_of", "stove", None, "auto")]),
    ("1m L of desk", [("left_of", "desk", 1.0, "auto")]),
    ("2 m R of the bin", [("right_of", "bin", 2.0, "auto")]),
])
def test_terse_operator_notation(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


@pytest.mark.parametrize("text,frame", [("go to the sofa's left from my view", "relative"),
                                        ("stand on its left as you face it, the sofa", None),
                                        ("go to the left of the desk from my view, its left", "relative")])
def test_two_frames_in_one_clause_take_the_viewpoint_said_in_words(text: str, frame: str | None) -> None:
    try:
        q = ORCH.parse(text)
    except Exception:
        assert frame is None                     # no antecedent for "its": that one may still be refused
        return
    assert q.clauses[0].frame == frame and any("frame" in w for w in q.ignored)


@pytest.mark.parametrize("event", ["till the game's over", "until the film starts", "before the meeting begins",
                                   "until the kettle boils"])
def test_a_time_clause_with_an_event_is_no_place(event: str) -> None:
    q = ORCH.parse(f"wait by the sofa {event}")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "sofa")]


@pytest.mark.parametrize("who,frame", [("the patient's", "intrinsic"), ("my", "relative"), ("your", "relative")])
def test_a_person_s_side_of_an_object(who: str, frame: str) -> None:
    assert summary(f"wait on {who} right side of the bed") == [("right_of", "bed", None, frame)]


@pytest.mark.parametrize("cue", ["as you look at the screen", "if you're facing the headboard", "when you face it",
                                 "while you are looking at it"])
def test_the_viewer_looking_at_something_is_the_relative_frame(cue: str) -> None:
    assert summary(f"go to the left of the bed {cue}") == [("left_of", "bed", None, "relative")]


@pytest.mark.parametrize("text,frame", [
    ("wait on the left-hand side of the sofa, as someone sitting on it would see it", "intrinsic"),
    ("go to the right of the bed, the right side when you're lying in it", "intrinsic"),
    ("go left of the shelf, left from your perspective", "relative"),
])
def test_a_restated_direction_with_a_viewpoint(text: str, frame: str) -> None:
    assert len(ORCH.parse(text).clauses) == 1 and ORCH.parse(text).clauses[0].frame == frame


@pytest.mark.parametrize("text,want", [
    ("There's a red chair by the window. Go 1 m behind it.", ("behind", "chair", 1.0)),
    ("There is a puddle by the sink, go 1 m from it", ("at_distance", "puddle", 1.0)),
    ("See the lamp over there? Wait to its left.", ("left_of", "lamp", None)),
    ("I left my keys on the table, could you go there?", ("near", "table", None)),
    ("It's getting dark, so could you wait by the lamp?", ("near", "lamp", None)),
])
def test_a_pronoun_names_what_an_aside_introduced(text: str, want: tuple) -> None:
    q = ORCH.parse(text)
    c = q.clauses[0]
    assert len(q.clauses) == 1 and (c.predicate, c.anchor.head, c.distance_m) == want


@pytest.mark.parametrize("way", ["follow the corridor", "cross the lobby", "exit the lift", "go through the double doors",
                                 "go down the hall, turn left", "take the stairs"])
def test_a_route_segment_before_the_request_is_ignored(way: str) -> None:
    q = ORCH.parse(f"{way}, and wait next to the vending machine")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "vending machine")]


@pytest.mark.parametrize("text,want", [
    ("where can I sit near the window?", ("near", "window")),
    ("where's a good place to wait near the entrance?", ("near", "entrance")),
    ("where is a quiet spot behind the stage", ("behind", "stage")),
])
def test_where_questions_about_a_place(text: str, want: tuple) -> None:
    assert summary(text)[0][:2] == want


@pytest.mark.parametrize("text", ["do you know if there's anything under the bed?",
                                  "can you tell me what is under the bed?", "i wonder what's under the bed"])
def test_an_embedded_object_question(text: str) -> None:
    q = ORCH.parse(text)
    assert q.type == "object_to_object" and (q.clauses[0].predicate, q.clauses[0].anchor.head) == ("below", "bed")
