"""Audio for the recognizers: 16 kHz mono int16 PCM from WAV/FLAC/OGG files or raw arrays, and the
conditioning before the decoder (`decoder_input`)."""

from __future__ import annotations

from math import gcd
from pathlib import Path

import numpy as np

from mapg_robot.errors import MapgError

#: Sample rate of the recognizers' input (Hz).
RATE_HZ = 16000
#: Silence put before and after an utterance for the decoder (s): speech cut off right at the
#: first or last word (a push-to-talk button, a synthesised file) lost its last word otherwise.
PAD_S = 0.25
#: Standard deviation of the noise floor added before decoding (int16 units, about -70 dBFS).
#: Digital silence (exact zeros, as synthesisers and some sound cards write between words) has no
#: defined log spectrum; the MFCCs and cepstral mean of such frames wrecked whole decodes.
NOISE_FLOOR = 10.0


class AudioError(MapgError):
    """An audio file or buffer that cannot be used for recognition."""


def to_pcm16k(samples: np.ndarray, rate_hz: int) -> np.ndarray:
    """(N,) or (N, C) samples at `rate_hz` (int16, or float in [-1, 1]) -> (M,) int16 at 16 kHz
    mono (channels averaged; polyphase resampling, scipy.signal.resample_poly)."""
    x = np.asarray(samples)
    if x.ndim == 2:
        x = x.astype(np.float64).mean(axis=1)
    if x.ndim != 1:
        raise AudioError(f"audio must be (N,) or (N, channels) samples, got shape {x.shape}")
    if rate_hz <= 0:
        raise AudioError(f"audio sample rate must be positive, got {rate_hz} Hz")
    if x.dtype.kind == "f":
        if not np.all(np.isfinite(x)):
            raise AudioError("audio contains NaN or infinite samples")
        x = x * 32767.0
    else:
        x = x.astype(np.float64)
    if rate_hz != RATE_HZ:
        from scipy.signal import resample_poly

        g = gcd(int(rate_hz), RATE_HZ)
        x = resample_poly(x, RATE_HZ // g, int(rate_hz) // g)
    return np.clip(np.round(x), -32768, 32767).astype(np.int16)


def load_audio(path: str | Path) -> np.ndarray:
    """A WAV/FLAC/OGG (anything libsndfile reads) file -> (N,) int16 PCM, 16 kHz mono."""
    import soundfile as sf

    p = Path(path)
    if not p.is_file():
        raise AudioError(f"audio file {p} does not exist")
    try:
        data, rate = sf.read(str(p), dtype="float64", always_2d=False)
    except (RuntimeError, sf.LibsndfileError) as e:  # type: ignore[attr-defined]
        raise AudioError(f"cannot read audio file {p}: {e}") from None
    if data.size == 0:
        raise AudioError(f"audio file {p} contains no samples")
    return to_pcm16k(data, int(rate))


def decoder_input(pcm16k: np.ndarray) -> bytes:
    """(N,) int16 -> the bytes the decoder gets: PAD_S of silence each side and a NOISE_FLOOR Gaussian
    noise floor (seeded by the length: the same audio always decodes the same way)."""
    pad = np.zeros(int(PAD_S * RATE_HZ))
    x = np.concatenate([pad, np.asarray(pcm16k, dtype=np.float64).reshape(-1), pad])
    x += np.random.default_rng(len(x)).normal(0.0, NOISE_FLOOR, x.shape)
    return np.clip(np.round(x), -32768, 32767).astype("<i2").tobytes()
