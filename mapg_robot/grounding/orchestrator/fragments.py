"""Terse commands in fragments, a token pre-pass: a first sentence that only names a place, then a bare order
("Dock 3. Go.", "Porters' lodge. Now.", "Fridge, go!") -> "go to dock 3"; a place then an order that says a side
without its object ("Fume hood 2. Stop 30 cm in front.") -> one sentence, the side read on that place."""

from __future__ import annotations

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.word_classes import _verb

_ENDS = {".", "!", ";", ","}
_ORDERS = {"go", "now", "please", "quick", "quickly", "asap", "there", "move", "head", "drive", "right", "away",
           "straight"}
_NOT_NAMES = {"that", "this", "it", "you", "me", "i", "we", "thanks", "thank", "ok", "okay", "yes", "no", "hello", "hi"}


def _names_only(seg: list[str]) -> bool:
    """A place said alone: up to five words, one of them no function word, no verb first (but a labelled one:
    "Dock 3") and no predicate."""
    from mapg_robot.grounding.orchestrator.normalize import closed_words

    return 0 < len(seg) <= 5 and (not _verb(seg[0]) or seg[1:2] != [] and seg[1].isdigit()) and not any(w in lx.PRED_PHRASES_WORDS for w in seg) and \
        (any(w.isalpha() and w not in closed_words() for w in seg) or seg[-1].isdigit()) and all(w.isalnum() or w == "'s" for w in seg) and \
        not _NOT_NAMES & set(seg)


def fragments(toks: list[str]) -> list[str]:
    k = next((n for n, w in enumerate(toks) if w in _ENDS), None)
    if k is None or not _names_only(toks[:k]):
        return toks
    rest = [w for w in toks[k + 1:] if w not in _ENDS and w not in ("!", "?")]
    if rest and all(w in _ORDERS for w in rest):
        return ["go", "to"] + toks[:k]              # "Dock 3. Go."
    if rest and _verb(rest[0]) and toks[-1 if toks[-1] not in _ENDS else -2] in lx.PRED_PHRASES_WORDS:
        return toks[:k] + [","] + toks[k + 1:]      # "Fume hood 2. Stop 30 cm in front."
    return toks
