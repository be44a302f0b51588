"""Word automata (console/speech/fsa.py): tries with shared prefixes and weights, epsilon closure,
membership, sampling, and the FsgModel pocketsphinx decodes with (checked with pocketsphinx's own
FsgModel.accept)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mapg_robot.console.speech.fsa import Automaton


def _paths(a: Automaton, sentence: str) -> float:
    """Probability of a sentence (sum over its paths) by brute force over arcs and epsilons."""
    out: dict[int, list[tuple[int, str, float]]] = {}
    for s, d, w, p in a.arcs:
        out.setdefault(s, []).append((d, w, p))
    for s, d, p in a.eps:
        out.setdefault(s, []).append((d, "", p))
    ws = sentence.split()

    def walk(state: int, i: int) -> float:
        total = 1.0 if (state == a.final and i == len(ws)) else 0.0
        for d, w, p in out.get(state, ()):
            if not w:
                total += p * walk(d, i)
            elif i < len(ws) and ws[i] == w:
                total += p * walk(d, i + 1)
        return total

    return walk(a.start, 0)


def test_phrases_share_prefixes_and_split_their_probability():
    a = Automaton()
    end = a.state()
    phrases = ["to the left of", "to the right of", "to the left side of", "left of", "behind"]
    a.phrases(a.start, end, phrases, prob=0.5)
    a.finish(end)
    assert sum(1 for s, _, w, _ in a.arcs if s == a.start and w == "to") == 1   # one "to" arc, shared
    for p in phrases:
        assert a.accepts(p)
        assert math.isclose(_paths(a, p), 0.5 / len(phrases)), p
    assert not a.accepts("to the left") and not a.accepts("left")
    with pytest.raises(ValueError):
        a.phrases(a.start, end, [])


def test_a_phrase_that_is_a_prefix_of_another_ends_through_an_epsilon():
    a = Automaton()
    end = a.state()
    a.phrases(a.start, end, ["in front", "in front of"])
    a.finish(end)
    assert a.accepts("in front") and a.accepts("in front of")
    assert math.isclose(_paths(a, "in front"), 0.5) and math.isclose(_paths(a, "in front of"), 0.5)


def test_epsilon_closure_keeps_the_likeliest_chain():
    a = Automaton()
    s1, s2, s3 = a.state(), a.state(), a.state()
    a.skip(a.start, s1, 0.5)
    a.skip(s1, s2, 0.5)
    a.skip(a.start, s2, 0.1)          # worse than the chain 0.5 * 0.5
    a.skip(s2, s3, 0.8)
    c = a.epsilon_closure()
    assert math.isclose(c[(a.start, s2)], 0.25)
    assert math.isclose(c[(a.start, s3)], 0.2)
    assert math.isclose(c[(s1, s3)], 0.4)
    assert (s3, a.start) not in c


def test_sampling_yields_sentences_of_the_language():
    a = Automaton()
    v, t, end = a.state(), a.state(), a.state()
    a.phrases(a.start, v, ["go", "move"])
    a.skip(v, t, 0.5)
    a.word(v, t, "back", 0.5)
    a.phrases(t, end, ["to the bed", "to the sofa"])
    a.finish(end)
    s = a.sample(np.random.default_rng(0), 50)
    assert all(a.accepts(x) for x in s)
    assert len(set(s)) == 8                            # every sentence of this small language appears


def test_pocketsphinx_fsg_has_the_same_language():
    ps = pytest.importorskip("pocketsphinx")
    a = Automaton()
    s1, s2, s3, s4, f = (a.state() for _ in range(5))
    a.skip(a.start, s1, 0.8)
    a.word(a.start, s1, "please", 0.2)
    a.word(s1, s2, "go")
    a.skip(s2, s3, 0.5)
    a.word(s2, s3, "now", 0.5)
    a.skip(s3, s4, 0.9)
    a.word(s3, s4, "please", 0.1)
    a.skip(s4, f)
    a.finish(f)
    d = ps.Decoder(lm=None, loglevel="FATAL")
    fsg = a.to_fsg("t", d.get_logmath(), 6.5)
    for text in ("go", "please go", "go now", "please go now please", "now", "go go", "please", "go please now"):
        assert fsg.accept(text) == a.accepts(text), text
    assert a.accepts("go") and not a.accepts("now")


def test_the_command_grammar_and_its_fsg_agree(tmp_path):
    ps = pytest.importorskip("pocketsphinx")
    from mapg_robot.console.speech.grammar import build_grammar
    from mapg_robot.console.speech.pronounce import Pronouncer
    from mapg_robot.console.speech.vocabulary import builtin_vocabulary

    d = ps.Decoder(lm=None, loglevel="FATAL")
    g = build_grammar(builtin_vocabulary(), Pronouncer(d.lookup_word).phones)
    fsg = g.automaton.to_fsg("cmd", d.get_logmath(), 6.5)
    for s in g.automaton.sample(np.random.default_rng(1), 100):
        assert fsg.accept(s), s
    for s in ("go to the", "to the sofa", "where is", "go two meters"):
        assert not fsg.accept(s) and not g.accepts(s), s


def test_the_decoder_needs_the_epsilon_closure(tmp_path):
    """pocketsphinx's FSG search follows one null transition per word exit (a silence word between
    words can carry another): "go ... to the bed" has three epsilons in a row between "go" and "to",
    so it decodes with the closure and not without it."""
    ps = pytest.importorskip("pocketsphinx")
    from mapg_robot.bench.speech import synth
    from mapg_robot.console.speech.audio import decoder_input

    if __import__("shutil").which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make installs it)")
    a = Automaton()
    s1, s2, s3, s4, f = (a.state() for _ in range(5))
    a.phrases(a.start, s1, ["go", "move"])
    a.skip(s1, s2, 0.9)
    a.word(s1, s2, "please", 0.1)
    a.skip(s2, s3, 0.9)
    a.word(s2, s3, "now", 0.1)
    a.skip(s3, s4)
    a.phrases(s4, f, ["to the bed", "to the sofa"])
    a.finish(f)
    raw = decoder_input(synth("go to the bed", "en-us", 150, tmp_path))
    d = ps.Decoder(lm=None, loglevel="FATAL", bestpath=False)

    def decode(fsg) -> str | None:
        d.add_fsg("t", fsg)
        d.activate_search("t")
        d.start_utt()
        d.process_raw(raw, full_utt=True)
        d.end_utt()
        h = d.hyp()
        return h.hypstr if h is not None else None

    assert decode(a.to_fsg("t", d.get_logmath(), 6.5)) == "go to the bed"
    a.epsilon_closure = lambda: {(s, t): p for s, t, p in a.eps}       # the arcs as built, no closure
    assert decode(a.to_fsg("t", d.get_logmath(), 6.5)) is None
