"""What the readers the parser calls (clause.py, trailing.py, rewrite.py, preamble.py, negation.py) use of its
state: `Reading`, the structural type that `parser._Parser` satisfies, so that they name it without importing
the parser that imports them."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from mapg_robot.grounding.clauses import Referent
    from mapg_robot.grounding.orchestrator.drafts import Draft
    from mapg_robot.grounding.orchestrator.noun_phrase import NounPhrase
    from mapg_robot.grounding.orchestrator.tokens import Tokens


class Reading(Protocol):
    """The parser mid-read: the tokens, where it is, the clauses drafted so far and the words set aside."""

    t: Tokens
    i: int
    drafts: list[Draft]
    ignored: list[str]
    theme: Referent | None
    verb: str | None
    sequenced: bool  # the errand pre-pass found sequence markers ("first ..., then ...")

    def _ignore(self, i: int, j: int) -> None: ...

    def _clause_starts(self, k: int) -> bool: ...

    def _possessive(self, k: int) -> tuple[str, NounPhrase | None, str, int] | None: ...
