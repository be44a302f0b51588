"""Speech recognition settings of the consoles (engine, rejection thresholds, free-form model)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field


class SpeechConfig(BaseModel):
    """`engine`: "pocketsphinx" (grammar from the map; offline, shipped with its PyPI wheel) or
    "whisper" (faster-whisper free-form, only with a local `whisper_model_path`; not installed by
    default). The decision (accept / confirm / reject, console/speech/decision.py) is calibrated on the tuning
    half of tests/data/speech_corpus: `mapg bench speech --half tune --per-condition 8 --calibrate`."""

    model_config = ConfigDict(extra="forbid")

    engine: Literal["pocketsphinx", "whisper"] = "pocketsphinx"
    moonshine: bool = Field(True, description="pocketsphinx engine: the map's grammar decoded by Moonshine base "
                            "(console/speech/moonshine.py) when its wheel is installed: British and Caribbean "
                            "voices heard far better, at ~0.9 GB of memory and 4-9 s to load once per console; "
                            "false = pocketsphinx alone")
    reject_margin: float = Field(
        -12.0, description="Hard floor: reject whatever the other statistics say when the grammar path's log score "
                           "(acoustic + grammar prior) per speech frame falls this far (or more) below an "
                           "unconstrained phone loop's acoustic score over the same frames (pocketsphinx log units "
                           "x 1000). The decision proper is `decision_weights` and the two confidences")
    decision_weights: tuple[float, float, float, float] = Field(
        (3.5506, 1.4080, 0.3120, -2.2524), description="Logistic model of P(transcript is the command said): bias, then the "
                                          "weights of margin, worst word's margin, phone loop score per frame "
                                          "(console/speech/decision.py; fitted by `mapg bench speech --calibrate`)")
    accept_confidence: float = Field(0.766, ge=0, le=1, description="At or above: send the command")
    reject_confidence: float = Field(0.129, ge=0, le=1, description="Below: ask to repeat; between the two: "
                                     "'did you say ...? yes/no'")
    moonshine_decision_weights: tuple[float, float, float, float] = Field(
        (5.3540, 4.4556, 0.8297, 0.2073), description="The Moonshine decoder's logistic model: bias, then the "
        "weights of its statistics c_lp (grammar sentence log probability per token), gap (minus the free-form "
        "reading's) and second (the runner-up sentence's distance); fitted by `mapg bench speech --half tune "
        "--per-condition 8 --calibrate`")
    moonshine_accept_confidence: float = Field(0.7470, ge=0, le=1, description="Moonshine: at or above, send")
    moonshine_reject_confidence: float = Field(0.0087, ge=0, le=1, description="Moonshine: below, ask to repeat "
                                               "(at most 2 % of the tuning commands, right or misheard)")
    min_speech_s: float = Field(0.25, ge=0, description="Less voiced audio than this (pocketsphinx VAD) is silence")
    vad_mode: int = Field(2, ge=0, le=3, description="pocketsphinx VAD aggressiveness 0 (loose) .. 3 (strict)")
    n_alternatives: int = Field(0, ge=0, le=20, description="Other readings reported in the confirm band (n-best of "
                                "the grammar; costs 0.6-1.5 s CPU per utterance, so off by default)")
    grammar_cache: int = Field(4, ge=1, le=64, description="Grammars kept per recognizer (keyed by the label set)")
    whisper_model_path: Optional[Path] = Field(None, description="Local faster-whisper (CTranslate2) model folder")
    whisper_device: str = Field("cpu", description="faster-whisper device")
    whisper_compute_type: str = Field("int8", description="faster-whisper compute type")
    whisper_min_avg_logprob: float = Field(-1.0, description="Reject free-form segments below this average logprob")
    whisper_max_no_speech_prob: float = Field(0.6, ge=0, le=1, description="Reject when no-speech probability is above")
