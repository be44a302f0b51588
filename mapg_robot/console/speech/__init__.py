"""Offline speech commands for the consoles.

    from mapg_robot.console.speech import PocketsphinxRecognizer, load_audio
    rec = PocketsphinxRecognizer()            # built-in indoor vocabulary; rec.set_scene_graph(g) per map
    r = rec.recognize(load_audio("cmd.wav"))  # Recognition(text, confidence, accepted, ..., decision)
    r.decision                                # "accept" (send) | "confirm" (ask "did you say ...?") | "reject"

`vocabulary.py` (labels/synonyms/attributes/rooms from a map or the simulator catalogue),
`spoken.py` (the phrases people say, per slot, from the Orchestrator lexicon), `grammar.py` (the
command automaton from those), `fsa.py` (word automata: membership, sampling, pocketsphinx FsgModel),
`pronounce.py` (words missing from CMUdict), `sphinx.py` (pocketsphinx decoding), `moonshine.py` /
`constrained.py` / `moonshine_model.py` (the grammar decoded by Moonshine base instead, when the
moonshine-cpp wheel is installed: British and Caribbean voices), `decision.py`
(accept / confirm / reject from the utterance's statistics, calibrated), `whisper.py` (optional
free-form engine), `audio.py` (loading, resampling, decoder input).
Heavy imports (pocketsphinx, soundfile, scipy) happen inside the functions that need them.
"""

from mapg_robot.console.speech.audio import AudioError, load_audio, to_pcm16k
from mapg_robot.config.speech import SpeechConfig
from mapg_robot.console.speech.types import Recognition, SpeechRecognizer
from mapg_robot.console.speech.vocabulary import Vocabulary, builtin_vocabulary, from_scene_graph


def __getattr__(name: str):
    if name == "PocketsphinxRecognizer":
        from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

        return PocketsphinxRecognizer
    raise AttributeError(name)


__all__ = ["AudioError", "PocketsphinxRecognizer", "Recognition", "SpeechConfig", "SpeechRecognizer", "Vocabulary",
           "builtin_vocabulary", "from_scene_graph", "load_audio", "to_pcm16k"]
