"""Optional free-form recognizer: faster-whisper with a local model folder (not installed by default).

Its text goes through the same Orchestrator as typed text, so anything it hears that is not a
command is refused there. `SpeechConfig.whisper_model_path` must name a CTranslate2 model folder
on disk (nothing is downloaded). Rejection: no segments, average log probability below
`whisper_min_avg_logprob`, or no-speech probability above `whisper_max_no_speech_prob`.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from mapg_robot.config.speech import SpeechConfig
from mapg_robot.console.speech.types import Recognition
from mapg_robot.errors import MapgError


class WhisperRecognizer:
    """`SpeechRecognizer` over faster-whisper (English, beam 5, no timestamps)."""

    engine = "whisper"

    def set_scene_graph(self, graph: Any) -> None:
        """Free-form recognition has no grammar to rebuild when the map changes."""

    def __init__(self, config: SpeechConfig):
        path = config.whisper_model_path
        if path is None or not path.is_dir():
            raise MapgError("the whisper speech engine needs speech.whisper_model_path: a local faster-whisper "
                            f"model folder (got {path})")
        try:
            from faster_whisper import WhisperModel
        except ImportError:
            raise MapgError("the whisper speech engine needs the faster-whisper package "
                            "(pip install faster-whisper); pocketsphinx is the default") from None
        self.config = config
        self._model: Any = WhisperModel(str(path), device=config.whisper_device,
                                        compute_type=config.whisper_compute_type)

    def recognize(self, pcm16k: np.ndarray) -> Recognition:
        t0 = time.perf_counter()
        audio = np.asarray(pcm16k, dtype=np.float32).reshape(-1) / 32768.0
        segments, _info = self._model.transcribe(audio, language="en", beam_size=5, without_timestamps=True)
        segs = list(segments)
        text = " ".join(s.text.strip() for s in segs).strip().lower().rstrip(".?!")
        lat = time.perf_counter() - t0
        if not segs or not text:
            return Recognition("", 0.0, False, (), lat, "no speech was heard; please repeat", self.engine)
        logprob = float(np.mean([s.avg_logprob for s in segs]))
        no_speech = float(max(s.no_speech_prob for s in segs))
        conf = math.exp(logprob) * (1.0 - no_speech)
        if logprob < self.config.whisper_min_avg_logprob or no_speech > self.config.whisper_max_no_speech_prob:
            return Recognition(text, conf, False, (), lat, f"unsure what was said ('{text}'); please repeat",
                               self.engine, logprob)
        return Recognition(text, conf, True, (), lat, "", self.engine, logprob)


def make_recognizer(config: SpeechConfig | None = None, vocabulary: Any = None) -> Any:
    """The configured engine: pocketsphinx (grammar of `vocabulary`) or faster-whisper."""
    config = config or SpeechConfig()
    if config.engine == "whisper":
        return WhisperRecognizer(config)
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    return PocketsphinxRecognizer(vocabulary, config)
