"""Mechanisms added while tuning on the tune halves of the phrasing corpora (issue 12, "other people's
words"). Each test varies the words around one mechanism; none is a sentence of a corpus."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator
from mapg_robot.grounding.orchestrator.directions import article_dropped_directions

ORCH = Orchestrator()


def summary(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head if c.anchor else None, c.anchor.part if c.anchor else None, c.distance_m)
            for c in q.clauses]


# ---------------------------------------------------------------- the end of a room is a place by it, not in it
@pytest.mark.parametrize("text,room", [
    ("head to the far end of the gallery", "gallery"),
    ("wait at the end of the passage", "passage"),
    ("Far corner of the bedroom.", "bedroom"),
    ("park at the corner of the office", "office"),
])
def test_the_end_or_corner_of_a_room_is_near_it(text: str, room: str) -> None:
    (pred, head, part, _), = summary(text)
    assert (pred, head) == ("near", room) and part in ("end", "corner")


@pytest.mark.parametrize("text,part", [("go to the back of the lounge", "back"),
                                       ("wait in the middle of the bedroom", "middle")])
def test_the_back_or_middle_of_a_room_is_still_in_it(text: str, part: str) -> None:
    assert summary(text) == [("in", text.split()[-1], part, None)]


def test_the_end_of_an_object_is_near_it() -> None:
    assert summary("go to the end of the workbench") == [("near", "workbench", "end", None)]


# ---------------------------------------------------------------- direction nouns said without "the"
@pytest.mark.parametrize("toks,want", [
    ("go 2 m to south from the bin", "go 2 m to the south from the bin"),
    ("wait at west of the shed", "wait at the west of the shed"),
    ("stop at side left of the sink", "stop at the left side of the sink"),
    ("stand on left side from the desk", "stand on the left side from the desk"),
    ("go 2 m left of the bin", "go 2 m left of the bin"),          # nothing dropped: unchanged
    ("the shed in north of the garden", "the shed in north of the garden"),   # a part of the garden: left
])
def test_article_dropped_directions_get_their_article(toks: str, want: str) -> None:
    assert " ".join(article_dropped_directions(toks.split())) == want


@pytest.mark.parametrize("text,want", [
    ("Go two meter to south from the bin.", [("south_of", "bin", None, 2.0)]),
    ("At west of the shed, four meter.", [("west_of", "shed", None, 4.0)]),
    ("Wait at side left of the sink.", [("left_of", "sink", None, None)]),
    ("go to the desk and stand on left side from it", [("left_of", "desk", None, None)]),
])
def test_article_dropped_directions_parse(text: str, want: list[tuple]) -> None:
    assert summary(text) == want


# ---------------------------------------------------------------- times are not places (WordNet noun.time)
@pytest.mark.parametrize("text,when", [
    ("wait by the front door on saturday", "on saturday"),
    ("stand next to the piano this evening", "this evening"),
    ("park by the shed over the weekend", "over the weekend"),
])
def test_a_time_is_not_an_anchor(text: str, when: str) -> None:
    q = ORCH.parse(text)
    assert [(c.predicate, c.anchor.head) for c in q.clauses][0][0] == "near"
    assert all(r.anchor.head not in when for c in q.clauses for r in c.anchor.relations)
    assert len(q.clauses) == 1 and when.split()[-1] not in q.clauses[0].anchor.head


def test_a_thing_named_like_a_season_is_still_an_object() -> None:
    from mapg_robot.grounding.orchestrator.wn_nouns import is_time
    assert is_time("tuesday") and is_time("afternoon")
    assert not is_time("spring") and not is_time("clock") and not is_time("kitchen")


# ---------------------------------------------------------------- a question after "so" / "and"
@pytest.mark.parametrize("lead", ["so", "and", "so then"])
def test_a_question_after_a_discourse_word_is_a_question(lead: str) -> None:
    q = ORCH.parse(f"{lead} could you tell me what is under the bench")
    assert q.type == "object_to_object" and [(c.predicate, c.anchor.head) for c in q.clauses] == [("below", "bench")]


# ---------------------------------------------------------------- compounds said apart, reordered, misspelt
@pytest.mark.parametrize("text,head", [
    ("wait by the t v", "tv"),                          # letters spelled out
    ("go to the p c desk", "pc desk"),
    ("go to the door mat", "doormat"),                  # a closed compound written open
    ("stand next to the wheel chair", "wheelchair"),
    ("go to the work bench", "work bench"),             # WordNet has both: left as said
    ("go to the dark room", "room"),                    # an adjective first: a dark room, not a darkroom
    ("where is the basket for laundry", "laundry basket"),     # "N for M": the compound M N (non-native)
    ("go to the glasses for wine", "wine glasses"),
    ("go to the recpetion desk", "reception desk"),     # two letters swapped
])
def test_compound_nouns_are_put_back_together(text: str, head: str) -> None:
    q = ORCH.parse(text)
    assert q.clauses[0].anchor.head == head


def test_a_part_after_its_object_is_not_joined_and_for_before_a_person_is_left() -> None:
    from mapg_robot.grounding.orchestrator.compounds import compounds
    assert compounds("stand by its door handle".split()) == "stand by its door handle".split()
    assert compounds("wait for me by the door".split()) == "wait for me by the door".split()
    assert compounds("i am in the hall".split()) == "i am in the hall".split()


# ---------------------------------------------------------------- questions inside a visit
@pytest.mark.parametrize("text,pred,head", [
    ("could you go and tell me what is under the piano", "below", "piano"),
    ("can you take a look and tell me which thing is next to the heater", "near", "heater"),
    ("would you check what is behind the curtain", "behind", "curtain"),
    ("please see which object is on the stool", "on", "stool"),
])
def test_a_question_after_a_visit_is_a_question(text: str, pred: str, head: str) -> None:
    q = ORCH.parse(text)
    assert q.type == "object_to_object" and [(c.predicate, c.anchor.head) for c in q.clauses] == [(pred, head)]


def test_keep_and_a_gerund_after_a_subject_is_an_aside() -> None:
    q = ORCH.parse("we keep tripping over the hose, so could you wait by the shed")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "shed")]


# ---------------------------------------------------------------- "it" names what an aside was about
@pytest.mark.parametrize("text,head", [
    ("The porter said the wheelchair by the lift needs cleaning, so wait next to it", "wheelchair"),
    ("The day staff left the trolley blocking the exit, so please stand a metre from it", "trolley"),
    ("My daughter dropped her scarf under the bench, so could you wait by it", "scarf"),
    ("The cleaner put the bucket in the hallway, so wait 2 m from it", "bucket"),
])
def test_a_pronoun_after_an_aside_names_its_object_not_its_subject_or_room(text: str, head: str) -> None:
    q = ORCH.parse(text)
    assert [c.anchor.head for c in q.clauses] == [head]
    assert all(" " not in r.anchor.head or r.anchor.head.split()[-1] != "cleaning"
               for c in q.clauses for r in c.anchor.relations)


def test_a_noun_phrase_said_without_a_comma_is_no_aside() -> None:
    c = ORCH.parse("the scanner like the one by the door go there").clauses
    assert [(x.anchor.head, [r.anchor.head for r in x.anchor.relations]) for x in c] == [("scanner", ["door"])]


# ---------------------------------------------------------------- an aside that says where something is
@pytest.mark.parametrize("text,head,rel", [
    ("The recycling bins are behind the shed, so go to them", "recycling bin", None),
    ("The coffee cart is north of the ticket office, so please go there", "coffee cart", "north_of"),
])
def test_an_aside_that_places_its_subject_gives_the_pronoun_that_subject(text: str, head: str, rel) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.predicate, c.anchor.head) == ("near", head)
    assert rel is None or [r.predicate for r in c.anchor.relations] == [rel]


def test_a_compound_noun_ending_in_a_verb_is_not_a_new_command() -> None:
    q = ORCH.parse("The minibus is at the far side of the car park, so wait by the gate")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "gate")]


@pytest.mark.parametrize("text,head", [
    ("go to the recycling bins and stop a metre north of the last bin", "recycling bin"),
    ("go to the garden benches and wait by the middle bench", "garden bench"),
])
def test_a_selector_before_the_last_word_of_a_compound_named_before_is_that_kind(text: str, head: str) -> None:
    assert [c.anchor.head for c in ORCH.parse(text).clauses][-1] == head


# ---------------------------------------------------------------- "and <verb> <object>" is a new action, not an anchor
@pytest.mark.parametrize("tail", ["and thank them", "and greet the visitors", "and remind him to sign in"])
def test_a_verb_with_its_object_after_and_is_not_another_anchor(tail: str) -> None:
    q = ORCH.parse(f"wait next to the umbrella stand {tail}")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "umbrella stand")]


def test_two_anchors_after_one_predicate_are_still_two() -> None:
    assert [c.anchor.head for c in ORCH.parse("wait by piano and heater").clauses] == ["piano", "heater"]


# ---------------------------------------------------------------- "take it back to X": back is a particle
@pytest.mark.parametrize("text,want", [
    ("take it back to the pantry", [("in", "pantry")]),
    ("bring the tray back to the counter", [("near", "counter")]),
    ("put the mug back on the shelf", [("on", "shelf")]),
])
def test_back_after_a_carried_thing_is_a_return_not_a_direction(text: str, want: list) -> None:
    assert [(c.predicate, c.anchor.head) for c in ORCH.parse(text).clauses] == want


def test_back_alone_is_still_a_direction() -> None:
    c, = ORCH.parse("move back 2 m").clauses
    assert (c.predicate, c.distance_m) == ("behind", 2.0)


# ---------------------------------------------------------------- "actually no, just <verb> ...": the new command
@pytest.mark.parametrize("marker", ["actually no, just", "no wait, just", "sorry, instead"])
def test_an_adverb_after_a_correction_marker_leaves_the_new_verb(marker: str) -> None:
    q = ORCH.parse(f"take the laundry to the utility room, {marker} leave it by the washing machine")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "washing machine")]


# ---------------------------------------------------------------- verbless commands and non-native orders
@pytest.mark.parametrize("text,head", [("Parking lot.", "parking lot"), ("Waiting room, please.", "waiting room")])
def test_a_gerund_compound_alone_is_a_place_not_a_verb(text: str, head: str) -> None:
    c, = ORCH.parse(text).clauses
    assert c.anchor.head == head


@pytest.mark.parametrize("text,part", [("Back of the wardrobe.", "back"), ("the front of the oven", "front")])
def test_a_verbless_part_of_an_object_is_near_that_part(text: str, part: str) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.predicate, c.anchor.part) == ("near", part)


def test_a_verbless_back_with_a_distance_is_still_behind() -> None:
    c, = ORCH.parse("back of the wardrobe, 2 m").clauses
    assert (c.predicate, c.anchor.head, c.distance_m) == ("behind", "wardrobe", 2.0)


@pytest.mark.parametrize("text", ["Until the end of the platform go.", "till the end of the platform walk"])
def test_until_a_place_then_the_verb(text: str) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.predicate, c.anchor.head, c.anchor.part) == ("near", "platform", "end")


def test_how_the_object_is_looking_is_its_own_frame() -> None:
    c, = ORCH.parse("Stand right of armchair, how the armchair is facing.").clauses
    assert (c.predicate, c.anchor.head, c.frame) == ("right_of", "armchair", "intrinsic")


def test_an_adjective_said_after_its_noun_is_an_attribute() -> None:
    c, = ORCH.parse("The lamp tall near the sofa, go there.").clauses
    assert (c.anchor.head, c.anchor.attributes, [r.anchor.head for r in c.anchor.relations]) == \
        ("lamp", ["tall"], ["sofa"])


@pytest.mark.parametrize("word,english", [("pointing", True), ("stopped", True), ("placing", True),
                                          ("paintign", False), ("rigth", False)])
def test_verb_forms_of_english_words_are_english(word: str, english: bool) -> None:
    from mapg_robot.grounding.orchestrator.normalize import _is_english
    assert _is_english(word) is english


# ---------------------------------------------------------------- spoken labels; an aisle is a place like a corridor
@pytest.mark.parametrize("toks,want", [
    ("go to room three oh five", "go to room 305"),
    ("wait at gate one four", "wait at gate 14"),
    ("wait by bed four", "wait by bed four"),                        # one word: left to the number parser
    ("go two three metres left of the bed", "go two three metres left of the bed"),   # no noun before
    ("wait by the bed two metres from the door", "wait by the bed two metres from the door"),  # a unit after
])
def test_digits_said_one_by_one_after_a_noun_are_one_label(toks: str, want: str) -> None:
    from mapg_robot.grounding.orchestrator.labels import spoken_labels
    assert " ".join(spoken_labels(toks.split())) == want


def test_a_room_said_with_a_spoken_number_is_that_room() -> None:
    c, = ORCH.parse("take me to room one oh two").clauses
    assert (c.predicate, c.anchor.head, c.anchor.attributes) == ("in", "room", ["102"])


def test_an_aisle_is_a_place_to_be_in() -> None:
    assert [(c.predicate, c.anchor.head) for c in ORCH.parse("go to aisle 7").clauses] == [("in", "aisle")]


# ---------------------------------------------------------------- the speaker's posture; "N m from A, towards B"
@pytest.mark.parametrize("cue", ["as I sit at the desk", "as I stand at it", "when I am sitting at the table"])
def test_the_speaker_sitting_or_standing_at_something_is_their_own_view(cue: str) -> None:
    c, = ORCH.parse(f"wait to the right of the lamp, {cue}").clauses
    assert (c.predicate, c.anchor.head, c.frame) == ("right_of", "lamp", "relative")


def test_a_time_while_the_speaker_sits_in_a_room_is_no_view() -> None:
    c, = ORCH.parse("wait left of the fridge while I sit in the kitchen").clauses
    assert c.frame == "auto"


def test_a_distance_from_one_object_then_towards_another_is_one_clause() -> None:
    c, = ORCH.parse("wait 80 cm from the cot, towards the window").clauses
    assert (c.predicate, c.anchor.head, c.anchor2.head, c.distance_m) == ("towards", "cot", "window", 0.8)


def test_a_possessed_noun_said_last_is_no_verb_said_last() -> None:
    c, = ORCH.parse("stand 1 m from the sink, towards the guards' station").clauses
    assert (c.predicate, c.anchor.head, c.anchor2.head.split()[-1]) == ("towards", "sink", "station")


# ---------------------------------------------------------------- "it" inside a relation names an aside's object
def test_a_relation_to_it_with_nothing_named_before_is_refused_alone() -> None:
    from mapg_robot.grounding.orchestrator import ParseError
    with pytest.raises(ParseError):
        ORCH.parse("stand on the rug next to it")


def test_a_relation_to_it_takes_the_object_of_an_aside() -> None:
    c, = ORCH.parse("The cat keeps scratching the new armchair, so wait on the rug next to it").clauses
    assert (c.predicate, c.anchor.head, [(r.predicate, r.anchor.head) for r in c.anchor.relations]) == \
        ("on", "rug", [("near", "armchair")])


# ---------------------------------------------------------------- adjectives, "well away", labels before a clause
@pytest.mark.parametrize("text,head", [
    ("go to the dirty sink", "sink"), ("wait by the broken chair", "chair"),   # adjective only: an attribute
    ("go to the sliding door", "sliding door"),                              # a compound WordNet knows
    ("wait outside the changing room", "changing room"),                     # a gerund names the kind
    ("go to the electric heater", "electric heater"),                        # also a noun: left in the head
])
def test_an_adjective_with_no_noun_sense_is_an_attribute(text: str, head: str) -> None:
    assert ORCH.parse(text).clauses[0].anchor.head == head


def test_a_bare_plural_of_people_is_whom_a_thing_is_for_not_a_viewpoint() -> None:
    c, = ORCH.parse("wait in front of the bench for visitors").clauses
    assert (c.predicate, c.anchor.head, c.frame) == ("in_front_of", "bench", "auto")
    assert ORCH.parse("wait left of the car for the driver").clauses[0].frame == "intrinsic"


def test_well_before_away_is_an_intensifier() -> None:
    c, = ORCH.parse("keep well away from the hot plate").clauses
    assert (c.predicate, c.anchor.head) == ("away_from", "hot plate")


def test_a_label_number_before_a_subordinate_clause_is_the_label() -> None:
    c, = ORCH.parse("keep away from gate four until the bus has gone").clauses
    assert (c.predicate, c.anchor.head, c.anchor.attributes) == ("away_from", "gate", ["4"])


# ---------------------------------------------------------------- apposition to "X of Y"; "come to me, then where"
def test_an_apposition_after_a_member_of_a_thing_describes_the_thing() -> None:
    c, = ORCH.parse("what is on the third shelf of the cabinet, the white one by the door?").clauses
    inner = c.anchor.relations[0].anchor
    assert (c.anchor.head, c.anchor.ordinal, inner.head, [r.anchor.head for r in inner.relations]) == \
        ("shelf", 3, "cabinet", ["door"])


def test_an_apposition_after_a_plain_anchor_still_describes_it() -> None:
    c, = ORCH.parse("go to the chair by the window, the red one").clauses
    assert (c.anchor.head, "red" in c.anchor.attributes) == ("chair", True)


@pytest.mark.parametrize("text,want", [
    ("come to me and wait by the printer", [("near", "printer")]),
    ("I am in the garage. Come to me, stand between the mower and the bench",
     [("in", "garage"), ("between", "mower")]),
    ("come to me", [("near", "viewer")]),
])
def test_to_me_before_a_named_place_is_on_the_way_there(text: str, want: list) -> None:
    assert [(c.predicate, c.anchor.head) for c in ORCH.parse(text).clauses] == want


def test_the_room_of_an_aside_comes_without_where_the_speaker_is_in_it() -> None:
    q = ORCH.parse("Dad is in the study by the window, so wait next to the door")
    assert [(c.predicate, c.anchor.head, len(c.anchor.relations)) for c in q.clauses] == \
        [("in", "study", 0), ("near", "door", 0)]


# ---------------------------------------------------------------- a part said after its noun, last; a room's side in an aside
def test_a_part_noun_said_last_is_no_verb_said_last() -> None:
    q = ORCH.parse("park between the trolley and the sink, close to the trolley end")
    assert [(c.predicate, c.anchor.head, c.anchor.part) for c in q.clauses][-1] == ("near", "trolley", "end")


def test_an_aside_about_a_side_of_a_room_puts_the_goal_in_that_room() -> None:
    q = ORCH.parse("The wind is on the north side of the greenhouse today, so wait by the water butt")
    assert [(c.predicate, c.anchor.head, c.anchor.part) for c in q.clauses] == \
        [("in", "greenhouse", None), ("near", "water butt", None)]


@pytest.mark.parametrize("text,room", [("could you pop up to the staff room", "staff room"),
                                       ("nip down to the cellar", "cellar"), ("hop into the lift", "lift")])
def test_short_trips_are_going(text: str, room: str) -> None:
    assert [c.anchor.head for c in ORCH.parse(text).clauses] == [room]
    assert ORCH.parse(text).ignored == []


# ---------------------------------------------------------------- "that X" is the X an aside described
def _rels(c) -> list[tuple]:
    return [(r.predicate, r.anchor.head) for r in c.anchor.relations]


def test_a_demonstrative_names_the_object_an_aside_described() -> None:
    c, = ORCH.parse("There is a kettle somewhere near the printer, the one by the window. "
                    "What is closest to that printer?").clauses
    assert (c.predicate, c.anchor.head, _rels(c)) == ("closest_to", "printer", [("near", "window")])


def test_a_demonstrative_with_no_aside_stays_as_said() -> None:
    c, = ORCH.parse("go to that printer").clauses
    assert (c.anchor.head, _rels(c)) == ("printer", [])


def test_a_later_mention_of_a_goal_keeps_what_was_said_of_it() -> None:
    c, = ORCH.parse("go to the cupboard under the stairs and stand in front of the cupboard").clauses
    assert (c.predicate, c.anchor.head, _rels(c)) == ("in_front_of", "cupboard", [("below", "stairs")])


def test_a_compass_word_before_a_noun_is_an_attribute() -> None:
    c, = ORCH.parse("wait by the west gate").clauses
    assert (c.anchor.head, c.anchor.attributes) == ("gate", ["west"])


@pytest.mark.parametrize("text", ["The printer is jammed, the one by the window, so wait by the door",
                                  "There is a kettle near the printer, the one by the window. Wait by the door."])
def test_an_apposition_inside_an_aside_stays_in_the_aside(text: str) -> None:
    assert [(c.predicate, c.anchor.head) for c in ORCH.parse(text).clauses] == [("near", "door")]


@pytest.mark.parametrize("adverb", ["just", "then", "simply"])
def test_an_adverb_before_the_next_verb_after_and_is_skipped(adverb: str) -> None:
    q = ORCH.parse(f"go to the pantry, and {adverb} wait in front of the shelf")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("in", "pantry"), ("in_front_of", "shelf")]


def test_the_room_of_an_aside_keeps_which_room_it_is() -> None:
    q = ORCH.parse("The cart is in the corridor outside the ward, so wait 1 m behind the cart")
    c = q.clauses[0]
    assert (c.predicate, c.anchor.head, [r.anchor.head for r in c.anchor.relations]) == ("in", "corridor", ["ward"])


# ---------------------------------------------------------------- hyphenated compounds with a particle stay one word
@pytest.mark.parametrize("text,head", [("wait across from the check-in desk", "check-in desk"),
                                       ("stand by the walk-in freezer", "walk-in freezer")])
def test_a_hyphenated_compound_with_a_particle_is_one_word(text: str, head: str) -> None:
    c, = ORCH.parse(text).clauses
    assert (c.anchor.head, c.anchor.relations) == (head, [])


@pytest.mark.parametrize("text,want", [("go two-metres left of the bin", ["go", "two", "metres", "left", "of", "the", "bin"]),
                                       ("log-in", ["log", "in"]), ("a 2-3 m gap", ["a", "2", "to", "3", "m", "gap"])])
def test_other_hyphens_still_split(text: str, want: list) -> None:
    from mapg_robot.grounding.orchestrator.normalize import tokenize
    assert tokenize(text) == want


def test_a_room_inside_the_subject_of_an_aside_is_who_not_where() -> None:
    q = ORCH.parse("The lady in the lounge is waiting for her son, so wait by the front door")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("near", "front door")]
    q = ORCH.parse("The lady is waiting in the lounge, so wait by the front door")
    assert [(c.predicate, c.anchor.head) for c in q.clauses] == [("in", "lounge"), ("near", "front door")]


@pytest.mark.parametrize("text,owner", [("wait by the locker next to Priya's", "priya's"),
                                        ("stand at the bed opposite the patient's", "patient's")])
def test_a_persons_possessive_with_nothing_after_is_their_one_of_that_kind(text: str, owner: str) -> None:
    c, = ORCH.parse(text).clauses
    (rel,) = c.anchor.relations
    assert (rel.anchor.head, rel.anchor.attributes) == (c.anchor.head, [owner])
    assert ORCH.parse(text).ignored == []


def test_a_possessive_of_a_thing_is_no_ellipsis() -> None:
    c, = ORCH.parse("go to the bed by the window's").clauses
    assert [r.anchor.head for r in c.anchor.relations] == ["window"]


@pytest.mark.parametrize("text,head", [("go to the left of the sofa in its own frame", "sofa"),
                                       ("could you please navigate behind the living room in its own frame",
                                        "living room")])
def test_in_its_own_frame_after_an_anchor_is_its_intrinsic_frame(text: str, head: str) -> None:
    """'its' after the anchor is the anchor's own (the speech grammar says it); only a bare 'it' with nothing
    named before is refused."""
    c, = ORCH.parse(text).clauses
    assert (c.anchor.head, c.frame, c.anchor.relations) == (head, "intrinsic", [])  # a frame cue, not in(it)
    with pytest.raises(Exception, match="'it' does not refer to anything named earlier"):
        ORCH.parse("wait on the mat in front of it")
