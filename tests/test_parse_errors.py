"""Text that does not parse: a ParseError (a MapgError) with one sentence and suggestions built
from what was recognised — never a guess presented as certain."""

from __future__ import annotations

import pytest

from mapg_robot.errors import MapgError
from mapg_robot.grounding.orchestrator import Orchestrator, ParseError
from mapg_robot.grounding.orchestrator.corpus import ERRORS

#: text -> (words in the reason, one expected suggestion or None)
EXPECTED: dict[str, tuple[str, str | None]] = {
    "go to its left": ("'its' does not refer to anything", "go to the left of <object>"),
    "asdf qwer": ("could not find a place or an object", "go 2 m to the right of the fridge"),
    "go 2 m to the right of": ("needs an object", "go 2 m to the right of <object>"),
    "go 2 right of the fridge": ("has no unit", "go 2 m to the right of the fridge"),
    "go to the fridge and the sofa": ("more than one destination", "go to the sofa"),
    "go between the sofa": ("needs two objects", "go between the sofa and <object>"),
    "go 2 m": ("not tied to a direction or an object", "go 2 m in front of <object>"),
    "put the cup": ("does not say where to put", "put the cup on <object>"),
    "not near the stove": ("negated", "go next to the stove"),
    "go to the fridge or the sofa": ("alternatives", "go to the fridge"),
    "what is the sofa": ("does not say where to look", "what is next to the sofa?"),
    "go 2 m right fridge": ("not tied", "go 2 m to the right of the fridge"),
}


def test_error_corpus_matches() -> None:
    assert set(EXPECTED) == set(ERRORS)


@pytest.mark.parametrize("text", list(EXPECTED))
def test_parse_error(text: str) -> None:
    with pytest.raises(ParseError) as ei:
        Orchestrator().parse(text)
    err = ei.value
    assert isinstance(err, MapgError)
    words, sugg = EXPECTED[text]
    assert words in err.reason
    msg = str(err)
    assert "\n" not in msg and msg.count(". ") == 0, msg        # one sentence
    assert msg.startswith(err.reason)
    if sugg is not None:
        assert sugg in err.suggestions, err.suggestions
        assert f"'{sugg}'" in msg                              # the CLI prints the suggestions
    assert len(err.suggestions) <= 3


def test_suggestions_parse() -> None:
    orch = Orchestrator()
    for text in EXPECTED:
        with pytest.raises(ParseError) as ei:
            orch.parse(text)
        for s in ei.value.suggestions:
            orch.parse(s.replace("<object>", "object"))      # every suggestion is a valid command


def test_gibberish_gets_examples_not_guesses() -> None:
    with pytest.raises(ParseError) as ei:
        Orchestrator().parse("blorp zzzt qwx")
    assert ei.value.examples and "try a command like" in str(ei.value)
    with pytest.raises(ParseError) as ei:
        Orchestrator().parse("go 2 right of the frdge")
    assert not ei.value.examples and "did you mean" in str(ei.value)
    assert "go 2 m to the right of the fridge" in ei.value.suggestions


@pytest.mark.parametrize("text", ["", "   ", "?", ",,,", "the"])
def test_empty_or_contentless(text: str) -> None:
    with pytest.raises(ParseError):
        Orchestrator().parse(text)


@pytest.mark.parametrize("text", ["go to it", "go 1 m in front of it", "go between them", "go there"])
def test_pronoun_without_antecedent(text: str) -> None:
    with pytest.raises(ParseError, match="does not refer to"):
        Orchestrator().parse(text)


def test_random_text_only_raises_parse_error() -> None:
    import random

    from mapg_robot.grounding.orchestrator import lexicon as lx

    words = sorted({w for ph in lx.PRED_PHRASES for w in ph} | set(lx.UNITS) | set(lx.NUMBER_WORDS)
                   | {"2", "1.5", "'s", ",", "?", "its", "it", "the", "what", "which", "where", "go", "place", "cup",
                      "me", "my", "from", "view", "and", "or", "sofa", "trash", "can", "between", "a", "couple"})
    rng = random.Random(7)
    orch = Orchestrator()
    for _ in range(1500):
        text = " ".join(rng.choice(words) for _ in range(rng.randint(1, 10)))
        try:
            q = orch.parse(text)
        except ParseError as err:
            assert str(err)
            continue
        for c in q.clauses:
            assert c.anchor.head and (c.distance_m is None or c.distance_m >= 0)
