"""Offline command recognition with pocketsphinx against a grammar of the current map.

    rec = PocketsphinxRecognizer()                 # built-in vocabulary (no map yet)
    rec.set_scene_graph(graph)                     # map changed: grammar for its labels (cached)
    r = rec.recognize(load_audio("cmd.wav"))       # Recognition(text, confidence, accepted, ...)

The grammar is a word automaton (`grammar.py`) handed to pocketsphinx as an FsgModel built arc
by arc, with its epsilon closure (`fsa.py`). Decoding: Viterbi over the FSG (no lattice best
path: on this grammar it returned partial sentences), wide beams (the automaton is small, so
a decode still takes a fraction of real time).

Out-of-grammar speech is rejected three ways: the FSG search reaches no final state (no
hypothesis); the hypothesis is not a whole sentence of the grammar (pocketsphinx returns the best
partial path when the right one was pruned); or the decision (`decision.py`) puts it in the reject
band. The decision reads `margin` = (grammar path log score, acoustic + grammar prior, minus an
unconstrained phone loop's acoustic log score over the same frames) per speech frame, the worst
word's margin and the phone loop's own score per frame (how well the model fits this voice at all,
which normalises the margin per utterance: a single margin threshold rejected exact transcripts of
espeak-ng's default British voice), and answers accept, confirm ("did you say ...?") or reject.
Silence and faint noise are caught first by
pocketsphinx's VAD. Models: the en-us acoustic model and CMUdict shipped in the pocketsphinx wheel.

With the moonshine-cpp wheel (and onnxruntime) installed, the grammar is decoded by Moonshine base
instead (`moonshine.py`: English-only, far better on British and Caribbean voices); pocketsphinx
then only detects speech and builds the grammar (its dictionary decides which labels can be said;
adding its own sentence as a candidate fixed none of Moonshine's errors on the tuning half and
cost 0.35 s), and the decision reads Moonshine's statistics (engine "pocketsphinx+moonshine");
the confirm band's `alternatives` are the beam's runners-up. `rescorer=None` keeps pocketsphinx alone.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import OrderedDict
from typing import TYPE_CHECKING, Any

import numpy as np

from mapg_robot.config.speech import SpeechConfig
from mapg_robot.console.speech.audio import decoder_input
from mapg_robot.console.speech.decision import decide
from mapg_robot.console.speech.grammar import Grammar, build_grammar
from mapg_robot.console.speech.pronounce import Pronouncer
from mapg_robot.console.speech.types import Recognition
from mapg_robot.console.speech.vocabulary import Vocabulary, builtin_vocabulary, from_scene_graph

if TYPE_CHECKING:
    from mapg_robot.scenegraph.model import SceneGraph

log = logging.getLogger(__name__)
_PHONE_LOOP = "_phone_loop"
_NON_WORDS = {"<s>", "</s>", "<sil>", "(NULL)", "SIL"}
#: Search beams (pocketsphinx defaults 1e-48 / 7e-29 / 1e-48 lost the right path on the full grammar).
BEAMS = {"beam": 1e-60, "wbeam": 1e-40, "pbeam": 1e-60}
#: n-best entries examined for `alternatives` (the n-best walk repeats sentences with other silences).
NBEST_SCAN = 15


def _ln(p: float) -> float:
    """The Python API reports scores as probabilities (exp of the log score): back to the log."""
    return math.log(p) if p > 0 else -1e30


def _features(words: list, gains: list[float], phone: np.ndarray, margin: float, speech: int) -> dict[str, float]:
    """Per-utterance statistics of the grammar path against the phone loop (log units x 1000 per frame):
    `margin` overall, `word_min` the worst word (words of 3+ frames), `phone_af` the phone loop's own
    acoustic score per frame over the same frames (how well the acoustic model fits this voice and
    channel at all), `speech_frames`."""
    per_word = [1000.0 * g / (s.end_frame - s.start_frame + 1) for s, g in zip(words, gains)
                if s.end_frame - s.start_frame + 1 >= 3]
    loop = sum(float(phone[s.start_frame:s.end_frame + 1].sum()) for s in words)
    return {"margin": margin, "word_min": float(min(per_word)) if per_word else margin,
            "phone_af": 1000.0 * loop / max(speech, 1), "speech_frames": float(speech), "words": float(len(words))}


def _default_rescorer() -> Any:
    """The Moonshine grammar decoder when its wheel is installed and loads, else None."""
    from mapg_robot.console.speech import moonshine

    if not moonshine.available():
        return None
    try:
        return moonshine.MoonshineGrammarDecoder()
    except Exception as e:   # a broken install must not take the pocketsphinx path down with it
        log.warning("speech: the Moonshine decoder did not load (%s); pocketsphinx alone", e)
        return None


def _is_word(w: str) -> bool:
    return w not in _NON_WORDS and not w.startswith("[") and not w.startswith("+")


class PocketsphinxRecognizer:
    """`SpeechRecognizer` over pocketsphinx. Thread-safe (one decode at a time)."""

    engine = "pocketsphinx"

    def __init__(self, vocabulary: Vocabulary | None = None, config: SpeechConfig | None = None,
                 rescorer: Any = "auto"):
        """`rescorer`: "auto" (Moonshine when installed and `config.moonshine`), None (pocketsphinx alone), or a decoder with
        `decode(pcm, grammar) -> (text, statistics, alternatives)` (moonshine.MoonshineGrammarDecoder)."""
        import pocketsphinx as ps

        self.config = config or SpeechConfig()
        self._dec = ps.Decoder(lm=None, loglevel="FATAL", bestpath=False, **BEAMS)
        self._dec.add_allphone_file(_PHONE_LOOP, None)
        self._logmath = self._dec.get_logmath()
        self._vad = ps.Vad(self.config.vad_mode, 16000, 0.03)
        self._pron = Pronouncer(self._dec.lookup_word)
        self._added: set[str] = set()
        self._grammars: OrderedDict[tuple, tuple[str, Grammar]] = OrderedDict()
        self._lock = threading.Lock()
        self._n = 0
        self.vocabulary = builtin_vocabulary() if vocabulary is None else vocabulary
        self.grammar = self._activate(self.vocabulary)
        if rescorer == "auto":
            rescorer = _default_rescorer() if self.config.moonshine else None
        self.rescorer = rescorer
        if self.rescorer is not None:
            self.engine = f"pocketsphinx+{getattr(self.rescorer, 'engine', 'rescorer')}"

    # ------------------------------------------------------------------ grammar
    def set_vocabulary(self, vocab: Vocabulary) -> Grammar:
        """Use the grammar of `vocab` (built once per label set, then cached)."""
        with self._lock:
            self.vocabulary = vocab
            self.grammar = self._activate(vocab)
            return self.grammar

    def set_scene_graph(self, graph: "SceneGraph") -> Grammar:
        """The map changed: recognise its labels, synonyms, attributes and rooms."""
        return self.set_vocabulary(from_scene_graph(graph))

    def _activate(self, vocab: Vocabulary) -> Grammar:
        key = vocab.key
        if key in self._grammars:
            self._grammars.move_to_end(key)
            return self._grammars[key][1]
        t0 = time.perf_counter()
        grammar = build_grammar(vocab, self._pron.phones)
        new = {w: ph for w, ph in self._pron.added.items() if w not in self._added and w in grammar.words}
        for i, (w, ph) in enumerate(sorted(new.items())):
            self._dec.add_word(w, ph, update=i == len(new) - 1)
        self._added |= set(new)
        if grammar.skipped:
            log.warning("speech grammar: left out %s (no pronunciation, or not read as an object); type these",
                        ", ".join(repr(s) for s in grammar.skipped))
        self._n += 1
        name = f"cmd{self._n}"
        self._dec.add_fsg(name, grammar.automaton.to_fsg(name, self._logmath, float(self._dec.config["lw"])))
        self._grammars[key] = (name, grammar)
        while len(self._grammars) > self.config.grammar_cache:
            _, (old_name, _) = self._grammars.popitem(last=False)
            self._dec.remove_search(old_name)
        log.info("speech grammar for %d phrases (%s): %s, built in %.2f s", len(vocab.objects), vocab.source,
                 grammar.automaton.stats(), time.perf_counter() - t0)
        return grammar

    # ------------------------------------------------------------------ decoding
    def _run(self, search: str, pcm: bytes) -> Any:
        d = self._dec
        d.activate_search(search)
        d.start_utt()
        d.process_raw(pcm, full_utt=True)
        d.end_utt()
        return d.hyp()

    def _phone_frames(self, pcm: bytes) -> np.ndarray:
        """Per-frame acoustic log score of the free phone loop (each phone's score spread over its frames)."""
        self._run(_PHONE_LOOP, pcm)
        frames = np.zeros(self._dec.n_frames() + 1)
        for s in self._dec.seg():
            if s.start_frame >= 0 and s.end_frame >= s.start_frame:
                frames[s.start_frame:s.end_frame + 1] = _ln(s.ascore) / (s.end_frame - s.start_frame + 1)
        return frames

    def _alternatives(self, text: str, grammar: Grammar) -> tuple[str, ...]:
        alts: list[str] = []
        for i, h in enumerate(self._dec.nbest()):
            if i >= NBEST_SCAN or len(alts) >= self.config.n_alternatives:
                break
            if h is None or not h.hypstr:   # the n-best walk yields empty entries on some lattices
                continue
            alt = " ".join(w for w in h.hypstr.split() if _is_word(w))
            if alt and alt != text and alt not in alts and grammar.accepts(alt):
                alts.append(alt)
        return tuple(alts)

    def speech_seconds(self, pcm16k: np.ndarray) -> float:
        """Seconds of audio the VAD calls speech."""
        n = self._vad.frame_bytes // 2
        frames = len(pcm16k) // n
        voiced = sum(self._vad.is_speech(pcm16k[i * n:(i + 1) * n].tobytes()) for i in range(frames))
        return voiced * self._vad.frame_length

    def recognize(self, pcm16k: np.ndarray) -> Recognition:
        """(N,) int16 16 kHz mono -> Recognition; `accepted` False with a reason for silence,
        noise and speech outside the command grammar."""
        t0, c0 = time.perf_counter(), time.process_time()
        pcm = np.ascontiguousarray(np.asarray(pcm16k).reshape(-1), dtype=np.int16)
        cfg = self.config

        feats: dict[str, float] = {}

        def reject(reason: str, text: str = "", score: float | None = None, alts: tuple[str, ...] = (),
                   conf: float = 0.0) -> Recognition:
            return Recognition(text, conf, False, alts, time.perf_counter() - t0, reason, self.engine, score,
                               dict(feats, cpu_s=time.process_time() - c0))

        if pcm.size < 1600:
            return reject("the recording is shorter than 0.1 s; please repeat")
        with self._lock:
            voiced = self.speech_seconds(pcm)
            if voiced < cfg.min_speech_s:
                return reject("no speech was heard; please repeat")
            name, grammar = self._grammars[self.vocabulary.key]
            if self.rescorer is not None:
                return self._rescored(pcm, grammar, voiced, t0, c0)
            raw = decoder_input(pcm)
            phone = self._phone_frames(raw)
            hyp = self._run(name, raw)
            words = [s for s in self._dec.seg() if s.start_frame >= 0 and _is_word(s.word)] if hyp is not None else []
            text = " ".join(s.word.split("(")[0] for s in words)     # "to(3)": an alternative pronunciation
            speech = sum(s.end_frame - s.start_frame + 1 for s in words)
            gains = [_ln(s.ascore) + _ln(s.lscore) - phone[s.start_frame:s.end_frame + 1].sum() for s in words]
            margin = float(1000.0 * sum(gains) / max(speech, 1))
            feats = _features(words, gains, phone, margin, speech)
            whole = bool(text) and grammar.accepts(text)
            verdict = decide(feats, cfg) if whole else None
            ok = verdict is not None and verdict.band != "reject"
            # the n-best walk costs 0.6-1.5 s CPU: only where it helps, in the confirm band, when asked for
            alts = self._alternatives(text, grammar) if ok and verdict.band == "confirm" and cfg.n_alternatives else ()
        if not text:
            return reject("that did not sound like a robot command; please repeat")
        if verdict is None:   # the search ended inside a sentence (pruned paths)
            return reject(f"only part of a command was understood ('{text}'); please repeat", text, margin)
        if not ok:
            return reject(f"that did not sound like a robot command (closest: '{text}'); please repeat",
                          text, margin, (), verdict.confidence)
        reason = f"not sure: did you say '{text}'?" if verdict.band == "confirm" else ""
        return Recognition(text, verdict.confidence, True, alts, time.perf_counter() - t0, reason, self.engine,
                           margin, dict(feats, speech_s=voiced, cpu_s=time.process_time() - c0), verdict.band)

    def _rescored(self, pcm: np.ndarray, grammar: Grammar, voiced: float, t0: float, c0: float) -> Recognition:
        """The grammar decoded by the rescorer (Moonshine) and its decision."""
        text, feats, alts = self.rescorer.decode(pcm, grammar)
        feats = dict(feats, speech_s=voiced, speech_frames=100.0 * voiced)

        def done(accepted: bool, reason: str, conf: float, band: str) -> Recognition:
            return Recognition(text, conf, accepted, alts if band == "confirm" else (), time.perf_counter() - t0,
                               reason, self.engine, feats.get("c_lp"), dict(feats, cpu_s=time.process_time() - c0),
                               band)

        if not text or not grammar.accepts(text):
            text = ""
            return done(False, "that did not sound like a robot command; please repeat", 0.0, "reject")
        verdict = decide(feats, self.config)
        if verdict.band == "reject":
            return done(False, f"that did not sound like a robot command (closest: '{text}'); please repeat",
                        verdict.confidence, "reject")
        reason = f"not sure: did you say '{text}'?" if verdict.band == "confirm" else ""
        return done(True, reason, verdict.confidence, verdict.band)

    def info(self) -> dict[str, Any]:
        return {"engine": self.engine, "vocabulary": self.vocabulary.source, "objects": len(self.vocabulary.objects),
                "skipped": list(self.grammar.skipped), "grammar": self.grammar.automaton.stats()}
