"""Tab completion of map labels anywhere in the line ("go to the bic" + Tab -> "go to the bicycle").

`LabelCompleter(words)` is a prompt_toolkit Completer: it completes the word (or the last few words,
for labels like "coffee table") before the cursor against `words()`, which it calls at every Tab, so
labels the live map learns after the console started are offered too. At the start of the line it
also completes the console's own commands (":wav", ":labels", "stop", "quit").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

from prompt_toolkit.completion import CompleteEvent, Completer, Completion
from prompt_toolkit.document import Document

COMMANDS = (":wav", ":labels", "stop", "quit")


def fragments(text: str, max_words: int) -> list[str]:
    """The last 1..max_words words before the cursor (the last one possibly partial), longest first;
    [] after a space (nothing is being typed)."""
    if not text or text[-1].isspace():
        return []
    words = text.split()
    return [" ".join(words[-k:]) for k in range(min(max_words, len(words)), 0, -1)]


def complete(text: str, words: Iterable[str]) -> list[tuple[str, int]]:
    """(completion, how many characters before the cursor it replaces): the labels that the longest
    fragment with any match starts ("coffee t" -> coffee table, not tv)."""
    labels = sorted(set(words), key=lambda w: (len(w.split()), w))
    n = max((len(w.split()) for w in labels), default=1)
    for frag in fragments(text, n):
        low = frag.lower()
        found = [(w, len(frag)) for w in labels if w.lower().startswith(low) and w.lower() != low]
        if found:
            return found
    return []


class LabelCompleter(Completer):
    def __init__(self, words: Callable[[], Iterable[str]]) -> None:
        self.words = words

    def get_completions(self, document: Document, complete_event: CompleteEvent) -> Iterator[Completion]:
        text = document.text_before_cursor
        if " " not in text.strip():  # the first word: a console command or a label
            candidates: list[str] = [*COMMANDS, *self.words()]
        else:
            candidates = list(self.words())
        if complete_event.completion_requested and text.endswith(" "):  # Tab after a space: every label
            for w in sorted(set(self.words())):
                yield Completion(w, start_position=0)
            return
        for w, n in complete(text, candidates):
            yield Completion(w, start_position=-n)
