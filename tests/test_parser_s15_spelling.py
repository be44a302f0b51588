"""Session 15's spelling mechanisms (issue 12), found by perturbing the tune halves' correctly parsed commands
(a letter left out, doubled or swapped in an anchor word) and tested on words of our own: typos in nouns the
lexicon does not know (WordNet's noun and adjective lemmas), verb forms, names left alone."""

from __future__ import annotations

import pytest

from mapg_robot.grounding.orchestrator import Orchestrator
from mapg_robot.grounding.orchestrator.normalize import tokenize
from mapg_robot.grounding.orchestrator.spelling import correct_unknown_noun, verb_form

ORCH = Orchestrator()


def heads(text: str) -> list[tuple]:
    q = ORCH.parse(text)
    return [(c.predicate, c.anchor.head) for c in q.clauses]


# ---------------------------------------------------------------- typos in nouns (WordNet's noun lemmas)
@pytest.mark.parametrize("text,want", [
    ("park next to the hspital trolley", ("near", "hospital trolley")),          # a letter left out
    ("wait by the ceral boxes", ("near", "cereal box")),
    ("stand 1 m from the notice bord", ("at_distance", "notice board")),
    ("go to the plith with the vase", ("near", "plinth")),
    ("stand by the lifegard chair", ("near", "lifeguard chair")),
    ("wait near the coference room", ("near", "conference room")),
    ("go to the pipete rack", ("near", "pipette rack")),
    ("go to the tablle", ("near", "table")),                                     # a letter doubled
    ("stop at the revolvving door", ("near", "revolving door")),
    ("go to the laoding bay", ("near", "loading bay")),                         # two letters swapped
    ("stand behind the reciption desk", ("behind", "reception desk")),
    ("go to the tble", ("near", "table")),                                       # four letters
    ("go to the shlf", ("near", "shelf")),
])
def test_an_unknown_word_one_slip_from_a_noun_is_that_noun(text: str, want: tuple) -> None:
    assert heads(text) == [want]


@pytest.mark.parametrize("text,want", [
    ("wait by the bnch", ("near", "bench")),          # not "inch": a left-out letter beats a changed one
    ("hold 50 cm left of the stol", ("left_of", "stool")),                     # not "stop"
    ("stand 1 m from the cunter", ("at_distance", "counter")),                 # not "center"
    ("go to the foor lamp", ("near", "floor lamp")),                           # not "foot"
    ("go to the halway", ("in", "hallway")),           # as likely as "halfway": after "the", the noun
])
def test_a_noun_reached_by_a_likelier_slip_beats_a_closed_class_word(text: str, want: tuple) -> None:
    assert heads(text) == [want]


@pytest.mark.parametrize("w,want", [("nurrses", "nurses"), ("chirs", "chairs"), ("fridgee", "fridge")])
def test_plurals_are_corrected_as_their_singular_and_a_noun_and_its_plural_are_one(w: str, want: str) -> None:
    assert tokenize(f"go to the {w}")[-1] == want


@pytest.mark.parametrize("w", ["seaing", "swiming", "lviing", "meteing", "revolveing", "parkeed"])
def test_a_noun_with_ing_or_an_undoubled_stem_is_no_verb_form(w: str) -> None:
    assert not verb_form(w)


@pytest.mark.parametrize("w", ["pointing", "parked", "stopped", "placing", "opening", "visiting", "swimming",
                               "seeing", "freeing", "dyeing"])
def test_verb_forms_stay_words(w: str) -> None:
    assert verb_form(w)
    assert tokenize(f"the {w} robot")[1] == w


@pytest.mark.parametrize("text", ["go to the seaing area", "go to the swiming pool"])
def test_a_false_verb_form_is_corrected(text: str) -> None:
    assert heads(text)[0][1] in ("seating area", "swimming pool")


@pytest.mark.parametrize("w", ["seater", "widow", "gust", "self"])
def test_words_are_never_corrected(w: str) -> None:
    """A compound's part ("two-seater") is a word; a typo that is a real word stays as said."""
    assert tokenize(f"go to the {w}")[-1] == w


def test_ambiguous_or_far_words_are_left_as_said() -> None:
    assert correct_unknown_noun("xqzvb") is None
    assert correct_unknown_noun("obs") is None                     # under four letters


# ---------------------------------------------------------------- names are not typos
@pytest.mark.parametrize("text", ["wait by Hana's desk", "go to the desk of Hana", "go to the sofa, Hana"])
def test_a_capitalised_word_inside_a_sentence_is_a_name(text: str) -> None:
    toks = tokenize(text)
    assert "hana" in toks and "ghana" not in toks and "hang" not in toks


@pytest.mark.parametrize("text", ["Go to the Kitchn", "Go To Kitchn", "GO TO THE KITCHN"])
def test_a_capitalised_noun_after_a_determiner_or_in_title_case_is_still_corrected(text: str) -> None:
    assert heads(text) == [("in", "kitchen")]
