"""Constructions that the third phrasing corpus measured as missing (issue 12 item 1/2): self-corrections
that restate a distance or retract a choice, constraints said as what to avoid, the room of a context aside,
o2o questions without a question word, restatements, verb-last clauses after "and", parts named by what they
face. Each test varies the words around one mechanism; none is a sentence of a phrasing corpus."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator
from mapg_robot.grounding.orchestrator.normalize import tokenize

ORCH = Orchestrator()


def summary(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head if c.anchor else None, c.distance_m) for c in q.clauses]


# ---------------------------------------------------------------- tokens: dashes, accents, "'s" as a verb
def test_a_spaced_dash_sets_off_an_aside_like_a_comma() -> None:
    assert tokenize("go to the hall \u2014 the big one \u2014 and wait") == \
        ["go", "to", "the", "hall", ",", "the", "big", "one", ",", "and", "wait"]
    assert tokenize("stay 2-3 m from it") == ["stay", "2", "to", "3", "m", "from", "it"]


def test_accented_letters_stay_in_their_word() -> None:
    assert summary("walk to the caf\u00e9 by the lobby") == [("in", "caf\u00e9", None)]   # a room, as "cafe" is


@pytest.mark.parametrize("lead", ["the cat's snoozing in the den", "the cat's been sick in the den",
                                  "the cat's just gone into the den"])
def test_an_s_before_a_verb_or_preposition_is_is_or_has(lead: str) -> None:
    assert "is" in tokenize(lead)
    assert summary(f"{lead}, so go and wait by the piano") == [("in", "den", None), ("near", "piano", None)]


# ---------------------------------------------------------------- self-corrections
@pytest.mark.parametrize("said,metres", [
    ("stand about half a metre no a metre from the kettle", 1.0),
    ("stand roughly two feet, sorry, make it three feet from the kettle", 0.9144),
    ("stand 2 m from the kettle, make it 3", 3.0),
    ("stand two metres from the kettle, four, make it four", 4.0),
])
def test_a_corrected_distance_replaces_the_one_said_before(said: str, metres: float) -> None:
    got = summary(said)
    assert len(got) == 1 and got[0][:2] == ("at_distance", "kettle") and got[0][2] == pytest.approx(metres)


def test_a_bare_corrected_number_keeps_the_old_unit_and_the_rest_of_the_command() -> None:
    got = summary("move two feet from the grill, three, make it three, and wait by the fence")
    assert [g[:2] for g in got] == [("at_distance", "grill"), ("near", "fence")]
    assert got[0][2] == pytest.approx(3 * 0.3048)


@pytest.mark.parametrize("retraction", [
    "hang on, not the easel, it is wet,",
    "no, scrap that, the easel is wet,",
    "actually the easel is wet, do not wait there,",
    "hold on, not the easel,",
])
def test_a_retraction_with_its_reason_is_dropped_before_the_new_choice(retraction: str) -> None:
    assert summary(f"wait by the easel, {retraction} wait by the kiln instead") == [("near", "kiln", None)]


def test_make_it_and_hang_on_are_no_markers_where_they_say_something_else() -> None:
    assert summary("hang on the left of the wardrobe") == [("left_of", "wardrobe", None)]
    assert summary("could you make it to the pantry") == [("in", "pantry", None)]


# ---------------------------------------------------------------- what to avoid -> away_from
@pytest.mark.parametrize("said", [
    "wait near the hob and don't block the larder",
    "wait near the hob, but the larder don't block",
    "wait near the hob and the larder not block",
    "wait near the hob, nowhere near the larder",
    "wait near the hob, not in the way of the larder",
])
def test_a_constraint_said_as_what_to_avoid_is_away_from(said: str) -> None:
    assert summary(said) == [("near", "hob", None), ("away_from", "larder", None)]


def test_a_purpose_with_a_subject_is_no_constraint() -> None:
    assert summary("wait near the hob so you don't block the larder") == [("near", "hob", None)]


@pytest.mark.parametrize("aside", ["the farthest you can", "as far as possible", "as far as you can"])
def test_away_from_with_a_superlative_aside_is_farthest_from(aside: str) -> None:
    assert summary(f"move away from the radiator, {aside}") == [("farthest_from", "radiator", None)]


# ---------------------------------------------------------------- the room of a context aside
@pytest.mark.parametrize("aside", ["I'm in the study,", "okay so I'm in the study", "the twins are napping in the study;",
                                   "Grandpa's reading in the study, so", "My phone is in the study somewhere."])
def test_the_room_of_an_aside_before_the_request_is_the_first_clause(aside: str) -> None:
    assert summary(f"{aside} come to the bookcase and stop near the globe") == \
        [("in", "study", None), ("near", "bookcase", None), ("near", "globe", None)]


def test_the_aside_room_is_not_added_when_the_request_names_a_room_or_the_speaker() -> None:
    assert summary("the twins are napping in the study, so go to the pantry") == [("in", "pantry", None)]
    assert summary("I'm in the study, come to me") == [("in", "study", None)]


def test_an_aside_without_a_room_adds_nothing() -> None:
    assert summary("the twins are napping, so wait by the globe") == [("near", "globe", None)]


# ---------------------------------------------------------------- questions without a question word
@pytest.mark.parametrize("said,pred", [("obj on the bench?", "on"), ("query: obj closest to bench", "closest_to"),
                                       ("thing under the bench", "below"), ("bench on top is what thing?", "on"),
                                       ("bench left is what object?", "left_of")])
def test_a_target_noun_or_a_question_said_last_asks_which_object(said: str, pred: str) -> None:
    q = ORCH.parse(said)
    assert q.type == "object_to_object" and [(c.predicate, c.anchor.head) for c in q.clauses] == [(pred, "bench")]


def test_a_target_noun_after_a_verb_is_still_a_goal() -> None:
    assert ORCH.parse("go to the object on the bench").type == "object_to_world"


# ---------------------------------------------------------------- one goal, several clauses
def test_a_restated_constraint_is_one_clause_with_what_either_said() -> None:
    q = ORCH.parse("stand on its left, I mean the dresser's own left, 1 m away, by the mirror")
    assert [(c.predicate, c.anchor.head) for c in q.clauses][-1] == ("near", "mirror")
    lefts = [c for c in q.clauses if c.predicate == "left_of"]
    assert len(lefts) == 1 and lefts[0].frame == "intrinsic"


def test_a_room_at_the_side_picks_the_object_by_being_in_it() -> None:
    q = ORCH.parse("wait near the lockers at the side of the gym")
    rel = q.clauses[0].anchor.relations
    assert [(r.predicate, r.anchor.head, r.anchor.part) for r in rel] == [("in", "gym", None)]


@pytest.mark.parametrize("said", ["to the bookcase go, and left of the globe wait",
                                  "to the bookcase go and left of the globe wait"])
def test_a_verb_said_last_after_and_starts_its_own_clause(said: str) -> None:
    assert summary(said) == [("near", "bookcase", None), ("left_of", "globe", None)]


def test_a_thing_carried_to_a_place_is_no_route() -> None:
    got = summary("take the parcel to the second locker from the door, the tall one by the bench, and wait there")
    assert got == [("near", "locker", None)]
    q = ORCH.parse("take the parcel to the second locker from the door, the tall one by the bench, and wait there")
    assert q.clauses[0].anchor.ordinal == 2
    assert summary("take the lift to the second floor, and wait by the kiosk") == [("near", "kiosk", None)]


def test_a_part_named_by_what_it_faces() -> None:
    a = ORCH.parse("stop on the wall side of the cot").clauses[0].anchor
    assert (a.head, a.part) == ("cot", "side") and "wall" in a.attributes


def test_a_distance_before_back_side_of_is_behind() -> None:
    assert summary("go one metre back side of the piano") == [("behind", "piano", 1.0)]
    a = ORCH.parse("go near back side of the piano").clauses[0].anchor
    assert (a.head, a.part) == ("piano", "back")


# ---------------------------------------------------------------- second batch
@pytest.mark.parametrize("said", ["the one kitty-corner from the hatch", "the one catty corner to the hatch"])
def test_kitty_corner_is_near(said: str) -> None:
    q = ORCH.parse(f"wait by the urn, {said}")
    assert [(r.predicate, r.anchor.head) for r in q.clauses[0].anchor.relations] == [("near", "hatch")]


@pytest.mark.parametrize("lead", ["could you", "can you please", ""])
def test_start_at_an_origin_after_a_polite_lead(lead: str) -> None:
    q = ORCH.parse(f"{lead} start at the kiosk and go three metres towards the lifts".strip())
    c = q.clauses
    assert len(c) == 1 and (c[0].predicate, c[0].anchor.head, c[0].anchor2.head, c[0].distance_m) == \
        ("towards", "kiosk", "lift", 3.0)


@pytest.mark.parametrize("adverb", ["once", "quickly", "directly", "again"])
def test_an_adverb_between_the_verb_and_to(adverb: str) -> None:
    assert summary(f"drive {adverb} to the hamper") == [("near", "hamper", None)]


@pytest.mark.parametrize("said", ["hamper next to wait", "hamper close to stand, please"])
def test_a_two_word_postposition_before_a_final_verb(said: str) -> None:
    assert summary(said) == [("near", "hamper", None)]


def test_the_way_into_a_place_picks_the_door() -> None:
    q = ORCH.parse("stop near of the gate to the orchard")
    a = q.clauses[0].anchor
    assert a.head == "gate" and [(r.predicate, r.anchor.head) for r in a.relations] == [("near", "orchard")]


def test_which_is_there_before_a_relation() -> None:
    a = ORCH.parse("go to the hamper which is there in the corner").clauses[0].anchor
    assert [(r.predicate, r.anchor.head) for r in a.relations] == [("in", "corner")]


def test_an_ordinal_in_a_row_counts_along_it() -> None:
    a = ORCH.parse("go to the last crate in the row by the gate").clauses[0].anchor
    assert a.ordinal == -1 and [(r.predicate, r.anchor.head) for r in a.relations] == [("near", "gate")]


@pytest.mark.parametrize("said,n", [("the second crate from the end", -2), ("the crate third from the end", -3),
                                    ("the second crate from the top", 2)])
def test_counting_from_the_end_is_a_negative_ordinal(said: str, n: int) -> None:
    assert ORCH.parse(f"go to {said}").clauses[0].anchor.ordinal == n


@pytest.mark.parametrize("verb", ["make distance", "make a distance of", "hold distance"])
def test_non_native_make_distance_is_at_distance(verb: str) -> None:
    got = summary(f"{verb} two feet from the grill")
    assert got[0][:2] == ("at_distance", "grill") and got[0][2] == pytest.approx(0.6096)


def test_the_other_one_after_a_correction_is_the_noun_said_before() -> None:
    assert summary("wait by the green stool, no, the other one") == [("near", "stool", None)]
    a = ORCH.parse("wait by the green stool no wait the tall one by the door").clauses[0].anchor
    assert a.head == "stool" and [(r.predicate, r.anchor.head) for r in a.relations] == [("near", "door")]


# ---------------------------------------------------------------- third batch
@pytest.mark.parametrize("owner", ["Priya's", "Mr Okafor's", "Sister Maeve's"])
def test_a_named_owner_says_whose_not_where(owner: str) -> None:
    a = ORCH.parse(f"park next to {owner} stool").clauses[0].anchor
    assert a.head == "stool" and a.relations == []


def test_an_object_owner_still_places_the_thing() -> None:
    a = ORCH.parse("wait by the printer's tray").clauses[0].anchor
    assert a.head == "tray" and [(r.predicate, r.anchor.head) for r in a.relations] == [("near", "printer")]


def test_an_apposition_repeating_the_noun_adds_to_the_same_object() -> None:
    q = ORCH.parse("go over to the lamp, the tall lamp in the den, and wait on its left")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("left_of", "lamp", "intrinsic")]
    assert [(r.predicate, r.anchor.head) for r in q.clauses[0].anchor.relations] == [("in", "den")]
    assert "tall" in q.clauses[0].anchor.attributes


def test_a_restatement_without_the_relations_is_still_the_same_clause() -> None:
    q = ORCH.parse("go over to the lamp in the den and wait on its left, I mean the lamp's own left")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("left_of", "lamp")]


@pytest.mark.parametrize("rel,pred", [("away from the heater", "away_from"), ("near the heater", "near")])
def test_on_the_side_named_by_the_next_clause(rel: str, pred: str) -> None:
    assert summary(f"take the can to the crates, and stand there on the side {rel}") == \
        [("near", "crate", None), (pred, "heater", None)]


# ---------------------------------------------------------------- fourth batch (non-native orders)
def test_a_polite_word_before_and_does_not_start_a_sentence() -> None:
    assert summary("the hamper, next to it you wait, please, and the door not block") == \
        [("near", "hamper", None), ("away_from", "door", None)]


@pytest.mark.parametrize("said", ["go to the crates and stand near", "go please to the crates and wait close",
                                  "go to the crates and stay nearby, please"])
def test_a_bare_nearness_after_a_verb_is_the_object_named_before(said: str) -> None:
    assert summary(said) == [("near", "crate", None)]


def test_a_bare_nearness_with_nothing_before_is_refused() -> None:
    with pytest.raises(Exception):
        ORCH.parse("stand near")


@pytest.mark.parametrize("said,pred,rel", [("over the bath is a mirror, under it you stand please", "below", "above"),
                                           ("next to the door is a coat rack, stand left of it", "left_of", "near")])
def test_an_existential_place_locates_the_thing_it_names(said: str, pred: str, rel: str) -> None:
    c = ORCH.parse(said).clauses
    assert len(c) == 1 and c[0].predicate == pred
    assert [r.predicate for r in c[0].anchor.relations] == [rel]


def test_an_existential_room_stays_a_clause() -> None:
    assert [c.predicate for c in ORCH.parse("in the lobby is a sofa, wait behind it").clauses] == ["in", "behind"]


def test_a_room_side_is_in_the_room() -> None:
    assert summary("please come to pantry side") == [("in", "pantry", None)]
    a = ORCH.parse("go to the door side").clauses[0].anchor
    assert (a.head, a.part) == ("door", "side")


@pytest.mark.parametrize("neg", ["and don't go near the larder", "but do not stand next to the larder",
                                 "and avoid the larder", ", not blocking the larder", "without blocking the larder"])
def test_an_avoided_object_said_with_a_verb_is_away_from(neg: str) -> None:
    assert summary(f"wait near the hob {neg}") == [("near", "hob", None), ("away_from", "larder", None)]


def test_a_negated_place_stays_ignored_and_alone_refused() -> None:
    q = ORCH.parse("wait near the hob, but not behind the larder")    # ("not too close to": away_from, session 16)
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "hob")]
    with pytest.raises(Exception):
        ORCH.parse("avoid the larder")


@pytest.mark.parametrize("said,metres", [
    ("keep a few feet away from the vat, say four feet, and stand in front of the rack", 4 * 0.3048),
    ("stand about two metres, say three metres, from the vat", 3.0),
    ("stand 2 m from the vat, say 3 m", 3.0),
])
def test_say_before_a_distance_gives_the_amount_meant(said: str, metres: float) -> None:
    c = ORCH.parse(said).clauses
    assert (c[0].predicate, c[0].anchor.head) == ("at_distance", "vat") and c[0].distance_m == pytest.approx(metres)


def test_say_before_a_distance_with_none_before_is_just_the_distance() -> None:
    q = ORCH.parse("stand between the sofa and the tv, closer to the tv, say a metre from it")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses][-1] == ("at_distance", "tv", 1.0)


def test_an_s_before_an_ing_word_that_is_no_noun_compound() -> None:
    assert tokenize("the tap's dripping again")[2] == "is"
    assert tokenize("the patient's waiting room")[2] == "'s"


def test_an_owner_in_the_subject_of_an_aside() -> None:
    assert summary("my sister's friend is waiting in the lobby, so go to the sofa") == \
        [("in", "lobby", None), ("near", "sofa", None)]


def test_an_apposition_naming_the_part_again_picks_it_by_a_relation() -> None:
    a = ORCH.parse("stay at the end of the bench, the end nearest the door").clauses[0].anchor
    assert (a.head, a.part) == ("bench", "end") and [r.predicate for r in a.relations] == ["closest_to"]
    c = ORCH.parse("stay 1 m from the foot of the cot and a couple of feet left of the lamp").clauses
    assert [x.predicate for x in c] == ["at_distance", "left_of"]


@pytest.mark.parametrize("cue", ["as if sitting on it", "as if lying in it", "as though you were lying in it",
                                 "as if you sat on it"])
def test_as_if_in_a_posture_on_it_is_the_anchor_s_own_frame(cue: str) -> None:
    c = ORCH.parse(f"park to the right of the divan {cue}").clauses
    assert [(x.predicate, x.anchor.head, x.frame) for x in c] == [("right_of", "divan", "intrinsic")]


@pytest.mark.parametrize("cue", ["the way I'm looking at it", "the way you see it", "the way I face it"])
def test_the_way_i_see_it_is_the_viewer_s_frame(cue: str) -> None:
    assert ORCH.parse(f"wait left of the lectern, {cue}").clauses[0].frame == "relative"


def test_and_a_bit_after_a_distance_is_a_hedge() -> None:
    c = ORCH.parse("stop a metre and a bit from the lectern").clauses[0]
    assert (c.predicate, c.anchor.head, c.distance_m, c.hedged) == ("at_distance", "lectern", 1.0, True)


@pytest.mark.parametrize("said", ["go until the end of the corridor and wait", "walk on till the end of the corridor"])
def test_until_the_end_of_a_place_after_a_motion_verb_is_how_far(said: str) -> None:
    a = ORCH.parse(said).clauses[0].anchor
    assert (a.head, a.part) == ("corridor", "end")


def test_until_the_end_of_an_event_after_a_place_is_when() -> None:
    assert summary("wait by the kiosk until the end of the match") == [("near", "kiosk", None)]


@pytest.mark.parametrize("said", ["stand there, left of the easel", "you can wait there, left of easel, one meter?"])
def test_there_before_a_place_is_that_place(said: str) -> None:
    c = ORCH.parse(said).clauses
    assert [(x.predicate, x.anchor.head) for x in c] == [("left_of", "easel")]


def test_there_alone_still_needs_an_antecedent() -> None:
    with pytest.raises(Exception):
        ORCH.parse("go there")


def test_an_existential_nothing_refers_back_to_is_still_the_goal() -> None:
    c = ORCH.parse("go to the cupboard is open door").clauses
    assert len(c) == 1 and c[0].predicate == "near"


@pytest.mark.parametrize("lead", ["the baby's asleep in the nursery", "the dog's upstairs in the nursery"])
def test_an_s_before_a_state_word_is_is(lead: str) -> None:
    assert summary(f"{lead}, so wait by the cot") == [("in", "nursery", None), ("near", "cot", None)]


@pytest.mark.parametrize("said", ["stop at the distance of two meters from the kiln",
                                  "stop you at a distance of 2 m from the kiln", "stand you two meters from the kiln"])
def test_at_a_distance_of_and_a_subject_after_the_verb(said: str) -> None:
    assert summary(said) == [("at_distance", "kiln", 2.0)]


def test_at_a_distance_of_after_a_direction_keeps_the_direction() -> None:
    c = ORCH.parse("left of the kiln at a distance of 4 feet").clauses[0]
    assert (c.predicate, c.anchor.head) == ("left_of", "kiln") and c.distance_m == pytest.approx(4 * 0.3048)


@pytest.mark.parametrize("said", ["take me where are the easels", "bring me where is the easel"])
def test_where_is_after_take_me(said: str) -> None:
    assert summary(said) == [("near", "easel", None)]


@pytest.mark.parametrize("said,want", [("go two metres from the kiln or actually three", ("at_distance", "kiln", 3.0)),
                                       ("go to the stool or actually the bench", ("near", "bench", None)),
                                       ("stand by the stool, well actually by the bench", ("near", "bench", None))])
def test_or_actually_corrects_instead_of_offering_alternatives(said: str, want: tuple) -> None:
    assert summary(said) == [want]
