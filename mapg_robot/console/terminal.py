"""`mapg console` without `--web`: typed (and recorded spoken) commands in a terminal, over SSH too.

    mapg console                         # prompt with history and tab completion of map labels
    mapg console --wav cmd.wav           # recognise, show the text, send it, print the result
    mapg console --wav cmd.wav --dry-run [--map PATH]   # recognised text + parsed clauses, no robot
    mapg console --robot-namespace /robot2              # several robots: command /robot2 first

At the prompt: a command ("go one meter in front of the sofa"), `stop` (published at once),
`:wav FILE` (a recorded command), `:labels`, `:drive` (teleop keys, console/teleop.py),
`:robots` (the robots on the bus with their state), `:robot NAME` or `:robot NUMBER` (command that
one from now on; `/robots`, `/robot NAME` too; console/terminal_robots.py), `quit`; the prompt names
the robot commanded (`mapg /robot2> `) when it has a namespace. After a question with numbered options, its
number, "yes" / "no" (a yes/no question such as "should I get as close as I can?") or an option's
words answer it (the grounding node resumes that command with the choice fixed; anything else
typed is a new command, which supersedes the question). Every answer says what was understood
(clauses), what was chosen (anchor), where the robot will go, or the clarification/error. The
bus side is `ConsoleClient`; speech is `console/speech` (pocketsphinx, grammar from the map).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, TextIO

from mapg_robot.console.terminal_lines import clause_lines, drive_line, option_text, recognition_lines, result_lines
from mapg_robot.errors import MapgError
from mapg_robot.grounding.options import reply_option, yes_no

Print = Callable[[str], None]


# ---------------------------------------------------------------------------- speech
def needs_confirmation(rec: Any, min_confidence: float) -> bool:
    """The recogniser's confirm band ("did you say ...?"), or a confidence below the console's own floor."""
    return getattr(rec, "decision", "") == "confirm" or rec.confidence < min_confidence


def _vocabulary(map_path: Path | None, cfg: Any, graph_doc: dict | None = None) -> Any:
    from mapg_robot.console.speech.vocabulary import builtin_vocabulary, from_scene_graph

    if map_path is not None:
        from mapg_robot.config.grounding import GroundingConfig
        from mapg_robot.grounding.sources import load_source

        return from_scene_graph(load_source(map_path, GroundingConfig.from_app(cfg)).graph)
    if graph_doc and graph_doc.get("objects"):
        from mapg_robot.scenegraph.io import from_dict

        try:
            return from_scene_graph(from_dict(graph_doc, "the mapping node's scene graph"))
        except MapgError:
            pass
    return builtin_vocabulary()


def recognize_file(wav: Path, vocab: Any, speech_cfg: Any = None) -> Any:
    from mapg_robot.console.speech.audio import load_audio
    from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

    pcm = load_audio(wav)  # a bad file fails before the grammar is built
    return PocketsphinxRecognizer(vocab, speech_cfg).recognize(pcm)


def dry_run(wav: Path, cfg: Any, map_path: Path | None, out: Print) -> int:
    """Recognise `wav` and print the text and the Orchestrator's clauses; 0 ok, 1 rejected/unparseable."""
    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError

    vocab = _vocabulary(map_path, cfg)
    out(f"speech grammar: {len(vocab.objects)} object phrases from {vocab.source}"
        + (f" {map_path}" if map_path else " vocabulary (no map)"))
    import time

    t0 = time.perf_counter()
    rec = recognize_file(wav, vocab, cfg.speech)
    for line in recognition_lines(rec):
        out(line)
    out(f"speech: recogniser start-up and grammar {time.perf_counter() - t0 - rec.latency_s:.2f} s (once per "
        f"console), recognition {rec.latency_s:.2f} s")
    if not rec.accepted:
        return 1
    if needs_confirmation(rec, cfg.console.min_speech_confidence):
        out(f"the console would ask first: did you say '{rec.text}'? yes/no")
    try:
        q = Orchestrator(getattr(cfg, "orchestrator", None)).parse(rec.text)
    except ParseError as e:
        out(f"not understood: {e}")
        return 1
    doc = q.to_json()
    out(f"type: {doc['type']}")
    for line in clause_lines(doc["clauses"]):
        out(line)
    return 0


# ---------------------------------------------------------------------------- live console
class TerminalConsole:
    """The prompt loop over a `ConsoleClient`. `input`/`output` are prompt_toolkit objects (tests
    pass a pipe input); `confirm(text) -> bool` asks before sending a low-confidence recognition."""

    def __init__(self, client: Any, cfg: Any, out: Print, input: Any = None, output: Any = None):
        from mapg_robot.console.terminal_robots import TerminalRobots

        self.cfg, self.out = cfg, out
        self.input, self.output = input, output
        self.robots = TerminalRobots(client, cfg, out)  # which robot it commands (`:robots`, `:robot NAME`)
        self.vocab = _vocabulary(None, cfg, client.refresh_scene_graph(timeout_s=2.0))
        self._recognizer: Any = None
        self.question: dict[str, Any] | None = None  # the last reply when it asks a question with options
        self._drive: tuple | None = None  # the last drive state printed (status, source, progress decile)
        self._attach(client)

    @property
    def client(self) -> Any:
        """The commanded robot's ConsoleClient."""
        return self.robots.client

    def _attach(self, client: Any) -> None:
        """Show `client`'s map changes, drive state and notices while it is the commanded robot's."""
        from mapg_robot.console.narrate import terminal_notices

        client.on("scene_graph", lambda k, v: client is self.client and self._on_graph(k, v))
        client.on("control_state", lambda k, v: client is self.client and self._on_state(k, v))
        self.notices = terminal_notices(client, self.out)  # cancels, refusals, lag, ...: one sentence each

    def prompt_text(self) -> str:
        """'mapg> ', or 'mapg /robot2> ' when the robot commanded has a namespace."""
        ns = self.robots.namespace
        return "mapg> " if ns == "/" else f"mapg {ns}> "

    def switch(self, name: str) -> bool:
        """`:robot NAME`: command that robot from now on (its map's labels, drive state, notices); False if not."""
        import threading

        old_notices = self.notices
        client = self.robots.switch(name)
        if client is None:
            return False
        old_notices.closed.set()
        self.question, self._drive = None, None  # a question of the other robot's grounding node is not this one's
        self.vocab = _vocabulary(None, self.cfg)  # until the new robot's scene graph arrives
        if self._recognizer is not None:
            self._recognizer.set_vocabulary(self.vocab)
        self._attach(client)
        threading.Thread(target=client.refresh_scene_graph, args=(2.0,), daemon=True, name="console-graph").start()
        return True

    def close(self) -> None:
        """Notices off; the robot list, fleet watches and the commanded robot's client closed (not the bus)."""
        self.notices.closed.set()
        self.robots.close()

    def _on_state(self, _kind: str, st: Any) -> None:
        """The drive's progress (our control node or Nav2), printed when its status or progress decile changes."""
        line = drive_line(st)
        if line is None:
            return
        p = st.get("progress")
        key = (st.get("status"), st.get("source"), None if not isinstance(p, (int, float)) else int(10 * p))
        if key != self._drive:
            self._drive = key
            self.out(line)

    def _on_graph(self, _kind: str, doc: Any) -> None:
        """The map changed: new completions, and the grammar for its labels (cached per label set)."""
        self.vocab = _vocabulary(None, self.cfg, doc)
        if self._recognizer is not None:
            self._recognizer.set_vocabulary(self.vocab)

    def labels(self) -> list[str]:
        return self.vocab.completions

    def send(self, text: str) -> dict[str, Any]:
        if text.strip().lower() in ("stop", "halt", "stop now"):
            ns = self.robots.stop("operator typed stop")  # the commanded robot's stop topic only
            self.out("status: stopped - stop published" + ("" if ns == "/" else f" to {ns}"))
            self.question = None
            return {"status": "stopped", "robot": ns}
        return self._show(lambda: self.client.send_command(text))

    def choose(self, number: int) -> dict[str, Any] | None:
        """Answer the open question with its option `number` (1-based)."""
        from mapg_robot.console.answers import answer_command

        q = self.question
        if q is None:
            self.out("status: error - no question is waiting for an answer; type a command")
            return None
        opts = q.get("options") or []
        if not 1 <= number <= len(opts):
            self.out(f"status: error - there is no option {number}; choose 1-{len(opts)} or type a new command")
            return None
        opt = opts[number - 1]
        self.out(f"answer: {number}. {option_text(opt)}")
        if not q.get("clarification_id"):  # a grounding node without answers: the equivalent command
            return self._show(lambda: self.client.send_command(answer_command(q, opt)))
        return self._show(lambda: self.client.answer(q["clarification_id"], str(opt.get("option_id"))))

    def reply(self, line: str) -> bool:
        """Answer the open question when `line` only replies to it (a number, "yes" / "no", an
        option's words); True when it did (or said why a bare yes / no does not answer it)."""
        q = self.question
        if q is None:
            return False
        opts = q.get("options") or []
        if line.strip().isdigit():
            self.choose(int(line.strip()))
            return True
        k = reply_option(line, opts)
        if k is not None:
            self.choose(k + 1)
            return True
        if yes_no(line) is not None:
            self.out(f"status: error - '{line.strip()}' does not answer this question; choose 1-{len(opts)} "
                     "or type a new command")
            return True
        return False

    def _show(self, ask: Callable[[], dict[str, Any]]) -> dict[str, Any]:
        try:
            doc = ask()
        except MapgError as e:
            self.out(f"status: error - {e}")
            return {"status": "error", "error": str(e)}
        for line in result_lines(doc):
            self.out(line)
        if doc.get("status") == "clarification" and doc.get("options"):
            self.question = doc
        elif not (doc.get("kind") == "bad_answer" and (doc.get("answer_to") or {}).get("reason") == "not_offered"):
            self.question = None  # answered, refused for good, or replaced by a new command
        return doc

    def send_wav(self, wav: Path, confirm: Callable[[str], bool] | None = None) -> dict[str, Any] | None:
        from mapg_robot.console.speech.audio import load_audio
        from mapg_robot.console.speech.sphinx import PocketsphinxRecognizer

        if self._recognizer is None:
            self._recognizer = PocketsphinxRecognizer(self.vocab, self.cfg.speech)
        rec = self._recognizer.recognize(load_audio(wav))
        for line in recognition_lines(rec):
            self.out(line)
        if not rec.accepted:
            return None
        if needs_confirmation(rec, self.cfg.console.min_speech_confidence):
            if confirm is None or not confirm(rec.text):
                self.out("not sent: not confirmed; please repeat or type the command")
                return None
        return self.send(rec.text)

    def loop(self, history_path: Path | None = None) -> None:
        from prompt_toolkit import PromptSession
        from prompt_toolkit.history import FileHistory, InMemoryHistory

        from mapg_robot.console.completion import LabelCompleter

        history = FileHistory(str(history_path)) if history_path else InMemoryHistory()
        completer = LabelCompleter(self.labels)  # anywhere in the line; asked again at every Tab
        session: PromptSession = PromptSession(history=history, completer=completer, input=self.input,
                                               output=self.output)
        ns = self.robots.namespace
        self.out("mapg console: " + ("" if ns == "/" else f"commanding the robot in {ns}; ")
                 + "type a command (Tab completes object labels), 'stop', ':drive' (keys), ':wav FILE', "
                 "':robots', ':robot NAME', 'quit'")
        while True:
            try:
                line = session.prompt(self.prompt_text).strip()
            except (EOFError, KeyboardInterrupt):
                break
            if not line:
                continue
            if line in ("quit", "exit", ":q"):
                break
            if line == ":labels":
                self.out(", ".join(self.labels()))
            elif line in (":robots", "/robots"):
                for text in self.robots.lines():
                    self.out(text)
            elif line.split()[0] in (":robot", "/robot"):
                self.switch(line.partition(" ")[2])
            elif line == ":drive":
                from mapg_robot.console.teleop import TerminalDrive

                TerminalDrive(self.client, self.cfg, self.out, self.input, self.output).run()
            elif self.reply(line):  # "2", "yes", "no" to the question waiting
                pass
            elif line.isdigit():
                self.choose(int(line))
            elif line.startswith(":wav"):
                path = line[4:].strip()
                try:
                    self.send_wav(Path(path), confirm=lambda t: session.prompt(f"did you say '{t}'? [y/N] ")
                                  .strip().lower() in ("y", "yes"))
                except MapgError as e:
                    self.out(f"status: error - {e}")
            else:
                self.send(line)


def run(cfg: Any, wav: Path | None = None, dry_run: bool = False, map_path: Path | None = None,
        input: Any = None, output: Any = None, out: Print | None = None, stream: TextIO | None = None,
        require_robot: bool = False) -> int:
    """Entry point of `mapg console` (terminal). Returns the exit code (0 ok, 1 rejected/error).

    `require_robot` (`--robot-namespace` given): MapgError, before the console joins that namespace, unless a
    node of the robot in cfg.robot.namespace is on the bus (console/robots.py `require_robot`, as --web)."""
    import sys

    say: Print = out or (lambda line: print(line, file=stream or sys.stdout, flush=True))
    if dry_run:
        if wav is None:
            raise MapgError("--dry-run needs --wav FILE (a recorded command)")
        return globals()["dry_run"](wav, cfg, map_path, say)
    if map_path is not None:
        raise MapgError("--map is for --dry-run; the live console takes the map from the mapping node")
    from mapg_robot.bus.session import Bus
    from mapg_robot.console.client import ConsoleClient
    from mapg_robot.console.robots import require_robot as robot_seen

    with Bus(cfg.bus) as bus:
        if require_robot:  # before the console's presence token appears in that namespace
            robot_seen(bus, cfg.robot.namespace)
        client = ConsoleClient(bus, cfg)
        tc: TerminalConsole | None = None
        try:
            say(f"bus: {client.where()}")
            if not client.grounding_present(wait_s=3.0):
                ns = bus.namespace
                say("nothing answers commands here yet: no grounding node " + ("" if ns == "/" else f"of {ns} ")
                    + f"on {client.where()}; start `mapg run` with the same -c (or --robot HOST)"
                    + (", or check the domain" if ns == "/" else ", or check the domain and the robot's namespace "
                       "(:robots lists the robots seen)"))
            tc = TerminalConsole(client, cfg, say, input=input, output=output)
            if wav is not None:
                doc = tc.send_wav(wav, confirm=_tty_confirm if sys.stdin.isatty() else None)
                return 0 if doc is not None and doc.get("status") not in ("error",) else 1
            tc.loop()
            return 0
        finally:
            if tc is not None:
                tc.close()  # the commanded robot's client, whichever it is now
            else:
                client.close()


def _tty_confirm(text: str) -> bool:
    return input(f"did you say '{text}'? [y/N] ").strip().lower() in ("y", "yes")
