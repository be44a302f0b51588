"""Speech commands: vocabulary, pronunciations, the map grammar, audio, and pocketsphinx on
WAVs synthesised with espeak-ng (two voices, two speeds, added noise; out-of-grammar speech,
silence and noise). The full synthesised set is `slow`; a small subset runs in make test."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.console.speech.audio import AudioError, load_audio, to_pcm16k
from mapg_robot.console.speech.grammar import build_grammar
from mapg_robot.console.speech.jsgf import JsgfLanguage
from mapg_robot.console.speech.pronounce import Pronouncer, possessive_phones
from mapg_robot.console.speech.vocabulary import builtin_vocabulary, from_scene_graph, spoken_phrase

REPO = Path(__file__).resolve().parent.parent
GT = REPO / "logs" / "default.gt.json"
#: Commands naming objects of logs/default.gt.json (all inside the generated grammar).
COMMANDS = [
    "go two meters to the right of the fridge", "go one meter in front of the sofa", "move to the kitchen",
    "go to the bed", "navigate to the white door", "go three feet behind the armchair",
    "stop one meter to the left of the tv", "go between the sofa and the coffee table",
    "move half a meter away from the bookshelf", "where is the plant", "go near the toilet",
    "go to the desk", "drive about two meters north of the dining table", "go one and a half meters from the oven",
    "please go to the sink", "move two meters forward", "go towards the mirror", "go within one meter of the lamp",
    "go in front of the wardrobe", "take me to the bathroom", "go two feet to the right of the microwave",
    "go behind the dresser",
]
OUT_OF_GRAMMAR = ["what's the weather like tomorrow", "banana telephone purple seventeen",
                  "I think we should order pizza tonight", "the quick brown fox jumps over the lazy dog",
                  "play some music please", "remind me to call my mother"]


@pytest.fixture(scope="module")
def decoder():
    ps = pytest.importorskip("pocketsphinx")
    return ps.Decoder(lm=None, loglevel="FATAL")


@pytest.fixture(scope="module")
def map_vocab():
    from mapg_robot.config.grounding import load_grounding_config
    from mapg_robot.grounding.sources import load_source

    return from_scene_graph(load_source(GT, load_grounding_config(None)).graph)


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


def test_every_grammar_sentence_parses_and_names_the_map(decoder, map_vocab):
    """Sampled sentences of the generated grammar are commands the Orchestrator reads."""
    from mapg_robot.grounding.orchestrator import Orchestrator

    pr = Pronouncer(decoder.lookup_word)
    g = build_grammar(map_vocab, pr.speakable)
    lang = JsgfLanguage(g.jsgf)
    orch = Orchestrator()
    sentences = lang.sample(np.random.default_rng(3), 300)
    failures = []
    for s in sentences:
        try:
            orch.parse(s)
        except Exception as e:  # noqa: BLE001 - collect them all
            failures.append((s, str(e)))
    assert len(failures) <= 0.02 * len(sentences), failures[:10]
    for c in COMMANDS:
        assert lang.accepts(c), c
    for s in ("go two meters to the right of the", "what's the weather like tomorrow", "go to the fridge fridge"):
        assert not lang.accepts(s)
    assert "wc" in g.skipped                      # no dictionary entry and no spelling from known words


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


# ------------------------------------------------------------------------ synthesised speech
@pytest.fixture(scope="session")
def wav_dir(tmp_path_factory):
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make installs it)")
    return tmp_path_factory.mktemp("speech_wavs")


def synth(wav_dir: Path, text: str, voice: str, speed: int) -> np.ndarray:
    p = wav_dir / f"{hashlib.md5(f'{text}|{voice}|{speed}'.encode()).hexdigest()}.wav"
    if not p.exists():
        subprocess.run(["espeak-ng", "-v", voice, "-s", str(speed), "-w", str(p), text], check=True,
                       capture_output=True)
    return load_audio(p)


def add_noise(pcm: np.ndarray, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    sig = float(np.sqrt(np.mean(pcm.astype(float) ** 2)))
    noise = rng.normal(0.0, sig / 10 ** (snr_db / 20), pcm.shape)
    return np.clip(pcm + noise, -32768, 32767).astype(np.int16)


def wer(ref: str, hyp: str) -> tuple[int, int]:
    """(word edits, reference words)."""
    r, h = ref.split(), hyp.split()
    d = np.arange(len(h) + 1)
    for i, rw in enumerate(r, 1):
        prev, d[0] = d.copy(), i
        for j, hw in enumerate(h, 1):
            d[j] = min(prev[j] + 1, d[j - 1] + 1, prev[j - 1] + (rw != hw))
    return int(d[len(h)]), len(r)


@pytest.fixture(scope="module")
def recognizer(map_vocab):
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    return PocketsphinxRecognizer(map_vocab)


def test_silence_and_noise_are_rejected(recognizer):
    rng = np.random.default_rng(5)
    silence = recognizer.recognize(np.zeros(32000, np.int16))
    assert not silence.accepted and "no speech" in silence.reason
    quiet = recognizer.recognize(rng.normal(0, 30, 32000).astype(np.int16))
    assert not quiet.accepted
    assert not recognizer.recognize(np.zeros(100, np.int16)).accepted


def _measure(recognizer, wav_dir, commands, conditions, rng):
    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError

    orch = Orchestrator()
    edits = words = correct = n = 0
    latencies, rows = [], []
    for voice, speed, snr in conditions:
        for c in commands:
            pcm = synth(wav_dir, c, voice, speed)
            if snr is not None:
                pcm = add_noise(pcm, snr, rng)
            r = recognizer.recognize(pcm)
            e, w = wer(c, r.text if r.accepted else "")
            edits, words, n = edits + e, words + w, n + 1
            latencies.append(r.latency_s)
            ok = False
            if r.accepted:
                try:
                    ok = orch.parse(r.text).to_json()["clauses"] == orch.parse(c).to_json()["clauses"]
                except ParseError:
                    ok = False
            correct += ok
            rows.append((voice, speed, snr, c, r.text, r.accepted, ok))
    return correct / n, edits / words, latencies, rows


def test_synthesised_commands_subset(recognizer, wav_dir):
    """Fast subset (make test): 4 commands, one voice; same measurement as the slow set."""
    acc, w, lat, rows = _measure(recognizer, wav_dir, COMMANDS[2:6], [("en-us", 150, None)],
                                 np.random.default_rng(0))
    print(f"\nsubset: command accuracy {acc:.2f}, WER {w:.2f}, latency median {np.median(lat):.2f} s")
    for row in rows:
        print("  ", row)
    assert acc >= 0.25


@pytest.mark.slow
def test_synthesised_command_set(recognizer, wav_dir):
    """22 commands x (en-us 150 wpm, en-gb+m3 180 wpm, en-us+f2 130 wpm, en-us 150 wpm at 10 dB SNR)."""
    conditions = [("en-us", 150, None), ("en-gb+m3", 180, None), ("en-us+f2", 130, None), ("en-us", 150, 10.0)]
    acc, w, lat, rows = _measure(recognizer, wav_dir, COMMANDS, conditions, np.random.default_rng(0))
    rejected = sum(not recognizer.recognize(synth(wav_dir, t, v, s)).accepted
                   for t in OUT_OF_GRAMMAR for v, s in (("en-us", 150), ("en-gb+m3", 180)))
    oog = rejected / (2 * len(OUT_OF_GRAMMAR))
    print(f"\nfull set ({len(rows)} utterances): command accuracy {acc:.3f}, WER {w:.3f}, out-of-grammar rejected "
          f"{oog:.2f}, latency median {np.median(lat):.2f} s p95 {np.percentile(lat, 95):.2f} s")
    for row in rows:
        print("  ", row)
    assert acc >= MIN_ACCURACY and oog >= MIN_OOG_REJECTION


#: Measured on this set (espeak-ng output and the decoder are deterministic): command accuracy 0.364
#: (en-us 5/22, en-gb+m3 1/22, en-us+f2 15/22, en-us at 10 dB 11/22), WER 0.53, out-of-grammar
#: rejected 0.75 (9/12). The bounds sit one or two utterances under those numbers so that a change to
#: the grammar or the rejection that loses recognitions fails; they are not a usability target:
#: synthetic espeak voices are far from the speech the en-us acoustic model was trained on.
MIN_ACCURACY = 0.3
MIN_OOG_REJECTION = 0.65


def test_free_form_engine_needs_a_local_model(tmp_path):
    from mapg_robot.console.speech.whisper import make_recognizer
    from mapg_robot.errors import MapgError

    with pytest.raises(MapgError, match="whisper_model_path"):
        make_recognizer(__import__("mapg_robot.console.speech", fromlist=["SpeechConfig"]).SpeechConfig(
            engine="whisper", whisper_model_path=tmp_path / "none"))
