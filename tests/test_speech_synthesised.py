"""The full synthesised speech set (slow, about 5 minutes on 2 cores): 30 commands x 6 conditions
(espeak-ng en-us and en-us+f2 at 140 and 170 wpm, both at 150 wpm with white noise at 15 dB SNR)
and 6 non-commands in two voices, against the targets of issue 6; and the configured rejection
threshold against a fresh calibration on the calibration sentences (never the test sentences)."""

from __future__ import annotations

import shutil

import pytest

from mapg_robot.bench.speech import COMMANDS, CONDITIONS, OOG_VOICES, OUT_OF_GRAMMAR, calibrate, map_vocabulary, measure

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wav_cache(tmp_path_factory):
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make installs it)")
    return tmp_path_factory.mktemp("speech_set")


@pytest.fixture(scope="module")
def recognizer():
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    return PocketsphinxRecognizer(map_vocabulary())


def test_synthesised_command_set_meets_the_targets(recognizer, wav_cache):
    res = measure(recognizer, COMMANDS, CONDITIONS, wav_cache, OUT_OF_GRAMMAR, OOG_VOICES)
    print(f"\n{res['utterances']} utterances: command accuracy {res['command_accuracy']:.3f}, WER {res['wer']:.3f}, "
          f"false rejects {res['false_rejects']:.3f}, out-of-grammar rejected {res['oog_rejected']}/{res['oog_total']}, "
          f"latency p50 {res['latency_p50_s']:.2f} s p95 {res['latency_p95_s']:.2f} s")
    for c in res["per_condition"]:
        print("  ", c)
    for r in res["rows"] + res["oog_rows"]:
        if not r.get("correct", r.get("rejected")):
            print("   wrong:", r)
    assert res["utterances"] >= 20 * 4
    assert res["command_accuracy"] >= 0.85
    assert res["wer"] <= 0.15
    assert res["false_rejects"] <= 0.05
    assert res["oog_rejected"] >= 10 and res["oog_total"] == 12


def test_configured_threshold_matches_a_fresh_calibration(recognizer, wav_cache):
    cal = calibrate(recognizer, wav_cache)
    print(f"\ncalibrated reject_margin {cal['threshold']:.2f} (configured {recognizer.config.reject_margin:.2f}): "
          f"{cal['non_commands_rejected_at_threshold']}/{cal['non_commands']} non-commands rejected, "
          f"{cal['commands_correct']}/{cal['commands']} calibration commands right")
    assert abs(cal["threshold"] - recognizer.config.reject_margin) <= 0.3
    assert cal["non_commands_rejected_at_threshold"] >= 0.8 * cal["non_commands"]
