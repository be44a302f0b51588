"""The Orchestrator's error: one clear sentence plus the closest commands it could have been."""

from __future__ import annotations

from mapg_robot.errors import MapgError


class ParseError(MapgError):
    """A command the Orchestrator cannot turn into clauses.

    `reason`: the sentence without suggestions; `suggestions`: commands that do parse, built from
    what was recognised (never applied silently); `examples`: True when they are generic examples
    because nothing was recognised. `str(err)` holds reason and suggestions, as one sentence.
    """

    def __init__(self, reason: str, suggestions: list[str] | None = None, text: str = "", examples: bool = False):
        self.reason = reason.rstrip(".")
        self.suggestions = list(suggestions or [])
        self.text = text
        self.examples = examples
        super().__init__(self._message())

    def _message(self) -> str:
        if not self.suggestions:
            return self.reason
        quoted = " or ".join(f"'{s}'" for s in self.suggestions)
        lead = "try a command like" if self.examples else "did you mean"
        return f"{self.reason}; {lead}: {quoted}?"
