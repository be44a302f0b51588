"""Tab completion of labels anywhere in the terminal console's line (issue 15 item 6), known answers."""

from __future__ import annotations

from prompt_toolkit.completion import CompleteEvent
from prompt_toolkit.document import Document

from mapg_robot.console.completion import LabelCompleter, complete

LABELS = ["bicycle", "bed", "coffee table", "table lamp", "tv"]


def _tab(text: str, labels=LABELS) -> list[tuple[str, int]]:
    got = LabelCompleter(lambda: labels).get_completions(Document(text), CompleteEvent(completion_requested=True))
    return [(c.text, c.start_position) for c in got]


def test_a_label_completes_in_the_middle_of_a_command():
    assert _tab("go to the bic") == [("bicycle", -3)]
    assert _tab("go 2 m left of the b") == [("bed", -1), ("bicycle", -1)]
    assert _tab("park between the TV and the coffee t") == [("coffee table", -8)]


def test_multi_word_labels_complete_from_any_of_their_words():
    assert complete("near the table l", LABELS) == [("table lamp", 7)]
    assert ("table lamp", 3) in complete("the tab", LABELS)


def test_after_a_space_tab_lists_every_label_and_typing_lists_nothing():
    assert [t for t, _ in _tab("go to the ")] == sorted(LABELS)
    typing = LabelCompleter(lambda: LABELS).get_completions(Document("go to the "), CompleteEvent(text_inserted=True))
    assert list(typing) == []


def test_console_commands_complete_at_the_start_only_and_labels_are_read_at_every_tab():
    assert _tab(":w") == [(":wav", -2)]
    assert _tab("go :w") == []
    labels = ["bed"]
    completer = LabelCompleter(lambda: labels)
    ask = lambda: [c.text for c in completer.get_completions(Document("go to the wa"), CompleteEvent(completion_requested=True))]  # noqa: E731
    assert ask() == []
    labels.append("wardrobe")  # the live map learned a label after the console started
    assert ask() == ["wardrobe"]
    assert complete("go to the bed", ["bed"]) == []  # already whole
