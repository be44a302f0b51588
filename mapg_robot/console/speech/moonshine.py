"""The grammar decoder on Moonshine base (English), used by `PocketsphinxRecognizer` when it is installed.

pocketsphinx's bundled en-us acoustic model fits British and Caribbean voices badly (issue 15 item
5: en-029 0.31, en-gb 0.54 command accuracy); Moonshine base, an English-only transformer whose
weights the moonshine-cpp wheel ships, hears them far better, but free-form it swaps the short
words commands hang on ("the lift of the couch", "go to 18 front of"). So it decodes *constrained
to the command grammar* (`constrained.py`): the answer is always a grammar sentence, the
likeliest under the model. pocketsphinx still does the voice activity detection and builds the
grammar (its dictionary decides which labels can be said).

The decision reads three statistics (`FEATURES`), all from the model: `c_lp` the grammar
sentence's log probability per token; `gap` that minus the free-form reading's per token (speech
outside the grammar is forced onto a command the model finds much less likely than what it would
have written itself); `second` how far the second-best grammar sentence ranks below the best
(0: two commands equally likely). A logistic model of those (`speech.moonshine_decision_weights`,
fitted by `mapg bench speech --half tune --calibrate`) gives the confidence.
"""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from mapg_robot.console.speech.constrained import TOKEN_BONUS, GrammarTokens, constrained_decode
from mapg_robot.console.speech.moonshine_model import MoonshineModel, bundled_model_dir

FEATURES = ("c_lp", "gap", "second")
#: Beam of the constrained search (hypotheses kept per token step; one decoder call per step).
BEAM = 8
#: Token steps allowed per second of audio, plus a constant (commands: ~4 tokens a second).
STEPS_PER_S, STEPS_MIN = 6.0, 8


def available() -> bool:
    """True when the moonshine-cpp wheel (the weights) and onnxruntime are installed."""
    import importlib.util

    return bundled_model_dir() is not None and importlib.util.find_spec("onnxruntime") is not None


class MoonshineGrammarDecoder:
    """Moonshine base decoding constrained to a grammar (token tables cached per grammar)."""

    engine = "moonshine"

    def __init__(self, model: MoonshineModel | None = None, beam: int = BEAM):
        self.model = model or MoonshineModel()
        self.beam = beam
        self._tables: dict[int, tuple[Any, GrammarTokens]] = {}
        self._lock = threading.Lock()

    def tables(self, grammar: Any) -> GrammarTokens:
        key = id(grammar.automaton)
        hit = self._tables.get(key)
        if hit is None or hit[0] is not grammar.automaton:
            if len(self._tables) > 8:
                self._tables.clear()
            hit = (grammar.automaton, GrammarTokens(grammar.automaton, self.model.tokenizer))
            self._tables[key] = hit
        return hit[1]

    def decode(self, pcm16k: np.ndarray, grammar: Any) -> tuple[str, dict[str, float], tuple[str, ...]]:
        """(best grammar sentence or "" when none ended, the decision's statistics, the runners-up)."""
        with self._lock:
            g = self.tables(grammar)
            enc = self.model.encode(pcm16k)
            steps = int(STEPS_MIN + STEPS_PER_S * len(pcm16k) / 16000.0)
            d = constrained_decode(self.model, g, enc, beam=self.beam, max_steps=steps)
        if not d.sentences:
            return "", {"steps": float(d.steps)}, ()
        text, lp, n = d.sentences[0]
        c_lp = lp / max(n, 1)
        f_lp = d.free_logprob / max(d.free_tokens, 1)
        second = 20.0   # the runner-up's rank below the best's (log probability plus the token bonus)
        if len(d.sentences) > 1:
            second = min(lp + TOKEN_BONUS * n - d.sentences[1][1] - TOKEN_BONUS * d.sentences[1][2], 20.0)
        feats = {"c_lp": c_lp, "gap": c_lp - f_lp, "second": float(second), "tokens": float(n),
                 "steps": float(d.steps), "free_lp": f_lp}
        return text, feats, tuple(s[0] for s in d.sentences[1:])
