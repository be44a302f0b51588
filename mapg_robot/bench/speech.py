"""Speech recognition on synthesised commands: accuracy, false rejects, false accepts, latency, per condition.

The sentences are the frozen corpus `tests/data/speech_corpus/` (a tuning half and a held-out test
half, each in-grammar commands on `logs/default.gt.json` and out-of-grammar sentences), spoken by
espeak-ng (Debian's package) in several voices and speeds, optionally with white or pink noise at a
given SNR, and recognised by the pocketsphinx recogniser with the grammar of that map (its grammar
decoded by Moonshine when the moonshine-cpp wheel is installed: `engine` in the report).

Each utterance is decoded once; its row keeps the transcript and the statistics the decision reads
(`console/speech/decision.py`), so any decision configuration is scored on the rows without decoding
again (`score_rows`), and `calibrate_rows` fits the decision on the tuning half's rows.

Per in-grammar utterance: `correct` when the transcript parses (Orchestrator) into the clauses of the
reference and the band is accept or confirm (a confirm costs the operator one "yes"); a false reject
is a reject band; `wrong_sent` a wrong transcript in the accept band (sent without asking). Per
out-of-grammar utterance: a false accept is the accept band (a confirm asks and the operator says no).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any, Iterable, Optional

import numpy as np

from mapg_robot.errors import MapgError

CORPUS = Path(__file__).resolve().parents[2] / "tests" / "data" / "speech_corpus"
MAP = Path("logs/default.gt.json")
#: (voice, wpm, noise kind or None, SNR dB or None).
Condition = tuple[str, int, Optional[str], Optional[float]]


def load_corpus(half: str) -> dict[str, list[str]]:
    """{"commands": [...], "out_of_grammar": [...]} of the half "tune" or "test"."""
    p = CORPUS / f"{half}.json"
    if not p.is_file():
        raise MapgError(f"no speech corpus half {half!r} ({p}); use tune or test")
    return json.loads(p.read_text())


def corpus_conditions() -> dict[str, Any]:
    return json.loads((CORPUS / "conditions.json").read_text())


def conditions(voices: Iterable[str], speeds: Iterable[int], noise: Iterable[tuple[str, float]],
               noise_wpm: int) -> list[Condition]:
    """Every voice at every speed clean, then at `noise_wpm` with each (kind, SNR)."""
    out: list[Condition] = []
    for v in voices:
        out += [(v, int(s), None, None) for s in speeds]
        out += [(v, int(noise_wpm), k, float(snr)) for k, snr in noise]
    return out


def default_conditions() -> tuple[list[Condition], list[Condition]]:
    """(command conditions, out-of-grammar conditions) of conditions.json."""
    c = corpus_conditions()
    cmd = conditions(c["voices"], c["speeds_wpm"], [(n["kind"], n["snr_db"]) for n in c["noise"]],
                     c["noise"][0]["wpm"])
    oog = [(v, o["wpm"], (o["noise"] or {}).get("kind"), (o["noise"] or {}).get("snr_db"))
           for v in c["voices"] for o in c["oog_conditions"]]
    return cmd, oog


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


def add_noise(pcm: np.ndarray, snr_db: float, rng: np.random.Generator, kind: str = "white") -> np.ndarray:
    """White or pink (1/f power, shaped in the frequency domain) Gaussian noise at `snr_db` relative to
    the utterance's RMS over its voiced part (samples above 1 % of full scale)."""
    x = pcm.astype(np.float64)
    voiced = x[np.abs(x) > 327.0]
    sig = float(np.sqrt(np.mean((voiced if voiced.size > 1600 else x) ** 2)))
    n = rng.normal(0.0, 1.0, x.shape)
    if kind == "pink":
        spec = np.fft.rfft(n)
        f = np.fft.rfftfreq(n.size, 1 / 16000.0)
        spec /= np.sqrt(np.maximum(f, 20.0))
        n = np.fft.irfft(spec, n.size)
    elif kind != "white":
        raise MapgError(f"unknown noise kind {kind!r} (white or pink)")
    n *= sig / 10 ** (snr_db / 20) / (float(np.std(n)) or 1.0)
    return np.clip(x + n, -32768, 32767).astype(np.int16)


def word_edits(ref: str, hyp: str) -> tuple[int, int]:
    """(word edits, reference words): the Levenshtein distance over words."""
    r, h = ref.split(), hyp.split()
    d = np.arange(len(h) + 1)
    for i, rw in enumerate(r, 1):
        prev, d[0] = d.copy(), i
        for j, hw in enumerate(h, 1):
            d[j] = min(prev[j] + 1, d[j - 1] + 1, prev[j - 1] + (rw != hw))
    return int(d[len(h)]), len(r)


def _audio(text: str, cond: Condition, cache: Path) -> np.ndarray:
    voice, wpm, kind, snr = cond
    pcm = synth(text, voice, wpm, cache)
    if kind is None:
        return pcm
    seed = int(hashlib.md5(f"{text}|{cond}".encode()).hexdigest()[:8], 16)
    return add_noise(pcm, float(snr), np.random.default_rng(seed), kind)


def _pick(sentences: list[str], i: int, per: int | None) -> list[str]:
    """`per` sentences for condition i, rotating through the list (all of them when per is None)."""
    if per is None or per >= len(sentences):
        return sentences
    return [sentences[(i * per + j) % len(sentences)] for j in range(per)]


def decode_rows(recognizer: Any, commands: list[str], conds: list[Condition], cache: Path, oog: Iterable[str] = (),
                oog_conds: Iterable[Condition] = (), per_condition: int | None = None,
                on_row: Any = None) -> list[dict]:
    """Recognise the commands in every condition (`per_condition` of them each, rotating) and the
    out-of-grammar sentences in every oog condition: one row each."""
    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError

    orch = Orchestrator()

    def clauses(text: str) -> Any:
        try:
            return orch.parse(text).to_json()["clauses"]
        except ParseError:
            return None

    grammar = recognizer.grammar
    jobs = [(s, c, True) for i, c in enumerate(conds) for s in _pick(commands, i, per_condition)]
    jobs += [(s, c, False) for c in oog_conds for s in oog]
    rows = []
    for ref, cond, in_grammar in jobs:
        r = recognizer.recognize(_audio(ref, cond, cache))
        whole = bool(r.text) and grammar.accepts(r.text)
        row = {"ref": ref, "in_grammar": in_grammar, "voice": cond[0], "wpm": cond[1], "noise": cond[2],
               "snr_db": cond[3], "text": r.text, "whole": whole,
               "transcript_ok": in_grammar and whole and clauses(r.text) == clauses(ref),
               "features": {k: float(v) for k, v in r.extras.items()}, "latency_s": r.latency_s,
               "edits": word_edits(ref, r.text)[0] if in_grammar else None}
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return rows


def _decided(row: dict) -> bool:
    """The row reached a whole grammar sentence with the statistics its engine's decision reads."""
    from mapg_robot.console.speech.decision import is_moonshine

    return row["whole"] and ("margin" in row["features"] or is_moonshine(row["features"]))


def band(row: dict, cfg: Any) -> str:
    from mapg_robot.console.speech.decision import decide

    if not _decided(row):
        return "reject"
    return decide(row["features"], cfg).band


def _cond_key(r: dict) -> str:
    noise = f" {r['noise']} {r['snr_db']:g} dB" if r["noise"] else ""
    return f"{r['voice']} {r['wpm']} wpm{noise}"


def score_rows(rows: list[dict], cfg: Any) -> dict[str, Any]:
    """The numbers of `rows` under the decision configuration `cfg` (a SpeechConfig)."""
    cmd = [dict(r, band=band(r, cfg)) for r in rows if r["in_grammar"]]
    oog = [dict(r, band=band(r, cfg)) for r in rows if not r["in_grammar"]]

    def agg(sel: list[dict], osel: list[dict]) -> dict[str, Any]:
        n, m = max(len(sel), 1), max(len(osel), 1)
        words = sum(len(r["ref"].split()) for r in sel) or 1
        return {"n": len(sel), "accuracy": sum(r["transcript_ok"] and r["band"] != "reject" for r in sel) / n,
                "accepted_right": sum(r["transcript_ok"] and r["band"] == "accept" for r in sel) / n,
                "confirm": sum(r["band"] == "confirm" for r in sel) / n,
                "false_rejects": sum(r["band"] == "reject" for r in sel) / n,
                "rejected_right": sum(r["band"] == "reject" and r["transcript_ok"] for r in sel) / n,
                "wrong_sent": sum(r["band"] == "accept" and not r["transcript_ok"] for r in sel) / n,
                "transcripts_right": sum(r["transcript_ok"] for r in sel) / n,
                "wer": sum(r["edits"] for r in sel) / words,
                "oog_n": len(osel), "false_accepts": sum(r["band"] == "accept" for r in osel) / m,
                "oog_confirm": sum(r["band"] == "confirm" for r in osel) / m}

    lat = np.asarray([r["latency_s"] for r in cmd] or [0.0])
    cpu = np.asarray([r["features"].get("cpu_s", 0.0) for r in cmd] or [0.0])
    keys = list(dict.fromkeys(_cond_key(r) for r in cmd + oog))
    return {"overall": agg(cmd, oog),
            "per_condition": [dict(agg([r for r in cmd if _cond_key(r) == k], [r for r in oog if _cond_key(r) == k]),
                                   condition=k) for k in keys],
            "per_voice": [dict(agg([r for r in cmd if r["voice"] == v], [r for r in oog if r["voice"] == v]), voice=v)
                          for v in dict.fromkeys(r["voice"] for r in cmd + oog)],
            "latency_p50_s": float(np.median(lat)), "latency_p95_s": float(np.percentile(lat, 95)),
            "cpu_p50_s": float(np.median(cpu)), "cpu_p95_s": float(np.percentile(cpu, 95)),
            "audio_p50_s": float(np.median([r["features"].get("speech_frames", 0) / 100.0 for r in cmd] or [0.0]))}


def calibrate_rows(rows: list[dict], cfg: Any, **limits: float) -> dict:
    """Fit the decision on (tuning) rows: correctly transcribed commands against out-of-grammar speech and
    misrecognised commands that reached a whole sentence (`limits`: see decision.calibrate)."""
    from mapg_robot.console.speech.decision import calibrate

    usable = [r for r in rows if _decided(r)]
    good = [r["features"] for r in usable if r["transcript_ok"]]
    oog = [r["features"] for r in usable if not r["in_grammar"]]
    wrong = [r["features"] for r in usable if r["in_grammar"] and not r["transcript_ok"]]
    return calibrate(good, oog, wrong, base=cfg, **limits)


def bench_speech(cache: Path, half: str = "test", voices: list[str] | None = None, speeds: list[int] | None = None,
                 noise: list[tuple[str, float]] | None = None, per_condition: int | None = None,
                 calibrate: bool = False, rows_path: Path | None = None, config: Any = None,
                 on_row: Any = None, rescorer: Any = "auto") -> dict[str, Any]:
    """Decode one corpus half in the conditions (defaults: conditions.json) and score it with the
    configured decision; `calibrate`: also fit the decision on these rows (use the tune half).
    `rows_path`: a rows file (JSON lines) of an earlier run to score instead of decoding.
    `rescorer`: as PocketsphinxRecognizer's ("auto": Moonshine when installed; None: pocketsphinx alone)."""
    from mapg_robot.config.speech import SpeechConfig
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    cfg = config or SpeechConfig()
    corpus = load_corpus(half)
    cmd_conds, oog_conds = default_conditions()
    c = corpus_conditions()
    if voices or speeds or noise is not None:
        noise = [(n["kind"], n["snr_db"]) for n in c["noise"]] if noise is None else noise
        speeds = speeds or c["speeds_wpm"]
        mid = int(sorted(speeds)[len(speeds) // 2]) if speeds != c["speeds_wpm"] else c["noise"][0]["wpm"]
        cmd_conds = conditions(voices or c["voices"], speeds, noise, mid)
        oog_conds = [(k[0], mid, k[2], k[3]) for k in oog_conds if k[0] in (voices or c["voices"])]
    out: dict[str, Any] = {"half": half, "map": str(MAP)}
    if rows_path is not None and rows_path.is_file():
        rows = [json.loads(line) for line in rows_path.read_text().splitlines() if line.strip()]
    else:
        t0 = time.perf_counter()
        rec = PocketsphinxRecognizer(map_vocabulary(), cfg, rescorer=rescorer)
        out.update(grammar=rec.grammar.automaton.stats(), grammar_build_s=time.perf_counter() - t0, engine=rec.engine)
        rows = decode_rows(rec, corpus["commands"], cmd_conds, cache, corpus["out_of_grammar"], oog_conds,
                           per_condition, on_row)
    if calibrate:
        out["calibration"] = calibrate_rows(rows, cfg)
    out.update(decision={"weights": list(cfg.decision_weights), "accept_confidence": cfg.accept_confidence,
                         "reject_confidence": cfg.reject_confidence}, score=score_rows(rows, cfg), rows=rows)
    return out
