"""Offline command recognition with pocketsphinx against a grammar of the current map.

    rec = PocketsphinxRecognizer()                 # built-in vocabulary (no map yet)
    rec.set_scene_graph(graph)                     # map changed: grammar for its labels (cached)
    r = rec.recognize(load_audio("cmd.wav"))       # Recognition(text, confidence, accepted, ...)

Out-of-grammar speech is rejected three ways: the FSG search reaches no final state (no
hypothesis); the hypothesis is not a whole sentence of the grammar (`JsgfLanguage.accepts`:
pocketsphinx returns the best partial path when the right one was pruned); or the grammar
decode's log score per 10 ms frame is more than `SpeechConfig.reject_margin` below that of an
unconstrained phone loop (allphone search) over the same audio. Silence and faint noise are
caught first by pocketsphinx's VAD.
Models: the en-us acoustic model and CMUdict shipped in the pocketsphinx wheel.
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
from mapg_robot.console.speech.grammar import Grammar, build_grammar
from mapg_robot.console.speech.jsgf import JsgfLanguage
from mapg_robot.console.speech.pronounce import Pronouncer
from mapg_robot.console.speech.types import Recognition
from mapg_robot.console.speech.vocabulary import Vocabulary, builtin_vocabulary, from_scene_graph

if TYPE_CHECKING:
    from mapg_robot.scenegraph.model import SceneGraph

log = logging.getLogger(__name__)
_PHONE_LOOP = "_phone_loop"
_FILLERS = {"<s>", "</s>", "<sil>", "[NOISE]", "(NULL)"}


def margin_confidence(margin: float, cfg: SpeechConfig) -> float:
    """Logistic map of the margin: 0.5 at `reject_margin`, 0.9 at `confident_margin`."""
    span = max(cfg.confident_margin - cfg.reject_margin, 1e-6)
    k = math.log(9.0) / span
    return 1.0 / (1.0 + math.exp(-k * (margin - cfg.reject_margin)))


class PocketsphinxRecognizer:
    """`SpeechRecognizer` over pocketsphinx. Thread-safe (one decode at a time)."""

    engine = "pocketsphinx"

    def __init__(self, vocabulary: Vocabulary | None = None, config: SpeechConfig | None = None):
        import pocketsphinx as ps

        self.config = config or SpeechConfig()
        self._dec = ps.Decoder(lm=None, loglevel="FATAL")
        self._dec.add_allphone_file(_PHONE_LOOP, None)
        self._logmath = self._dec.get_logmath()
        self._vad = ps.Vad(self.config.vad_mode, 16000, 0.03)
        self._pron = Pronouncer(self._dec.lookup_word)
        self._added: set[str] = set()
        self._grammars: OrderedDict[tuple, tuple[str, Grammar]] = OrderedDict()
        self._languages: dict[str, JsgfLanguage] = {}
        self._lock = threading.Lock()
        self._n = 0
        self.vocabulary = builtin_vocabulary() if vocabulary is None else vocabulary
        self.grammar = self._activate(self.vocabulary)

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
        grammar = build_grammar(vocab, self._pron.speakable)
        new = {w: ph for w, ph in self._pron.added.items() if w not in self._added and w in grammar.words}
        for i, (w, ph) in enumerate(sorted(new.items())):
            self._dec.add_word(w, ph, update=i == len(new) - 1)
        self._added |= set(new)
        if grammar.skipped:
            log.warning("speech grammar: left out %s (no pronunciation, or not read as an object); type these",
                        ", ".join(repr(s) for s in grammar.skipped))
        self._n += 1
        name = f"cmd{self._n}"
        self._dec.add_jsgf_string(name, grammar.jsgf)
        self._languages[name] = JsgfLanguage(grammar.jsgf)
        self._grammars[key] = (name, grammar)
        while len(self._grammars) > self.config.grammar_cache:
            _, (old_name, _) = self._grammars.popitem(last=False)
            self._dec.remove_search(old_name)
            self._languages.pop(old_name, None)
        log.info("speech grammar for %d phrases (%s) built in %.2f s", len(vocab.objects), vocab.source,
                 time.perf_counter() - t0)
        return grammar

    # ------------------------------------------------------------------ decoding
    def _decode(self, search: str, pcm: bytes, nbest: int = 0) -> tuple[str | None, int, list[str]]:
        d = self._dec
        d.activate_search(search)
        d.start_utt()
        d.process_raw(pcm, full_utt=True)
        d.end_utt()
        hyp = d.hyp()
        if hyp is None:
            return None, 0, []
        alts: list[str] = []
        if nbest:
            for h in d.nbest():
                if h is None or not h.hypstr:   # the n-best walk yields empty entries on some lattices
                    continue
                text = " ".join(w for w in h.hypstr.split() if w not in _FILLERS)
                if text and text not in alts:
                    alts.append(text)
                if len(alts) > nbest:
                    break
        return hyp.hypstr, self._logmath.log(hyp.best_score), alts

    def speech_seconds(self, pcm16k: np.ndarray) -> float:
        """Seconds of audio the VAD calls speech."""
        n = self._vad.frame_bytes // 2
        frames = len(pcm16k) // n
        voiced = sum(self._vad.is_speech(pcm16k[i * n:(i + 1) * n].tobytes()) for i in range(frames))
        return voiced * self._vad.frame_length

    def recognize(self, pcm16k: np.ndarray) -> Recognition:
        """(N,) int16 16 kHz mono -> Recognition; `accepted` False with a reason for silence,
        noise and speech outside the command grammar."""
        t0 = time.perf_counter()
        pcm = np.ascontiguousarray(np.asarray(pcm16k).reshape(-1), dtype=np.int16)
        cfg = self.config

        def reject(reason: str, text: str = "", score: float | None = None, alts: tuple[str, ...] = (),
                   conf: float = 0.0) -> Recognition:
            return Recognition(text, conf, False, alts, time.perf_counter() - t0, reason, self.engine, score)

        if pcm.size < 1600:
            return reject("the recording is shorter than 0.1 s; please repeat")
        with self._lock:
            voiced = self.speech_seconds(pcm)
            if voiced < cfg.min_speech_s:
                return reject("no speech was heard; please repeat")
            name = self._grammars[self.vocabulary.key][0]
            hyp, g_score, alts = self._decode(name, pcm.tobytes(), cfg.n_alternatives)
            _, p_score, _ = self._decode(_PHONE_LOOP, pcm.tobytes())
            frames = max(self._dec.n_frames(), 1)
        text = " ".join(w for w in (hyp or "").split() if w not in _FILLERS)
        if not text:
            return reject("that did not sound like a robot command; please repeat")
        margin = (g_score - p_score) / frames / 1000.0
        conf = margin_confidence(margin, cfg)
        others = tuple(a for a in alts if a != text and self._languages[name].accepts(a))[:cfg.n_alternatives]
        if not self._languages[name].accepts(text):   # the search ended inside a sentence (pruned paths)
            return reject(f"only part of a command was understood ('{text}'); please repeat", text, margin,
                          others, conf)
        if margin < cfg.reject_margin:
            return reject(f"that did not sound like a robot command (closest: '{text}'); please repeat",
                          text, margin, others, conf)
        return Recognition(text, conf, True, others, time.perf_counter() - t0, "", self.engine, margin,
                           {"speech_s": voiced, "frames": float(frames)})

    def info(self) -> dict[str, Any]:
        return {"engine": self.engine, "vocabulary": self.vocabulary.source, "objects": len(self.vocabulary.objects),
                "skipped": list(self.grammar.skipped)}
