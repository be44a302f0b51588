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

The Moonshine grammar decoder (`moonshine.py`) has its own statistics and model (`speech.moonshine_*`,
chosen by the statistics' names): its reject threshold counts every command said (at most 2 % of right and
misrecognised ones below it), so a misrecognised command is asked about rather than refused.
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
#: The statistics of the Moonshine grammar decoder (`moonshine.FEATURES`, repeated here: no onnxruntime import).
MOONSHINE_FEATURES = ("c_lp", "gap", "second")


@dataclass(frozen=True)
class Decision:
    band: Band
    confidence: float


def is_moonshine(feats: dict[str, float]) -> bool:
    """The statistics come from the Moonshine grammar decoder (else from pocketsphinx's)."""
    return "c_lp" in feats


def model_of(feats: dict[str, float], cfg: SpeechConfig) -> tuple[tuple[float, ...], tuple[str, ...], float, float]:
    """(weights, feature names, accept, reject threshold) of the engine that produced `feats`."""
    if is_moonshine(feats):
        return (tuple(cfg.moonshine_decision_weights), MOONSHINE_FEATURES, cfg.moonshine_accept_confidence,
                cfg.moonshine_reject_confidence)
    return tuple(cfg.decision_weights), FEATURES, cfg.accept_confidence, cfg.reject_confidence


def _logistic(feats: dict[str, float], w: Sequence[float], names: Sequence[str]) -> float:
    z = w[0] + sum(wi * float(feats.get(f, 0.0)) for wi, f in zip(w[1:], names))
    return 1.0 / (1.0 + math.exp(-max(min(z, 50.0), -50.0)))


def confidence(feats: dict[str, float], cfg: SpeechConfig) -> float:
    """P(the transcript is the command said) from the utterance's statistics."""
    w, names, _, _ = model_of(feats, cfg)
    return _logistic(feats, w, names)


def decide(feats: dict[str, float], cfg: SpeechConfig) -> Decision:
    """The band of a whole-sentence grammar hypothesis with statistics `feats`."""
    w, names, accept, reject = model_of(feats, cfg)
    if not is_moonshine(feats) and feats.get("margin", -math.inf) < cfg.reject_margin:
        return Decision("reject", 0.0)
    c = _logistic(feats, w, names)
    if c >= accept:
        return Decision("accept", c)
    return Decision("confirm" if c >= reject else "reject", c)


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
              max_wrong_sent: float = 0.10, base: SpeechConfig | None = None,
              reject_commands: bool | None = None) -> dict:
    """Fit the model and the two thresholds. `good`: statistics of correctly recognised commands; `oog`:
    of out-of-grammar speech; `wrong`: of commands recognised as another command. reject_confidence: the
    highest rejecting at most `max_false_reject` of `good` (`reject_commands`: of `good` and `wrong`, every
    command said; the default for the Moonshine decoder, whose misrecognitions are whole sentences the
    operator can be asked about instead); accept_confidence: the lowest accepting at most
    `max_false_accept` of `oog` and `max_wrong_sent` of `wrong` (never below reject_confidence)."""
    bad = list(oog) + list(wrong)
    if not good or not bad:
        raise ValueError("calibration needs both correctly recognised commands and non-commands")
    names = MOONSHINE_FEATURES if is_moonshine(good[0]) else FEATURES
    x = np.array([[f[k] for k in names] for f in list(good) + bad], dtype=float)
    y = np.array([1.0] * len(good) + [0.0] * len(bad))
    w = fit_logistic(x, y)

    def conf(f: dict[str, float]) -> float:
        return _logistic(f, w, names)

    if reject_commands is None:
        reject_commands = names == MOONSHINE_FEATURES
    pg = np.sort([conf(f) for f in list(good) + (list(wrong) if reject_commands else [])])
    k = int(math.floor(max_false_reject * len(pg)))
    reject_c = float(pg[k]) - 1e-6 if k < len(pg) else float(pg[-1])
    accept_c = max(_threshold_above([conf(f) for f in oog], max_false_accept),
                   _threshold_above([conf(f) for f in wrong], max_wrong_sent), reject_c)
    return {"decision_weights": [float(v) for v in w], "reject_confidence": max(reject_c, 0.0),
            "accept_confidence": min(accept_c, 1.0), "good": len(good), "oog": len(oog), "wrong": len(wrong),
            "features": list(names),
            "prefix": "moonshine_" if names == MOONSHINE_FEATURES else "",
            "engine": "moonshine" if names == MOONSHINE_FEATURES else "pocketsphinx"}


def bands(feats: Iterable[dict[str, float]], cfg: SpeechConfig) -> list[Band]:
    return [decide(f, cfg).band for f in feats]
