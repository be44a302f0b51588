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


# ---------------------------------------------------------------- non-native sides and counts
@pytest.mark.parametrize("side", ["in right side", "on right side", "at right side"])
def test_a_side_without_its_article_at_the_end_of_a_clause(side: str) -> None:
    assert heads(f"go near the cot, {side}.") == [("near", "cot"), ("right_of", "cot")]


@pytest.mark.parametrize("pair", ["the two stool", "two stool", "the 2 stool"])
def test_a_count_before_a_singular_noun_is_a_pair(pair: str) -> None:
    q = ORCH.parse(f"you stand between {pair} please")
    assert [(c.predicate, c.anchor.head, c.anchor2.head if c.anchor2 else None) for c in q.clauses] == [
        ("between", "stool", "stool")]

