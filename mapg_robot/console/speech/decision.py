"""The accept / confirm / reject decision on a grammar recognition (issue 15 item 5).

A single margin threshold (grammar path score minus a free phone loop's, per frame) rejected exact
transcripts of voices the acoustic model fits less well (espeak-ng's default en-gb): such a voice
lowers the margin of every utterance, commands and non-commands alike, so the threshold that
separates them moves with the speaker. The decision here uses three statistics of the utterance
(`sphinx._features`): the `margin`; the worst word's margin `word_min` (speech outside the grammar
is forced onto a command whose words fit unevenly, some very badly; a command in a mismatched voice
fits uniformly a little worse); and `phone_af`, the phone loop's own acoustic score per frame,
which says how well the acoustic model fits this voice and channel at all and so normalises the
other two per utterance. A logistic model of those, fitted on the tuning half of the frozen corpus
(`mapg bench speech --calibrate`, tests/data/speech_corpus/tune.json), gives `confidence` = the
probability that the transcript is the command that was said. Two thresholds on it make three
bands: accept (send), confirm ("did you say ...? yes/no"), reject (please repeat); the reject
threshold is set so at most 2 % of correctly recognised tuning commands fall below it, the accept
threshold so at most 2 % of out-of-grammar and 10 % of misrecognised tuning utterances reach it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Literal, Sequence

import numpy as np

from mapg_robot.config.speech import SpeechConfig

Band = Literal["accept", "confirm", "reject"]
#: The statistics the model reads, in the order of `SpeechConfig.decision_weights[1:]`.
FEATURES = ("margin", "word_min", "phone_af")


@dataclass(frozen=True)
class Decision:
    band: Band
    confidence: float


def confidence(feats: dict[str, float], cfg: SpeechConfig) -> float:
    """P(the transcript is the command said) from the utterance's statistics."""
    w = cfg.decision_weights
    z = w[0] + sum(wi * float(feats.get(f, 0.0)) for wi, f in zip(w[1:], FEATURES))
    return 1.0 / (1.0 + math.exp(-max(min(z, 50.0), -50.0)))


def decide(feats: dict[str, float], cfg: SpeechConfig) -> Decision:
    """The band of a whole-sentence grammar hypothesis with statistics `feats`."""
    if feats.get("margin", -math.inf) < cfg.reject_margin:
        return Decision("reject", 0.0)
    c = confidence(feats, cfg)
    if c >= cfg.accept_confidence:
        return Decision("accept", c)
    return Decision("confirm" if c >= cfg.reject_confidence else "reject", c)


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1e-2, iters: int = 50) -> np.ndarray:
    """Weights (bias first) of a logistic regression of y (0/1) on the columns of x, by Newton's method
    with a small ridge penalty on the standardised features (separable data stays finite)."""
    mu, sd = x.mean(axis=0), x.std(axis=0) + 1e-9
    z = np.hstack([np.ones((len(x), 1)), (x - mu) / sd])
    w = np.zeros(z.shape[1])
    reg = l2 * np.eye(z.shape[1])
    reg[0, 0] = 0.0
    for _ in range(iters):
        p = 1.0 / (1.0 + np.exp(-np.clip(z @ w, -50, 50)))
        g = z.T @ (p - y) + reg @ w
        h = (z * (p * (1 - p))[:, None]).T @ z + reg + 1e-9 * np.eye(len(w))
        step = np.linalg.solve(h, g)
        w -= step
        if np.abs(step).max() < 1e-8:
            break
    # back to raw feature units: w0 + sum(wi (x - mu) / sd)
    raw = w[1:] / sd
    return np.concatenate([[w[0] - float(raw @ mu)], raw])


def _threshold_above(probs: Sequence[float], max_fraction: float) -> float:
    """The lowest threshold leaving at most `max_fraction` of `probs` at or above it."""
    p = np.sort(np.asarray(probs, dtype=float))
    if p.size == 0:
        return 0.0
    j = p.size - int(math.floor(max_fraction * p.size))
    return float(p[j - 1]) + 1e-6 if j > 0 else 0.0


def calibrate(good: Sequence[dict[str, float]], oog: Sequence[dict[str, float]],
              wrong: Sequence[dict[str, float]] = (), max_false_reject: float = 0.02, max_false_accept: float = 0.02,
              max_wrong_sent: float = 0.10, base: SpeechConfig | None = None) -> dict:
    """Fit the model and the two thresholds. `good`: statistics of correctly recognised commands; `oog`:
    of out-of-grammar speech; `wrong`: of commands recognised as another command. reject_confidence: the
    highest rejecting at most `max_false_reject` of `good`; accept_confidence: the lowest accepting at
    most `max_false_accept` of `oog` and `max_wrong_sent` of `wrong` (never below reject_confidence)."""
    bad = list(oog) + list(wrong)
    if not good or not bad:
        raise ValueError("calibration needs both correctly recognised commands and non-commands")
    x = np.array([[f[k] for k in FEATURES] for f in list(good) + bad], dtype=float)
    y = np.array([1.0] * len(good) + [0.0] * len(bad))
    w = fit_logistic(x, y)
    cfg = (base or SpeechConfig()).model_copy(update={"decision_weights": tuple(float(v) for v in w)})
    pg = np.sort([confidence(f, cfg) for f in good])
    k = int(math.floor(max_false_reject * len(pg)))
    reject_c = float(pg[k]) - 1e-6 if k < len(pg) else float(pg[-1])
    accept_c = max(_threshold_above([confidence(f, cfg) for f in oog], max_false_accept),
                   _threshold_above([confidence(f, cfg) for f in wrong], max_wrong_sent), reject_c)
    return {"decision_weights": [float(v) for v in w], "reject_confidence": max(reject_c, 0.0),
            "accept_confidence": min(accept_c, 1.0), "good": len(good), "oog": len(oog), "wrong": len(wrong),
            "features": list(FEATURES)}


def bands(feats: Iterable[dict[str, float]], cfg: SpeechConfig) -> list[Band]:
    return [decide(f, cfg).band for f in feats]
