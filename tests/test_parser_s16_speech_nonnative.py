"""Session 16's parser mechanisms for non-native word order, speech transcripts and terse fragments (issue 12), each
tested on sentences of our own (none is a corpus line); the others: test_parser_s16_mechanisms.py."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator

ORCH = Orchestrator()


def heads(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head) for c in q.clauses]

# ---------------------------------------------------------------- non-native sides and counts
@pytest.mark.parametrize("side", ["in right side", "on right side", "at right side"])
def test_a_side_without_its_article_at_the_end_of_a_clause(side: str) -> None:
    assert heads(f"go near the cot, {side}.") == [("near", "cot"), ("right_of", "cot")]


@pytest.mark.parametrize("pair", ["the two stool", "two stool", "the 2 stool"])
def test_a_count_before_a_singular_noun_is_a_pair(pair: str) -> None:
    q = ORCH.parse(f"you stand between {pair} please")
    assert [(c.predicate, c.anchor.head, c.anchor2.head if c.anchor2 else None) for c in q.clauses] == [
        ("between", "stool", "stool")]



# ---------------------------------------------------------------- non-native: "and after you", "to back of", "his left"
@pytest.mark.parametrize("text", ["go to the pantry and after you stand near of the freezer",
                                  "go to the pantry, and after you wait by the freezer"])
def test_and_after_you_before_a_place_is_then(text: str) -> None:
    assert heads(text) == [("in", "pantry"), ("near", "freezer")]


def test_after_you_before_an_event_is_still_set_aside() -> None:
    assert heads("go to the freezer after you charge") == [("near", "freezer")]


def test_to_back_of_without_its_article_is_behind() -> None:
    q = ORCH.parse("go 50 cm to back of the easel")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("behind", "easel", 0.5)]


@pytest.mark.parametrize("pron", ["his", "her"])
def test_his_side_of_a_thing_is_its_side(pron: str) -> None:
    q = ORCH.parse(f"please go at the easel, at {pron} left side")
    assert [(c.predicate, c.anchor.head, c.frame) for c in q.clauses] == [("left_of", "easel", "intrinsic")]


# ---------------------------------------------------------------- words a recogniser misheard
@pytest.mark.parametrize("said, meant", [("wait near the lamb in the corner", "lamp"),
                                         ("go next to the white bored", "whiteboard"),
                                         ("go to the dying table", "dining table")])
def test_a_misheard_word_in_a_transcript_is_the_noun_one_slip_away(said: str, meant: str) -> None:
    assert heads(said)[0][1] == meant


@pytest.mark.parametrize("text", ["stay away from the fire", "go to the leak by the sink", "go to the pile by the door",
                                  "Wait near the lamb in the corner.", "wait near the lamb, in the corner"])
def test_things_one_is_sent_to_and_typed_text_are_never_changed(text: str) -> None:
    assert heads(text)[0][1] in ("fire", "leak", "pile", "lamb")


# ---------------------------------------------------------------- a recogniser's splits and full stops; closer; "away of"
@pytest.mark.parametrize("said, want", [("go a bout a meter from the kiln", [("at_distance", "kiln")]),
                                        ("move to words the kiln", [("towards", "kiln")]),
                                        ("stand be side the kiln", [("near", "kiln")])])
def test_two_words_heard_for_one_spatial_word_are_joined(said: str, want: list) -> None:
    assert heads(said) == want


def test_a_full_stop_between_a_distance_and_from_is_no_sentence_end() -> None:
    q = ORCH.parse("stop three meters. from the kiln")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("at_distance", "kiln", 3.0)]


@pytest.mark.parametrize("verb", ["come", "move", "get"])
def test_moving_closer_to_is_near(verb: str) -> None:
    assert heads(f"can you {verb} closer to the kiln please") == [("near", "kiln")]


def test_closer_to_one_of_a_pair_stays_closest_to() -> None:
    assert heads("stand between the easel and the kiln, closer to the kiln") == [("between", "easel"),
                                                                                  ("closest_to", "kiln")]


def test_non_native_away_of() -> None:
    assert heads("go away of the kiln, is hot") == [("away_from", "kiln")]


def test_where_the_speaker_sits_is_near_it() -> None:
    assert heads("i'm sitting on the ottoman come to me") == [("near", "ottoman")]


# ---------------------------------------------------------------- terse fragments
@pytest.mark.parametrize("text", ["Kiln. Go.", "Kiln 2. Now.", "Kiln, go!"])
def test_a_place_said_alone_then_a_bare_order(text: str) -> None:
    assert heads(text) == [("near", "kiln")]


def test_a_labelled_place_whose_name_is_also_a_verb() -> None:
    assert heads("Dock 7. Go now.") == [("near", "dock")]


def test_a_place_then_an_order_with_a_side_and_no_object() -> None:
    q = ORCH.parse("Freezer 2. Stop 30 cm in front.")
    assert [(c.predicate, c.anchor.head, c.distance_m) for c in q.clauses] == [("in_front_of", "freezer", 0.3)]


@pytest.mark.parametrize("text", ["Copy that, over.", "OK. Now.", "Thanks. Go."])
def test_radio_talk_and_thanks_are_no_places(text: str) -> None:
    with pytest.raises(Exception):
        ORCH.parse(text)


# ---------------------------------------------------------------- non-native: a question said last, "X of the front"
@pytest.mark.parametrize("text, pred", [("Kettle behind have what thing?", "behind"), ("Kettle on top what is there?", "on")])
def test_a_question_said_last(text: str, pred: str) -> None:
    q = ORCH.parse(text)
    assert (q.type, [(c.predicate, c.anchor.head) for c in q.clauses]) == ("object_to_object", [(pred, "kettle")])


@pytest.mark.parametrize("text, pred", [("Easel of the front, please wait.", "in_front_of"),
                                        ("Easel of the right side, please.", "right_of")])
def test_x_of_the_side_is_a_postposition(text: str, pred: str) -> None:
    assert heads(text) == [(pred, "easel")]
