"""Speech recognition on synthesised commands: command accuracy, WER, out-of-grammar rejection, latency.

The utterances are spoken by espeak-ng (Debian's package) into WAV files, then recognised by the
pocketsphinx recogniser with the grammar of `logs/default.gt.json` (every command names objects of
that map). The test set: `COMMANDS` x `CONDITIONS` (two voices, two speeds, both voices again with
white noise at 15 dB SNR) and `OUT_OF_GRAMMAR` in two voices. Extra rows, reported but outside the
targets: a third voice, a British voice (the acoustic model is American English), 10 dB SNR.
The rejection threshold is calibrated on other sentences (`CALIBRATION_*`), never on the test set.

A command counts as correct when the recognition is accepted and the Orchestrator parses it into
the same clauses as the reference text; WER counts a rejected utterance as deleting every word.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from mapg_robot.errors import MapgError

#: Commands of the test set (objects, rooms and attributes of logs/default.gt.json).
COMMANDS = [
    "go two meters to the right of the fridge", "go one meter in front of the sofa", "move to the kitchen",
    "go to the bed", "navigate to the white door", "go three feet behind the armchair",
    "stop one meter to the left of the tv", "go between the sofa and the coffee table",
    "move half a meter away from the bookshelf", "where is the plant", "go near the toilet",
    "go to the desk", "drive about two meters north of the dining table", "go one and a half meters from the oven",
    "please go to the sink", "move two meters forward", "go towards the mirror", "go within one meter of the lamp",
    "go in front of the wardrobe", "take me to the bathroom", "go two feet to the right of the microwave",
    "go behind the dresser", "go to the sofa's left", "go two meters to the left of the bed from my point of view",
    "go to the lamp next to the bed", "go two point five meters behind the couch",
    "move a couple of meters to the right", "where is one meter in front of the bed", "go to the chair in the kitchen",
    "go to the black office chair",
]
OUT_OF_GRAMMAR = ["what's the weather like tomorrow", "banana telephone purple seventeen",
                  "I think we should order pizza tonight", "the quick brown fox jumps over the lazy dog",
                  "play some music please", "remind me to call my mother"]
#: (espeak-ng voice, words per minute, SNR in dB or None): the test set's conditions.
CONDITIONS = [("en-us", 140, None), ("en-us", 170, None), ("en-us+f2", 140, None), ("en-us+f2", 170, None),
              ("en-us", 150, 15.0), ("en-us+f2", 150, 15.0)]
OOG_VOICES = [("en-us", 150), ("en-us+f2", 150)]
EXTRA_CONDITIONS = [("en-us+m3", 150, None), ("en-gb", 160, None), ("en-us", 150, 10.0)]
#: Calibration of the rejection threshold: other commands and other non-commands.
CALIBRATION_COMMANDS = [
    "go to the refrigerator", "move one meter to the left of the couch", "go two feet in front of the dishwasher",
    "navigate to the office", "go near the washing machine", "stop half a meter behind the nightstand",
    "where is the mirror", "go three meters from the sideboard", "take me to the kitchen",
    "go between the bed and the wardrobe", "move one meter forward", "go to the left of the bathtub",
    "drive to the coat rack", "go about one meter to the right of the stove", "go towards the door",
    "go within two meters of the toilet", "please go to the desk chair", "go behind the armchair",
    "go to the floor lamp", "move two meters to the right"]
CALIBRATION_OOG = ["turn on the lights in the kitchen", "what time is it", "set an alarm for seven",
                   "how are you doing today", "open the garage door", "I would like a cup of coffee", "call my sister",
                   "the meeting starts at noon", "go to the garage", "find my keys", "tell me a joke",
                   "it is raining outside", "stop the music", "where are my glasses", "bring me a glass of water",
                   "can you hear me"]
CALIBRATION_VOICES = [("en-us", 150, None), ("en-us+f2", 160, None), ("en-us+m3", 150, None), ("en-us", 150, 15.0)]
MAP = Path("logs/default.gt.json")


def map_vocabulary() -> Any:
    """The speech vocabulary of `MAP` (run from the repository root)."""
    from mapg_robot.config.grounding import load_grounding_config
    from mapg_robot.console.speech.vocabulary import from_scene_graph
    from mapg_robot.grounding.sources import load_source

    path = MAP if MAP.is_file() else Path(__file__).resolve().parents[2] / MAP
    if not path.is_file():
        raise MapgError(f"the speech benchmark needs {MAP} (run it from the repository root)")
    return from_scene_graph(load_source(path, load_grounding_config(None)).graph)


def synth(text: str, voice: str, wpm: int, cache: Path) -> np.ndarray:
    """espeak-ng speaks `text` -> (N,) int16 at 16 kHz (WAVs cached in `cache` by text, voice, speed)."""
    from mapg_robot.console.speech.audio import load_audio

    if shutil.which("espeak-ng") is None:
        raise MapgError("espeak-ng is not installed (make installs it: apt-get install espeak-ng)")
    cache.mkdir(parents=True, exist_ok=True)
    p = cache / f"{hashlib.md5(f'{text}|{voice}|{wpm}'.encode()).hexdigest()}.wav"
    if not p.exists():
        subprocess.run(["espeak-ng", "-v", voice, "-s", str(wpm), "-w", str(p), text], check=True, capture_output=True)
    return load_audio(p)


def add_noise(pcm: np.ndarray, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """White Gaussian noise at `snr_db` relative to the utterance's RMS."""
    sig = float(np.sqrt(np.mean(pcm.astype(float) ** 2)))
    noise = rng.normal(0.0, sig / 10 ** (snr_db / 20), pcm.shape)
    return np.clip(pcm + noise, -32768, 32767).astype(np.int16)


def word_edits(ref: str, hyp: str) -> tuple[int, int]:
    """(word edits, reference words): the Levenshtein distance over words."""
    r, h = ref.split(), hyp.split()
    d = np.arange(len(h) + 1)
    for i, rw in enumerate(r, 1):
        prev, d[0] = d.copy(), i
        for j, hw in enumerate(h, 1):
            d[j] = min(prev[j] + 1, d[j - 1] + 1, prev[j - 1] + (rw != hw))
    return int(d[len(h)]), len(r)


def _utterances(sentences: Iterable[str], conditions: Iterable[tuple[str, int, float | None]], cache: Path,
                seed: int = 0) -> Iterable[tuple[str, str, int, float | None, np.ndarray]]:
    rng = np.random.default_rng(seed)
    sentences = list(sentences)
    for voice, wpm, snr in conditions:
        for s in sentences:
            pcm = synth(s, voice, wpm, cache)
            yield s, voice, wpm, snr, (add_noise(pcm, snr, rng) if snr is not None else pcm)


def measure(recognizer: Any, commands: list[str], conditions: list[tuple[str, int, float | None]], cache: Path,
            oog: Iterable[str] = (), oog_voices: Iterable[tuple[str, int]] = ()) -> dict[str, Any]:
    """Recognise every command in every condition (and the out-of-grammar sentences): the numbers."""
    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError

    orch = Orchestrator()

    def clauses(text: str) -> Any:
        try:
            return orch.parse(text).to_json()["clauses"]
        except ParseError:
            return None

    rows, edits, words, latencies = [], 0, 0, []
    for ref, voice, wpm, snr, pcm in _utterances(commands, conditions, cache):
        r = recognizer.recognize(pcm)
        e, n = word_edits(ref, r.text if r.accepted else "")
        edits, words = edits + e, words + n
        latencies.append(r.latency_s)
        ok = bool(r.accepted) and clauses(r.text) == clauses(ref)
        rows.append({"ref": ref, "voice": voice, "wpm": wpm, "snr_db": snr, "text": r.text, "accepted": r.accepted,
                     "correct": ok, "margin": r.score, "latency_s": r.latency_s})
    oog_rows = []
    for ref, voice, wpm, _snr, pcm in _utterances(oog, [(v, s, None) for v, s in oog_voices], cache):
        r = recognizer.recognize(pcm)
        oog_rows.append({"ref": ref, "voice": voice, "wpm": wpm, "text": r.text, "rejected": not r.accepted,
                         "margin": r.score})
    n = max(len(rows), 1)
    lat = np.asarray(latencies) if latencies else np.zeros(1)
    return {"utterances": len(rows), "command_accuracy": sum(r["correct"] for r in rows) / n,
            "wer": edits / max(words, 1), "false_rejects": sum(not r["accepted"] for r in rows) / n,
            "oog_rejected": sum(r["rejected"] for r in oog_rows), "oog_total": len(oog_rows),
            "latency_p50_s": float(np.median(lat)), "latency_p95_s": float(np.percentile(lat, 95)),
            "per_condition": _per_condition(rows), "rows": rows, "oog_rows": oog_rows}


def _per_condition(rows: list[dict]) -> list[dict]:
    out = []
    for key in dict.fromkeys((r["voice"], r["wpm"], r["snr_db"]) for r in rows):
        sel = [r for r in rows if (r["voice"], r["wpm"], r["snr_db"]) == key]
        out.append({"voice": key[0], "wpm": key[1], "snr_db": key[2], "n": len(sel),
                    "correct": sum(r["correct"] for r in sel), "rejected": sum(not r["accepted"] for r in sel)})
    return out


def calibrate(recognizer: Any, cache: Path, max_false_reject: float = 0.03) -> dict[str, Any]:
    """Margins of the calibration commands (correctly recognised ones) and non-commands; the threshold
    rejecting the most non-commands while rejecting at most `max_false_reject` of those commands."""
    saved = recognizer.config
    recognizer.config = saved.model_copy(update={"reject_margin": float("-inf")})   # see every margin
    try:
        res = measure(recognizer, CALIBRATION_COMMANDS, CALIBRATION_VOICES, cache, CALIBRATION_OOG,
                      [(v, s) for v, s, snr in CALIBRATION_VOICES if snr is None])
    finally:
        recognizer.config = saved
    good = np.sort([r["margin"] for r in res["rows"] if r["correct"]])
    bad = np.asarray([r["margin"] if r["margin"] is not None else -np.inf for r in res["oog_rows"]])
    bad = np.where(np.asarray([r["rejected"] for r in res["oog_rows"]]), -np.inf, bad)   # rejected anyway
    if good.size == 0:
        raise MapgError("no calibration command was recognised; cannot calibrate the rejection threshold")
    threshold = float(good[int(np.floor(max_false_reject * good.size))])
    return {"threshold": threshold, "commands_correct": int(good.size), "commands": res["utterances"],
            "non_commands_rejected_at_threshold": int(np.sum(bad < threshold)), "non_commands": int(bad.size),
            "command_margins": [float(g) for g in good], "non_command_margins": [float(b) for b in bad]}


def bench_speech(cache: Path, quick: bool = False, extra: bool = True, calibration: bool = False) -> dict[str, Any]:
    """The test set (quick: the first 10 commands, two conditions) with the configured recogniser; the
    extra conditions; optionally the threshold calibration."""
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    t0 = time.perf_counter()
    rec = PocketsphinxRecognizer(map_vocabulary())
    build_s = time.perf_counter() - t0
    commands, conditions = (COMMANDS[:10], CONDITIONS[:1] + CONDITIONS[4:5]) if quick else (COMMANDS, CONDITIONS)
    out: dict[str, Any] = {"grammar": rec.grammar.automaton.stats(), "grammar_build_s": build_s,
                           "reject_margin": rec.config.reject_margin,
                           "test": measure(rec, commands, conditions, cache, OUT_OF_GRAMMAR, OOG_VOICES)}
    if extra and not quick:
        out["extra"] = [dict(measure(rec, COMMANDS, [c], cache), condition=list(c)) for c in EXTRA_CONDITIONS]
    if calibration:
        out["calibration"] = calibrate(rec, cache)
    return out
