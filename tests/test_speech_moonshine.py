"""The Moonshine grammar decoder: the constrained beam search (with a scripted model, no weights), the
tokenizer and the constant folding (with the moonshine-cpp wheel / onnx, skipped without), and the
recogniser on synthesised British and Caribbean voices (espeak-ng and the wheel)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mapg_robot.console.speech.constrained import GrammarTokens, constrained_decode
from mapg_robot.console.speech.fsa import Automaton
from mapg_robot.console.speech.moonshine_model import BOS, EOS


class _Tok:
    """Word -> token ids (a word of two tokens shares its first with a shorter word: bath / bathtub)."""

    ids = {b".": 90, b",": 91, b"?": 92}

    def __init__(self):
        self.words = {"go": (10,), "Go": (11,), "to": (12,), "the": (13,), "bath": (14,), "bathtub": (14, 15),
                      "bed": (16,), "three": (17,), "3": (18,), "meters": (19,), "what": (20,), "time": (21,)}
        self.names = {t[-1]: w for w, t in self.words.items()}

    def encode_word(self, w):   # other written forms ("metres", "Three"): a token of their own
        return self.words.setdefault(w, (40 + len(self.words),))

    def decode(self, ids):
        return " ".join(self.names.get(i, "?") for i in ids)


class _Model:
    """Puts probability 0.9 on the next token of `said` while a row's history follows it (the history
    rides in the cache, which the search reorders by row like a key/value cache)."""

    def __init__(self, said):
        self.said, self.tokenizer = list(said) + [EOS], _Tok()

    def empty_cache(self, batch):
        h = np.empty(batch, dtype=object)
        h[:] = [() for _ in range(batch)]
        return {"h": h}

    def step(self, tokens, enc, cache, first):
        hist = np.empty(len(tokens), dtype=object)
        hist[:] = [(h if first else h + (int(t[0]),)) for h, t in zip(cache["h"], tokens)]
        logp = np.full((len(tokens), 100), np.log(0.1 / 99))
        for i, h in enumerate(hist):
            if list(h) == self.said[:len(h)] and len(h) < len(self.said):
                logp[i, self.said[len(h)]] = np.log(0.9)
        return logp, {"h": hist}


def _grammar(*sentences):
    a = Automaton()
    end = a.state()
    a.phrases(a.start, end, sentences)
    return a.finish(end)


def _decode(said, *sentences):
    model = _Model(said)
    g = GrammarTokens(_grammar(*sentences), model.tokenizer)
    return constrained_decode(model, g, np.zeros((1, 4, 416), np.float32), beam=4, max_steps=12)


def test_the_search_follows_the_grammar_through_words_sharing_tokens():
    d = _decode([11, 12, 13, 14, 15], "go to the bath", "go to the bathtub", "go to the bed")
    assert d.sentences[0][0] == "go to the bathtub"   # "Go": the capitalised first word is a variant
    assert {s[0] for s in d.sentences} <= {"go to the bath", "go to the bathtub", "go to the bed"}
    d = _decode([10, 12, 13, 14], "go to the bath", "go to the bathtub", "go to the bed")
    assert d.sentences[0][0] == "go to the bath"


def test_written_variants_map_back_to_the_grammar_words():
    d = _decode([10, 18, 19, 90], "go three meters", "go to the bed")   # "go 3 meters."
    assert d.sentences[0][0] == "go three meters"


def test_speech_outside_the_grammar_still_ends_on_a_whole_sentence_and_scores_below_free_form():
    d = _decode([20, 21], "go to the bed", "go three meters")
    assert d.free_text == "what time"
    assert all(s[0] in ("go to the bed", "go three meters") for s in d.sentences)
    best = d.sentences[0]
    assert best[1] / best[2] < d.free_logprob / d.free_tokens - 1.0   # per token, far below its own reading
    d = _decode([10, 12], "go to the bed")                             # "go to" then the end token
    assert [s[0] for s in d.sentences] == ["go to the bed"]           # no sentence ends mid-grammar


def test_the_decision_reads_the_engine_s_own_statistics():
    from mapg_robot.config.speech import SpeechConfig
    from mapg_robot.console.speech import decision as dc

    cfg = SpeechConfig()
    sure = {"c_lp": -0.3, "gap": 0.0, "second": 20.0}
    lost = {"c_lp": -3.5, "gap": -3.0, "second": 0.2}
    assert dc.is_moonshine(sure) and not dc.is_moonshine({"margin": -3.0})
    assert dc.decide(sure, cfg).band == "accept" and dc.decide(lost, cfg).band == "reject"
    rng = np.random.default_rng(1)
    good = [{"c_lp": v, "gap": v / 2, "second": 10.0} for v in rng.normal(-0.6, 0.3, 80)]
    bad = [{"c_lp": v, "gap": v / 1.5, "second": 1.0} for v in rng.normal(-2.8, 0.5, 80)]
    c = dc.calibrate(good, bad, max_wrong_sent=0.0)
    assert c["features"] == list(dc.MOONSHINE_FEATURES) and len(c["decision_weights"]) == 4


# ------------------------------------------------------------------ with the moonshine-cpp wheel
def _needs_model():
    from mapg_robot.console.speech import moonshine

    if not moonshine.available():
        pytest.skip("moonshine-cpp / onnxruntime not installed")
    pytest.importorskip("onnx")


def test_the_tokenizer_is_sentencepiece_bpe_on_the_shipped_vocabulary():
    _needs_model()
    from mapg_robot.console.speech.moonshine_model import Tokenizer, bundled_model_dir

    tok = Tokenizer(bundled_model_dir() / "tokenizer.bin")
    # the ids the reference tokenizer (tokenizer.json of the Moonshine models, HF tokenizers) gives
    assert tok.encode("go to the left of the couch") == (748, 304, 278, 2175, 310, 278, 274, 3222)
    assert tok.decode(tok.encode("Go 3 metres to the nightstand's left.")) == "Go 3 metres to the nightstand's left."
    assert BOS == 1 and EOS == 2 and tok.pieces[BOS] == b"<s>" and tok.pieces[EOS] == b"</s>"


def test_folding_the_dequantisation_keeps_the_outputs():
    onnx = pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    from onnx import TensorProto, helper, numpy_helper

    from mapg_robot.console.speech.moonshine_model import _fold_constants

    rng = np.random.default_rng(0)
    q = rng.integers(-128, 127, (4, 3)).astype(np.int8)
    inits = [numpy_helper.from_array(q, "q"), numpy_helper.from_array(np.array([0.02], np.float32), "s"),
             numpy_helper.from_array(np.array([0.5], np.float32), "z")]
    nodes = [helper.make_node("Cast", ["q"], ["c"], to=TensorProto.FLOAT), helper.make_node("Mul", ["c", "s"], ["m"]),
             helper.make_node("Add", ["m", "z"], ["w"]), helper.make_node("MatMul", ["x", "w"], ["y"])]
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info("x", TensorProto.FLOAT, [2, 4])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, [2, 3])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    x = rng.normal(size=(2, 4)).astype(np.float32)
    before = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"]).run(None, {"x": x})[0]
    _fold_constants(model.graph, numpy_helper, onnx)
    assert [n.op_type for n in model.graph.node] == ["MatMul"]
    assert [i.name for i in model.graph.initializer] == ["w"]
    after = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"]).run(None, {"x": x})[0]
    np.testing.assert_allclose(after, before, rtol=1e-6)
    np.testing.assert_allclose(after, x @ (q.astype(np.float32) * 0.02 + 0.5), rtol=1e-5)


@pytest.fixture(scope="module")
def moonshine_recognizer():
    _needs_model()
    from mapg_robot.bench.speech import map_vocabulary
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    return PocketsphinxRecognizer(map_vocabulary())


@pytest.fixture(scope="module")
def wav_cache(tmp_path_factory):
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make installs it)")
    return tmp_path_factory.mktemp("moonshine_wavs")


def test_british_and_caribbean_voices_are_heard(moonshine_recognizer, wav_cache):
    """Tuning-half commands pocketsphinx alone got wrong in these voices (issue 15 item 5)."""
    from mapg_robot.bench.speech import synth

    rec = moonshine_recognizer
    assert rec.engine == "pocketsphinx+moonshine"
    said = [("go three meters from the sideboard", "en-029"), ("where is the mirror", "en-029"),
            ("stop half a meter behind the nightstand", "en-gb-scotland"), ("navigate to the office", "en-gb-scotland")]
    got = [rec.recognize(synth(text, voice, 160, wav_cache)) for text, voice in said]
    for (text, voice), r in zip(said, got):
        print(voice, text, "->", r.text, r.decision, round(r.confidence, 3), r.extras)
    assert sum(r.text == text and r.accepted for (text, _), r in zip(said, got)) >= 3
    assert all(r.engine == "pocketsphinx+moonshine" for r in got)


def test_moonshine_rejects_what_is_not_a_command(moonshine_recognizer, wav_cache):
    from mapg_robot.bench.speech import synth

    r = moonshine_recognizer.recognize(synth("I think we should order pizza tonight", "en-gb", 160, wav_cache))
    print(r)
    assert not r.accepted and r.decision == "reject"
    assert not moonshine_recognizer.recognize(np.zeros(32000, np.int16)).accepted   # silence: the VAD's


def test_speech_moonshine_false_keeps_pocketsphinx_alone():
    """`speech.moonshine: false` (a robot short of memory): the recogniser never loads the Moonshine decoder."""
    from mapg_robot.config.speech import SpeechConfig
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    rec = PocketsphinxRecognizer(None, SpeechConfig(moonshine=False))
    assert rec.rescorer is None and rec.engine == "pocketsphinx"
