"""The recognizer interface the consoles use: `SpeechRecognizer.recognize(pcm16k) -> Recognition`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Recognition:
    """One utterance. `text` is what was heard ("" when nothing usable was); `accepted` False means
    "ask the operator to repeat" and `reason` says why in one sentence (silence, out of grammar);
    `confidence` in [0, 1] (below the console's `min_speech_confidence`: ask to confirm first);
    `alternatives` other readings, best first; `latency_s` wall time of the recognition; `score`
    the engine's raw acceptance statistic (pocketsphinx: grammar-minus-phone-loop log score per
    frame) for measurements; `decision` the band: "accept" (send), "confirm" (accepted, but ask "did you
    say ...? yes/no" first), "reject" (not accepted: ask to repeat)."""

    text: str
    confidence: float
    accepted: bool
    alternatives: tuple[str, ...] = ()
    latency_s: float = 0.0
    reason: str = ""
    engine: str = ""
    score: float | None = None
    extras: dict[str, float] = field(default_factory=dict)
    decision: str = ""

    def __post_init__(self) -> None:
        if not self.decision:   # engines without a confirm band: accepted or not
            object.__setattr__(self, "decision", "accept" if self.accepted else "reject")

    @property
    def needs_confirmation(self) -> bool:
        return self.decision == "confirm"

    def to_json(self) -> dict:
        return {"text": self.text, "confidence": round(self.confidence, 3), "accepted": self.accepted,
                "alternatives": list(self.alternatives), "latency_s": round(self.latency_s, 4),
                "reason": self.reason, "engine": self.engine, "decision": self.decision}


@runtime_checkable
class SpeechRecognizer(Protocol):
    """Offline speech -> command text. `pcm16k`: (N,) int16, 16 kHz mono."""

    def recognize(self, pcm16k: np.ndarray) -> Recognition: ...

    def set_scene_graph(self, graph: Any) -> Any:
        """The map changed: a grammar-based engine rebuilds its grammar; a free-form one ignores it."""
        ...
