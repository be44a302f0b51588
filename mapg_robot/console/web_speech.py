"""Push-to-talk in the web console: the page's 16 kHz PCM frames -> the recogniser -> a command or a question.

    speech = WebSpeech(cfg, make_recognizer)     # make_recognizer(): built on first use (thread-safe)
    speech.add_audio(session, frame)             # between ptt_start and ptt_end (bounded: console.max_utterance_s)
    await speech.finish(ws, session, run, command)  # "received", then "done" (sent as a command, or confirm / repeat)
    speech.graph_changed(doc)                    # the map changed: the grammar follows before the next utterance

The recogniser's confirm band (or a confidence below `console.min_speech_confidence`) asks "did you say
...?" instead of sending; a rejected utterance asks to say it again. MapgError when no audio, only silence
or no recogniser: the caller shows it on the page.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Awaitable, Callable
from typing import Any

import numpy as np

from mapg_robot.errors import MapgError

log = logging.getLogger(__name__)

SAMPLE_RATE = 16000


class WebSpeech:
    """The web console's speech: its recogniser and what one utterance becomes (see the module docstring)."""

    def __init__(self, cfg: Any, make_recognizer: Callable[[], Any]):
        self.c, self._make = cfg.console, make_recognizer
        self._lock = threading.Lock()
        self._recognizer: Any = None
        self._error: str | None = None
        self._graph_doc_pending: dict[str, Any] | None = None

    def graph_changed(self, doc: dict[str, Any]) -> None:
        """A new scene graph (a Zenoh thread): the grammar is updated before the next recognition."""
        if self._recognizer is not None:
            self._graph_doc_pending = doc

    def add_audio(self, session: dict[str, Any], data: bytes) -> None:
        buf = session["audio"]
        if buf is None:
            return  # frames after ptt_end or without ptt_start: dropped
        if len(buf) + len(data) <= int(self.c.max_utterance_s * SAMPLE_RATE) * 2:
            buf.extend(data)

    async def finish(self, ws: Any, session: dict[str, Any], run: Callable[..., Awaitable[Any]],
                     command: Callable[[str], Awaitable[None]]) -> None:
        """The utterance has ended: recognise it (in `run`'s executor) and send it with `command(text)`."""
        buf, session["audio"] = session["audio"], None
        if not buf or len(buf) < SAMPLE_RATE // 10 * 2:
            raise MapgError("no audio arrived from the microphone (check the browser's microphone permission)")
        pcm = np.frombuffer(bytes(buf[: len(buf) // 2 * 2]), dtype="<i2").astype(np.int16)
        if int(np.abs(pcm.astype(np.int32)).max()) < 64:
            raise MapgError("the microphone sent only silence; hold the button while speaking")
        rms = float(np.sqrt(np.mean(pcm.astype(np.float64) ** 2)))
        await ws.send_json({"type": "speech", "state": "received", "seconds": round(len(pcm) / SAMPLE_RATE, 2),
                            "rms": round(rms, 1)})
        rec = await run(self.recognizer)
        r = await run(rec.recognize, pcm)
        text, conf, ok = str(getattr(r, "text", "") or ""), float(getattr(r, "confidence", 0.0)), bool(r.accepted)
        ev = {"type": "speech", "state": "done", "text": text, "confidence": round(conf, 3), "accepted": ok,
              "alternatives": list(getattr(r, "alternatives", []) or [])[:3],
              "latency_s": round(float(getattr(r, "latency_s", 0.0)), 3)}
        ask = r.decision == "confirm" or conf < self.c.min_speech_confidence  # the recogniser's confirm band
        if not ok or not text:
            ev["message"] = "sorry, I did not understand that; please say it again"
        elif ask:
            ev["message"] = f"did you say '{text}'? press Send to confirm"
            ev["confirm"] = True
        await ws.send_json(ev)
        if ok and text and not ask:
            await command(text)

    def warm(self) -> None:
        """Build the recogniser (and its grammar) while the operator talks."""
        try:
            self.recognizer()
        except MapgError:
            pass  # reported when the utterance ends

    def recognizer(self) -> Any:
        """The speech recogniser, built on first use (thread-safe); MapgError when speech is unavailable."""
        with self._lock:
            if self._recognizer is None and self._error is None:
                try:
                    self._recognizer = self._make()
                except (ImportError, MapgError) as exc:
                    self._error = f"speech recognition unavailable: {exc}"
        if self._recognizer is None:
            raise MapgError(self._error or "speech recognition unavailable")
        doc, self._graph_doc_pending = self._graph_doc_pending, None
        if doc is not None:  # the map changed since the last utterance
            update_grammar(self._recognizer, doc)
        return self._recognizer


def load_recognizer(cfg: Any, graph_doc: dict[str, Any] | None) -> Any:
    """The configured recogniser (`speech.engine`), imported lazily, its grammar from the current map."""
    try:
        from mapg_robot.console.speech.whisper import make_recognizer

        rec = make_recognizer(cfg.speech)
    except ImportError as exc:
        raise MapgError(f"speech recognition is unavailable ({exc})") from None
    if graph_doc and graph_doc.get("objects"):
        update_grammar(rec, graph_doc)
    return rec


def update_grammar(rec: Any, graph_doc: dict[str, Any]) -> None:
    """Point the recogniser's grammar at the map's labels (it caches one grammar per label set)."""
    from mapg_robot.scenegraph.io import from_dict

    try:
        rec.set_scene_graph(from_dict(graph_doc, "the live scene graph"))
    except MapgError as exc:
        log.warning("speech grammar not updated: %s", exc)
