"""Speech recognition settings of the consoles (engine, rejection thresholds, free-form model)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

from pydantic import BaseModel, ConfigDict, Field


class SpeechConfig(BaseModel):
    """`engine`: "pocketsphinx" (grammar from the map; offline, shipped with its PyPI wheel) or
    "whisper" (faster-whisper free-form, only with a local `whisper_model_path`; not installed by
    default). The rejection margin is measured on the synthesised test set (tests/test_console_speech.py)."""

    model_config = ConfigDict(extra="forbid")

    engine: Literal["pocketsphinx", "whisper"] = "pocketsphinx"
    reject_margin: float = Field(
        -4.3, description="Reject when the grammar path's log score (acoustic + grammar prior) per speech frame "
                          "falls this far (or more) below an unconstrained phone loop's acoustic score over the same "
                          "frames (pocketsphinx log units x 1000; calibrated with `mapg bench speech --calibrate`)")
    confident_margin: float = Field(-3.0, description="Margin at which confidence reaches 0.9")
    min_speech_s: float = Field(0.25, ge=0, description="Less voiced audio than this (pocketsphinx VAD) is silence")
    vad_mode: int = Field(2, ge=0, le=3, description="pocketsphinx VAD aggressiveness 0 (loose) .. 3 (strict)")
    n_alternatives: int = Field(3, ge=0, le=20, description="Other readings reported (n-best of the grammar)")
    grammar_cache: int = Field(4, ge=1, le=64, description="Grammars kept per recognizer (keyed by the label set)")
    whisper_model_path: Optional[Path] = Field(None, description="Local faster-whisper (CTranslate2) model folder")
    whisper_device: str = Field("cpu", description="faster-whisper device")
    whisper_compute_type: str = Field("int8", description="faster-whisper compute type")
    whisper_min_avg_logprob: float = Field(-1.0, description="Reject free-form segments below this average logprob")
    whisper_max_no_speech_prob: float = Field(0.6, ge=0, le=1, description="Reject when no-speech probability is above")
