"""Speech commands: vocabulary, pronunciations, the spoken phrase lists, the command automaton, audio,
and pocketsphinx on WAVs synthesised with espeak-ng (a fast subset here; the full synthesised set
is tests/test_speech_synthesised.py, marked slow)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from mapg_robot.bench.speech import decode_rows, load_corpus, map_vocabulary, score_rows, synth
from mapg_robot.console.speech.audio import NOISE_FLOOR, PAD_S, AudioError, decoder_input, load_audio, to_pcm16k
from mapg_robot.console.speech.grammar import build_grammar
from mapg_robot.console.speech.pronounce import Pronouncer, possessive_phones
from mapg_robot.console.speech.spoken import SLOTS, lexicon_phrases
from mapg_robot.console.speech.vocabulary import builtin_vocabulary, spoken_phrase


@pytest.fixture(scope="module")
def decoder():
    ps = pytest.importorskip("pocketsphinx")
    return ps.Decoder(lm=None, loglevel="FATAL")


@pytest.fixture(scope="module")
def map_vocab():
    return map_vocabulary()


@pytest.fixture(scope="module")
def grammar(decoder, map_vocab):
    return build_grammar(map_vocab, Pronouncer(decoder.lookup_word).phones)


def test_spoken_phrases_spell_digits_and_split_separators():
    assert spoken_phrase("2 seater sofa") == "two seater sofa"
    assert spoken_phrase("L-shaped_sofa") == "l shaped sofa"
    assert spoken_phrase("table 23") == "table twenty three"
    assert spoken_phrase("  ") == ""


def test_builtin_vocabulary_is_the_simulator_catalogue():
    from mapg_robot.sim.catalog import CATALOG

    v = builtin_vocabulary()
    assert {spoken_phrase(c.label) for c in CATALOG} <= v.objects
    assert "refrigerator" in v.objects and "kitchen" in v.rooms and "dark grey" in v.attributes


def test_map_vocabulary_has_labels_synonyms_attributes_rooms(map_vocab):
    assert {"fridge", "refrigerator", "two seater sofa", "trash can"} <= map_vocab.objects
    assert {"white", "dark green"} <= map_vocab.attributes
    assert {"living room", "kitchen", "office"} <= map_vocab.rooms
    assert map_vocab.source == "map" and "fridge" in map_vocab.completions


def test_missing_words_are_spelled_from_known_words(decoder):
    pr = Pronouncer(decoder.lookup_word)
    assert pr.phones("fridge") == decoder.lookup_word("fridge")
    assert pr.phones("footstool") == f"{decoder.lookup_word('foot')} {decoder.lookup_word('stool')}"
    assert pr.phones("sideboard") == f"{decoder.lookup_word('side')} {decoder.lookup_word('board')}"
    assert pr.phones("xqzzvtk") is None
    assert possessive_phones("S OW F AH") == "S OW F AH Z"
    assert possessive_phones("F R IH JH") == "F R IH JH IH Z"
    assert possessive_phones("D EH S K") == "D EH S K S"
    assert pr.phones("sofa's") == "S OW F AH Z" and "sofa's" in pr.added


def test_every_spoken_phrase_is_read_by_the_orchestrator_lexicon():
    """The spoken lists are subsets of the lexicon: a phrase the lexicon does not read would be dropped."""
    import mapg_robot.console.speech.spoken as sp

    lists = {"predicate": sp.PREDICATES, "between": sp.BETWEEN, "bare": sp.BARE, "hedge": sp.HEDGES,
             "frame_cue": sp.FRAME_CUES, "unit_singular": sp.UNITS_SINGULAR, "unit_plural": sp.UNITS_PLURAL,
             "modifier": sp.MODIFIERS, "possessive_dir": sp.POSSESSIVE_DIRS, "preamble": sp.PREAMBLES}
    for slot, phrases in lists.items():
        assert lexicon_phrases(slot) == list(phrases), slot
    assert all(lexicon_phrases(s) for s in SLOTS)
    design_notes = {"left of", "right of", "in front of", "behind", "above", "below", "on", "near", "towards",
                    "north of", "south of", "east of", "west of", "in", "closest to", "farthest from", "next to",
                    "beside", "by", "on top of", "under", "beneath", "away from"}
    assert design_notes <= set(lexicon_phrases("predicate"))


def test_the_grammar_is_a_compact_automaton_of_orchestrator_commands(grammar):
    """Sampled sentences parse; the test and calibration commands are in; other speech is out."""
    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError

    stats = grammar.automaton.stats()
    assert stats["word_arcs"] < 4000 and stats["states"] < 1000, stats
    orch = Orchestrator()
    sentences = grammar.automaton.sample(np.random.default_rng(3), 400)
    failures = []
    for s in sentences:
        try:
            orch.parse(s)
        except ParseError as e:
            failures.append((s, str(e)))
    assert len(failures) <= 0.01 * len(sentences), failures[:10]
    tune, test = load_corpus("tune"), load_corpus("test")
    for c in tune["commands"] + test["commands"]:
        assert grammar.accepts(c), c
    for s in (["go two meters to the right of the", "go to the fridge fridge", "go two meter to the bed"]
              + tune["out_of_grammar"] + test["out_of_grammar"]):
        assert not grammar.accepts(s.lower()), s
    assert "wc" in grammar.skipped                # no dictionary entry and no spelling from known words
    assert grammar.accepts("go to the bookshelf") and not grammar.accepts("go to the book shelf")   # homophones once


def test_a_vocabulary_without_pronounceable_labels_is_one_sentence(decoder):
    from mapg_robot.console.speech.vocabulary import Vocabulary
    from mapg_robot.errors import MapgError

    with pytest.raises(MapgError, match="no object label of the map vocabulary can be pronounced"):
        build_grammar(Vocabulary(frozenset({"xqzzvtk"}), source="map"), Pronouncer(decoder.lookup_word).phones)


def test_numbers_and_units_agree(grammar):
    for ok in ("go one meter behind the bed", "go a foot behind the bed", "go half a meter behind the bed",
               "go one and a half meters behind the bed", "go ninety nine centimeters behind the bed",
               "go zero point five meters behind the bed", "go two point five feet behind the bed",
               "go about three yards behind the bed", "go a couple of meters behind the bed",
               "go twenty inches or so behind the bed"):
        assert grammar.accepts(ok), ok
    for bad in ("go one meters behind the bed", "go two meter behind the bed", "go a meters behind the bed"):
        assert not grammar.accepts(bad), bad


def test_audio_is_resampled_to_16k_mono_int16(tmp_path):
    import soundfile as sf

    t = np.arange(44100) / 44100.0
    stereo = np.stack([np.sin(2 * np.pi * 440 * t), np.sin(2 * np.pi * 440 * t)], axis=1) * 0.5
    sf.write(tmp_path / "a.flac", stereo, 44100)
    pcm = load_audio(tmp_path / "a.flac")
    assert pcm.dtype == np.int16 and pcm.shape == (16000,)
    assert abs(np.abs(pcm).max() - 16384) < 400
    assert to_pcm16k(np.zeros(800, np.int16), 8000).shape == (1600,)
    with pytest.raises(AudioError):
        load_audio(tmp_path / "missing.wav")
    (tmp_path / "bad.wav").write_bytes(b"RIFF0000WAVEjunk")
    with pytest.raises(AudioError):
        load_audio(tmp_path / "bad.wav")


def test_decoder_input_pads_and_adds_a_noise_floor_deterministically():
    pcm = np.zeros(16000, np.int16)
    raw = decoder_input(pcm)
    x = np.frombuffer(raw, dtype="<i2")
    assert x.size == 16000 + 2 * int(PAD_S * 16000)
    assert 0.7 * NOISE_FLOOR < x.std() < 1.3 * NOISE_FLOOR   # digital silence gets a floor
    assert raw == decoder_input(pcm)


# ------------------------------------------------------------------------ synthesised speech
@pytest.fixture(scope="module")
def wav_cache(tmp_path_factory):
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make installs it)")
    return tmp_path_factory.mktemp("speech_wavs")


@pytest.fixture(scope="module")
def recognizer(map_vocab):
    """pocketsphinx alone (the Moonshine grammar decoder, when installed, is tests/test_speech_moonshine.py's)."""
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    rec = PocketsphinxRecognizer(map_vocab, rescorer=None)
    assert rec.engine == "pocketsphinx"
    return rec


def test_silence_and_noise_are_rejected(recognizer):
    rng = np.random.default_rng(5)
    silence = recognizer.recognize(np.zeros(32000, np.int16))
    assert not silence.accepted and "no speech" in silence.reason
    quiet = recognizer.recognize(rng.normal(0, 30, 32000).astype(np.int16))
    assert not quiet.accepted
    assert not recognizer.recognize(np.zeros(100, np.int16)).accepted


def test_synthesised_commands_subset(recognizer, wav_cache):
    """make test: 4 held-out commands in two voices (3 must be right) and 2 non-commands (both rejected)."""
    cmds, oog = load_corpus("test")["commands"], load_corpus("test")["out_of_grammar"]
    rows = decode_rows(recognizer, cmds[1:3], [("en-us", 140, None, None)], wav_cache, oog[:2],
                       [("en-us", 160, None, None)])
    rows += decode_rows(recognizer, cmds[3:5], [("en-us+f2", 190, None, None)], wav_cache)
    sc = score_rows(rows, recognizer.config)["overall"]
    for r in rows:
        print("  ", r["voice"], r["wpm"], r["ref"], "->", r["text"], {k: round(v, 2) for k, v in r["features"].items()})
    assert sc["accuracy"] * sc["n"] >= 3, sc
    assert sc["false_accepts"] == 0 and sc["oog_confirm"] == 0, sc


def test_default_espeak_voice_command_is_never_rejected(recognizer, wav_cache):
    """Issue 15: espeak-ng's default voice (en-gb) said "go two meters to the right of the fridge", the
    transcript was exact and the margin threshold still rejected it."""
    ref = "go two meters to the right of the fridge"
    r = recognizer.recognize(synth(ref, "en-gb", 175, wav_cache))   # espeak-ng's default speed
    print(r)
    assert r.text == ref
    assert r.accepted and r.decision in ("accept", "confirm"), r.reason
    assert r.to_json()["decision"] == r.decision


def test_out_of_grammar_sentence_is_rejected(recognizer, wav_cache):
    r = recognizer.recognize(synth("I think we should order pizza tonight", "en-gb", 160, wav_cache))
    print(r)
    assert not r.accepted and r.decision == "reject" and "did not sound like a robot command" in r.reason


def test_the_three_bands_and_the_confirm_hook():
    """accept / confirm / reject from the utterance statistics; the terminal asks in the confirm band."""
    from mapg_robot.config.speech import SpeechConfig
    from mapg_robot.console.speech.decision import calibrate, confidence, decide
    from mapg_robot.console.speech.types import Recognition
    from mapg_robot.console.terminal import needs_confirmation

    cfg = SpeechConfig(decision_weights=(10.0, 2.0, 0.5, 0.0), accept_confidence=0.8, reject_confidence=0.2,
                       reject_margin=-12.0)
    good = {"margin": -3.0, "word_min": -4.0, "phone_af": -1.5}   # z = 10 - 6 - 2 = 2 -> 0.88
    unsure = {"margin": -3.5, "word_min": -5.0, "phone_af": -1.5}  # z = 0.5 -> 0.62
    bad = {"margin": -5.0, "word_min": -8.0, "phone_af": -1.5}     # z = -4 -> 0.02
    assert [decide(f, cfg).band for f in (good, unsure, bad)] == ["accept", "confirm", "reject"]
    assert decide(dict(good, margin=-13.0), cfg).band == "reject"    # the hard floor
    assert 0.6 < confidence(unsure, cfg) < 0.65
    rec = Recognition("go to the bed", 0.62, True, decision="confirm")
    assert needs_confirmation(rec, 0.0) and not needs_confirmation(Recognition("go to the bed", 0.9, True), 0.6)
    assert Recognition("", 0.0, False).decision == "reject"
    # calibration: at most 2 % of the good ones below the reject threshold, bad ones mostly below accept
    rng = np.random.default_rng(0)
    gs = [{"margin": m, "word_min": m - 1, "phone_af": -1.5} for m in rng.normal(-3.0, 0.4, 100)]
    bs = [{"margin": m, "word_min": m - 3, "phone_af": -1.5} for m in rng.normal(-5.5, 0.5, 100)]
    c = calibrate(gs, bs, max_wrong_sent=0.0)
    fitted = cfg.model_copy(update={k: (tuple(v) if k == "decision_weights" else v) for k, v in c.items()
                                    if k in ("decision_weights", "accept_confidence", "reject_confidence")})
    assert sum(decide(f, fitted).band == "reject" for f in gs) <= 2
    assert sum(decide(f, fitted).band == "accept" for f in bs) <= 2


def test_map_change_switches_the_grammar(recognizer, map_vocab):
    """A map without a fridge: "fridge" leaves the grammar; the first grammar is cached for the way back."""
    from dataclasses import replace

    small = replace(map_vocab, objects=frozenset(o for o in map_vocab.objects if o not in ("fridge", "refrigerator")))
    g = recognizer.set_vocabulary(small)
    assert not g.accepts("go to the fridge") and g.accepts("go to the bed")
    assert recognizer.set_vocabulary(map_vocab).accepts("go to the fridge")


def test_free_form_engine_needs_a_local_model(tmp_path):
    from mapg_robot.config.speech import SpeechConfig
    from mapg_robot.console.speech.whisper import make_recognizer
    from mapg_robot.errors import MapgError

    with pytest.raises(MapgError, match="whisper_model_path"):
        make_recognizer(SpeechConfig(engine="whisper", whisper_model_path=tmp_path / "none"))
