"""A pronoun named after it ("go to it, the big cupboard in the hall", "can you wait next to it? The printer, I
mean", "stand in front of them, the lockers by the gym"): with nothing named before it, "it"/"them" is the
noun phrase said right after, set off by a comma or a sentence end; the command is read with that phrase in the
pronoun's place. Only tried when the pronoun refers to nothing before it (intent.read)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from mapg_robot.grounding.orchestrator.noun_phrase import parse_np
from mapg_robot.grounding.orchestrator.tokens import Tokens

if TYPE_CHECKING:
    from mapg_robot.grounding.orchestrator.parser import ParseOutcome

_SET_OFF = {",", ".", "?", "!", ";", ":", "-"}
_LEADS = (("i", "mean"), ("you", "know"), ("that", "is"), ("namely",), ("i", "think"), ("like",), ("um",), ("uh",))
_TAILS = (("i", "mean"), ("that", "is"), ("please",), ("thanks",))


def _skip(t: Tokens, k: int, said: tuple[tuple[str, ...], ...]) -> int:
    moved = True
    while moved:
        moved = False
        while t.at(k) in _SET_OFF:
            k, moved = k + 1, True
        for ph in said:
            if tuple(t.toks[k:k + len(ph)]) == ph:
                k, moved = k + len(ph), True
    return k


def named_after(text: str) -> "ParseOutcome | None":
    """The command re-read with its first "it"/"them" replaced by the noun phrase set off after it; None when
    there is none or the re-read does not parse."""
    from mapg_robot.grounding.orchestrator.drafts import Fail
    from mapg_robot.grounding.orchestrator.parser import _Parser

    try:
        t = _Parser(text).t
    except Fail:
        return None
    k = next((n for n, w in enumerate(t.toks) if w in ("it", "them")), None)
    if k is None or t.at(k + 1) not in _SET_OFF:
        return None
    a = _skip(t, k + 1, _LEADS)
    np = parse_np(t, a, True)
    if np is None or np.pronoun or np.viewer or not np.ref.head or np.plural != (t[k] == "them"):
        return None
    e = _skip(t, np.end, _TAILS)
    if e < len(t):
        return None                             # more said after it: not an afterthought naming the pronoun
    try:
        got = _Parser(" ".join(t.toks[:k] + t.toks[a:np.end]).replace(" 's", "'s")).run()
    except Fail:
        return None
    got.query.query = text.strip()
    return got
