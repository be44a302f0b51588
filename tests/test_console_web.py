"""The web teleop console: pure parts, access control over real HTTP, and a real headless Chromium.

The browser test replays logs/default.mcap over loopback Zenoh into the live nodes (mapping,
grounding, planner, control: the runtime's), serves `mapg console --web` in a subprocess, and
drives Debian's /usr/bin/chromium through Playwright: type a command, see clauses, anchor and path,
press STOP and see a zero Twist on /cmd_vel; push-to-talk with Chromium's fake audio capture.
Screenshots go to out/screenshots/.
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import subprocess
import sys
import threading
import time
import wave
from pathlib import Path

import numpy as np
import pytest

from mapg_robot.console.answers import answer_command
from mapg_robot.console.events import event_of
from mapg_robot.console.views import GridView
from mapg_robot.console.web import check_token, same_origin
from tests.console_browser import wait_js
from tests.conftest import free_port, page_up, loopback_bus_config, self_signed

REPO = Path(__file__).resolve().parent.parent
LOG = REPO / "logs" / "default.mcap"
SHOTS = REPO / "out" / "screenshots"
CHROMIUM = Path("/usr/bin/chromium")
TOKEN = "correct-horse-battery"


# ------------------------------------------------------------------------------------- unit tests
def test_grid_event_round_trips_the_occupancy_values():
    g = np.array([[-1, 0, 100], [50, 0, -1]], dtype=np.int8)
    ev = event_of("map", GridView(g, 0.05, (-1.5, 2.0), 7))
    back = np.frombuffer(base64.b64decode(ev["data"]), dtype=np.int8).reshape(ev["h"], ev["w"])
    assert (ev["type"], ev["res"], ev["ox"], ev["oy"]) == ("map", 0.05, -1.5, 2.0)
    np.testing.assert_array_equal(back, g)
    assert event_of("goal_density", GridView(g, 0.1, (0, 0), 1))["type"] == "density"


def test_events_of_poses_paths_and_results():
    assert event_of("pose", np.array([1.0, 2.0, 0.5])) == {"type": "pose", "x": 1.0, "y": 2.0, "yaw": 0.5}
    ev = event_of("path", np.array([[0.0, 0.0, 0.0], [1.23456, 2.0, 3.0]]))
    assert ev == {"type": "path", "poses": [[0.0, 0.0, 0.0], [1.2346, 2.0, 3.0]]}
    res = event_of("grounding_result", {"type": "object_to_world", "status": "grounded", "ledger": {"big": 1},
                                        "anchor": {"id": "sofa_1"}})
    assert res == {"type": "result", "query_type": "object_to_world", "status": "grounded",
                   "anchor": {"id": "sofa_1"}}  # no ledger to the page
    assert event_of("control_state", {"type": "x", "status": "following"}) == {"type": "control", "status": "following"}


def test_answers_to_clarifications_are_commands_the_orchestrator_reads():
    from mapg_robot.grounding.orchestrator import parse_embedded

    r = {"query": "go to the left of the chair", "clauses": [{"anchor": {"text": "the chair", "head": "chair"}}]}
    cases = [({"description": "the black one"}, "go to the left of the black chair", "relative", ["black"]),
             ({"frame": "intrinsic"}, "go to the left of the chair, from the chair's point of view", "intrinsic", []),
             ({"frame": "relative"}, "go to the left of the chair, as I see it", "relative", []),
             ({"id": "armchair_1", "label": "armchair"}, "go to the left of the armchair", "relative", [])]
    for option, text, frame, attrs in cases:
        got = answer_command(r, option)
        assert got == text
        c = parse_embedded(got).query.clauses[0]
        assert c.predicate == "left_of" and c.anchor.attributes == attrs
        assert c.frame in (frame, "auto")


def test_token_is_checked_from_query_cookie_or_bearer_header():
    from aiohttp.test_utils import make_mocked_request

    def req(path="/", headers=None):
        return make_mocked_request("GET", path, headers=headers or {})

    assert check_token(req(), None)
    assert not check_token(req(), TOKEN) and not check_token(req("/?token=nope"), TOKEN)
    assert check_token(req(f"/?token={TOKEN}"), TOKEN)
    assert check_token(req(headers={"Cookie": f"mapg_console_token={TOKEN}"}), TOKEN)
    assert check_token(req(headers={"Authorization": f"Bearer {TOKEN}"}), TOKEN)
    assert same_origin(req(headers={"Host": "127.0.0.1:8080", "Origin": "http://127.0.0.1:8080"}))
    assert not same_origin(req(headers={"Host": "127.0.0.1:8080", "Origin": "http://evil.example"}))


def test_config_refuses_half_tls_and_serve_refuses_open_binding_without_token():
    from mapg_robot.config.app import load_config
    from mapg_robot.console.web import serve
    from mapg_robot.errors import ConfigError, MapgError

    with pytest.raises(ConfigError, match="tls_cert and console.tls_key"):
        load_config(None, environ={"MAPG_CONSOLE__TLS_CERT": "/tmp/c.pem"})
    cfg = load_config(None, environ={"MAPG_CONSOLE__HOST": "0.0.0.0"})
    with pytest.raises(MapgError, match="only binds 0.0.0.0 with a token"):
        serve(cfg)


# ------------------------------------------------------------------------------------- HTTP access
def _bus_cfg(endpoint: str, name: str, listen: bool):
    return loopback_bus_config(endpoint, name, listen, domain_id=30)


@pytest.mark.parametrize("tls", [False, True])
def test_wrong_token_gets_401_and_the_right_one_the_page_and_websocket(loopback_endpoint, tmp_path, tls):
    import aiohttp
    from aiohttp import web

    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.console.client import ConsoleClient
    from mapg_robot.console.web import WebConsole, ssl_context

    if tls and shutil.which("openssl") is None:
        pytest.skip("openssl is needed to make a test certificate")
    cfg = load_config(None, environ={})
    cfg.console.token = TOKEN
    if tls:
        cfg.console.tls_cert, cfg.console.tls_key = self_signed(tmp_path)
    port = free_port()
    base = f"{'https' if tls else 'http'}://127.0.0.1:{port}"

    async def run() -> None:
        with Bus(_bus_cfg(loopback_endpoint, "console", True)) as bus:
            client = ConsoleClient(bus, cfg)
            runner = web.AppRunner(WebConsole(cfg, client).app())
            await runner.setup()
            await web.TCPSite(runner, "127.0.0.1", port, ssl_context=ssl_context(cfg)).start()
            try:
                jar = aiohttp.CookieJar(unsafe=True)  # keep cookies of an IP address, as browsers do
                async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False), cookie_jar=jar) as http:
                    for path in ("/", "/?token=wrong-token-here", "/static/console.js", "/ws"):
                        async with http.get(base + path) as r:
                            body = await r.text()
                            assert r.status == 401 and "wrong or missing console token" in body, (path, body)
                    async with http.post(base + "/stop") as r:
                        assert r.status == 401
                    async with http.get(f"{base}/?token={TOKEN}") as r:
                        assert r.status == 200 and "STOP" in await r.text()
                    # the cookie now carries the token: the script and the websocket open
                    async with http.get(base + "/static/console.js") as r:
                        assert r.status == 200
                    async with http.ws_connect(base.replace("http", "ws") + "/ws") as ws:
                        hello = await ws.receive_json(timeout=5)
                        assert hello["type"] == "hello" and hello["token_required"] is True
                        await ws.send_json({"type": "command", "text": "   "})
                        err = await ws.receive_json(timeout=5)
                        while err["type"] != "error":
                            err = await ws.receive_json(timeout=5)
                        assert "the command is empty" in err["message"]
                    with pytest.raises(aiohttp.WSServerHandshakeError) as exc:
                        await http.ws_connect(base.replace("http", "ws") + "/ws",
                                              headers={"Origin": "http://evil.example"})
                    assert exc.value.status == 403
                async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as fresh:
                    async with fresh.get(base + "/", headers={"Authorization": f"Bearer {TOKEN}"}) as r:
                        assert r.status == 200
            finally:
                await runner.cleanup()
                client.close()

    asyncio.run(run())


# ------------------------------------------------------------------------------------- the browser
class Inbox:
    """Messages of one topic with their arrival time (monotonic s)."""

    def __init__(self):
        self.items, self.lock = [], threading.Lock()

    def __call__(self, msg, _info):
        with self.lock:
            self.items.append((time.monotonic(), msg))

    def since(self, t0: float) -> list:
        with self.lock:
            return [(t, m) for t, m in self.items if t >= t0]


def _wait(pred, timeout_s: float, what: str, step_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(step_s)
    raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")


def _speech_wav(path: Path, text: str) -> Path:
    """A spoken command from espeak-ng (16 kHz mono), or a 2 s chirp when espeak-ng is missing."""
    if shutil.which("espeak-ng"):
        raw = path.with_suffix(".raw.wav")
        subprocess.run(["espeak-ng", "-v", "en-us", "-s", "150", "-w", str(raw), text], check=True)
        from mapg_robot.console.speech.audio import load_audio

        pcm = load_audio(raw)
    else:
        t = np.arange(32000) / 16000
        pcm = (8000 * np.sin(2 * np.pi * (200 + 300 * t) * t)).astype(np.int16)
    pcm = np.concatenate([np.zeros(4000, np.int16), np.asarray(pcm, np.int16), np.zeros(16000, np.int16)])
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(pcm.tobytes())
    return path


def _runtime(cfg, bus):
    """Mapping, grounding, planner and control nodes on one bus, as `mapg run` starts them."""
    try:
        from mapg_robot.nodes.runtime import Runtime
    except ImportError as exc:
        pytest.skip(f"the runtime nodes have not landed yet ({exc})")
    return Runtime(cfg, bus=bus)


@pytest.fixture
def live_console(loopback_endpoint, tmp_path):
    """Nodes in-process, the replay and `mapg console --web` as subprocesses, a probe bus; yields a dict."""
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    cfg.bus = _bus_cfg(loopback_endpoint, "mapg", True)
    bus = Bus(cfg.bus)  # the nodes' bus; peers that only connect reach each other through it
    rt = _runtime(cfg, bus)
    probe = bus
    boxes = {"cmd_vel": Inbox(), "stop": Inbox(), "state": Inbox()}
    probe.subscribe(cfg.control_node.state_topic, "std_msgs/msg/String", boxes["state"])
    probe.subscribe(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist", boxes["cmd_vel"])
    probe.subscribe(cfg.grounding_node.stop_topic, cfg.grounding_node.stop_msgtype, boxes["stop"])
    switch = sys.getswitchinterval()
    rt.start()
    port = free_port()
    env = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([loopback_endpoint]), "MAPG_BUS__LISTEN": "[]",
           "MAPG_BUS__DOMAIN_ID": "30", "MAPG_BUS__MULTICAST_SCOUTING": "false"}
    web_proc = subprocess.Popen([sys.executable, "-m", "mapg_robot", "console", "--web", "--port", str(port)],
                                env={**env, "MAPG_BUS__NODE_NAME": "console"}, cwd=REPO,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    replay = subprocess.Popen([sys.executable, "-m", "mapg_robot", "replay", str(LOG), "--rate", "2", "--no-clock",
                               "--wait", "1.0"], env=env, cwd=REPO, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True)
    try:
        yield {"cfg": cfg, "url": f"http://127.0.0.1:{port}/", "boxes": boxes, "runtime": rt, "web": web_proc,
               "replay": replay, "wav": _speech_wav(tmp_path / "fridge.wav", "go to the fridge")}
    finally:
        for p in (replay, web_proc):
            if p.poll() is None:
                p.terminate()
        out = web_proc.communicate(timeout=20)[0]
        print("web console output:\n", out[-3000:])
        replay.communicate(timeout=20)
        rt.close()
        bus.close()
        sys.setswitchinterval(switch)


def _zero_twist_after(box: Inbox, t0: float):
    def find():
        for t, m in box.since(t0):
            if abs(m.linear.x) + abs(m.linear.y) + abs(m.angular.z) == 0.0:
                return t, m
        return None

    return find


def test_browser_commands_path_stop_and_microphone(live_console):
    from playwright.sync_api import sync_playwright

    lc = live_console
    SHOTS.mkdir(parents=True, exist_ok=True)
    args = ["--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream",
            f"--use-file-for-fake-audio-capture={lc['wav']}", "--autoplay-policy=no-user-gesture-required"]
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=args)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        _wait(lambda: page_up(lc["url"]), 30, "the web console to serve its page")
        page.goto(lc["url"])
        _until(page, "window.mapgEvents.includes('hello')", 10, "the hello event")

        # the map and a scene graph with a sofa arrive while the log is replayed
        _until(page, "window.mapgEvents.includes('map') && S.graph && "
                     "S.graph.objects.some(o => o.label === 'sofa')", 60, "a map with a sofa")
        _until(page, "S.pose !== null", 10, "the robot pose")
        page.screenshot(path=str(SHOTS / "console_map.png"))

        # a typed command: clauses, anchor and path appear, the follower starts; STOP (Escape) at once.
        # The replayed robot does not obey /cmd_vel, so the follower soon diverges from its reference
        # (and zeroes the base itself): STOP is pressed as soon as it drives, and the command is sent
        # again when the follower had already given up before the key press.
        tries = [("go one meter in front of the sofa", "in_front_of", "sofa"), ("go near the sofa", "near", "sofa"),
                 ("go one meter in front of the sofa", "in_front_of", "sofa"), ("go to the sofa", "near", "sofa")]
        for attempt, (text, predicate, anchor) in enumerate(tries):
            page.fill("#command", text)
            t_cmd = time.monotonic()
            page.press("#command", "Enter")
            _until(page, "window.mapgMetrics.at(-1).pathMs !== null || "
                         "['clarification', 'error'].includes(document.getElementById('status').dataset.status)",
                   30, "the path or a question")
            if page.evaluate("window.mapgMetrics.at(-1).pathMs") is None:  # unreachable from where the log is now
                print(f"attempt {attempt}: {page.inner_text('#status')}: {page.inner_text('#clarification')}")
                # the live map may not yet hold the free space around the sofa (a loaded machine maps
                # behind the replay): try again once two more maps have arrived, not at once
                n_maps = page.evaluate("window.mapgEvents.filter(e => e === 'map').length")
                _until(page, f"window.mapgEvents.filter(e => e === 'map').length >= {n_maps + 2}", 30,
                       "two more live maps before trying again")
                continue
            assert predicate in page.inner_text("#clauses") and anchor in page.inner_text("#anchor")
            assert "go to x=" in page.inner_text("#goal") and page.evaluate("S.path.length") >= 2
            _until(page, "['moving', 'error'].includes(document.getElementById('status').dataset.status)", 15,
                   "the follower to drive")
            t_stop = time.monotonic()
            page.keyboard.press("Escape")
            states = [json.loads(m.data)["status"] for _t, m in lc["boxes"]["state"].since(t_cmd) if _t < t_stop]
            if states and states[-1] == "following":
                break
            # under load the follower may give up on the deaf replayed robot before the key press; the
            # STOP still has to reach the bus and zero the base (checked below), so a drive is enough
            print(f"attempt {attempt}: the follower was {states[-1] if states else 'silent'} before STOP")
            if "following" in states:
                break
            _until(page, "document.getElementById('status').dataset.status === 'stopped'", 5, "the stopped status")
        else:
            raise AssertionError("the follower never drove long enough to be stopped by the console")
        stop = _wait(lambda: lc["boxes"]["stop"].since(t_stop), 5, "the stop message on the bus")
        zero = _wait(_zero_twist_after(lc["boxes"]["cmd_vel"], t_stop), 5, "a zero Twist on /cmd_vel after STOP")
        print(f"STOP -> stop message on the bus after {1e3 * (stop[0][0] - t_stop):.0f} ms, zero Twist after "
              f"{1e3 * (zero[0] - t_stop):.0f} ms")
        _wait(lambda: [m for _t, m in lc["boxes"]["state"].since(t_stop) if json.loads(m.data)["status"] == "stopped"],
              5, "the control node's stopped state")
        _until(page, "['stopped', 'error'].includes(document.getElementById('status').dataset.status)", 5,
               "the stopped status")
        page.screenshot(path=str(SHOTS / "console_stopped.png"))

        # Enter -> path in the browser over a few more commands; a question is answered with its first button
        labels = page.evaluate("S.graph.objects.map(o => o.label)")
        unique = [lab for lab in dict.fromkeys(labels) if labels.count(lab) == 1 and lab != "sofa"][:2]
        commands = ["go two meters to the right of the sofa"] + [f"go to the {lab}" for lab in unique] + \
                   ["go to the left of the chair"]  # several chairs: the Verifier asks which
        print("latency commands:", commands)
        for text in commands:
            page.fill("#command", text)
            page.press("#command", "Enter")
            _until(page, "window.mapgMetrics.at(-1).pathMs !== null || ['error', 'clarification', 'idle']"
                         ".includes(document.getElementById('status').dataset.status)", 20, "a path or a question")
            for _ in range(3):  # "which chair?", then maybe "... not seen; should I get as close as I can?"
                if page.evaluate("document.getElementById('status').dataset.status") != "clarification":
                    break
                n_options = page.locator("#options button").count()
                print(f"{text!r} asks: {page.inner_text('#clarification')} ({n_options} options)")
                if not n_options:
                    break
                page.screenshot(path=str(SHOTS / "console_clarification.png"))
                page.locator("#options button").first.click()
                _until(page, "window.mapgMetrics.at(-1).resultMs !== null && (window.mapgMetrics.at(-1).pathMs "
                             "!== null || ['error', 'clarification', 'idle'].includes(document.getElementById("
                             "'status').dataset.status))", 20, "a path (or the next question) after the answer")
            print(f"{text!r}: {page.inner_text('#status')} | {page.inner_text('#plan')}")
            page.screenshot(path=str(SHOTS / f"console_path_{len(page.evaluate('window.mapgMetrics'))}.png"))
            page.keyboard.press("Escape")
            # 'error' stays on the status line when the follower gave up on the deaf replayed robot first
            _until(page, "['stopped', 'error'].includes(document.getElementById('status').dataset.status)", 5,
                   "the stopped status")
        metrics = page.evaluate("window.mapgMetrics")
        print("metrics:", metrics)
        path_ms = [m["pathMs"] for m in metrics if m["pathMs"] is not None]
        print("Enter -> path in the browser (ms):", [round(v) for v in path_ms],
              f"p50 {np.median(path_ms):.0f} ms over {len(path_ms)} commands")
        assert len(path_ms) >= 3

        # push-to-talk with Chromium's fake microphone (a WAV of "go to the fridge")
        page.evaluate("window.mapgMic.start()")
        page.wait_for_timeout(3000)
        page.evaluate("window.mapgMic.end()")
        _until(page, "window.mapgSpeech !== undefined", 40, "the speech result")
        speech = page.evaluate("window.mapgSpeech")
        print("speech:", speech, "|", page.inner_text("#speech"))
        page.screenshot(path=str(SHOTS / "console_speech.png"))
        heard = page.evaluate("window.mapgEvents.includes('speech')") and "heard" in page.inner_text("#speech") \
            or speech["state"] == "done"
        assert speech["state"] == "done" or "speech recognition unavailable" in speech["message"], speech
        assert heard, "the console did not receive the microphone audio"
        if speech["state"] == "done" and speech["accepted"] and speech["confidence"] >= 0.6:  # sent on to the robot
            _until(page, "window.mapgEvents.lastIndexOf('sent') > window.mapgEvents.lastIndexOf('speech') - 1",
                   20, "the spoken command to be sent")

        # a browser that goes away with a motion command under way: the console publishes stop
        page.fill("#command", "go near the sofa")
        page.press("#command", "Enter")
        _until(page, "S.result && S.result.query === 'go near the sofa'", 20, "the grounding result")
        if page.evaluate("S.result.status") == "grounded":
            t_close = time.monotonic()
            page.close()
            _wait(lambda: lc["boxes"]["stop"].since(t_close), 10, "a stop after the browser disconnected")
        else:
            print("the last command was not grounded:", page.inner_text("#clarification"))
        browser.close()
    assert not errors, errors


def _until(page, expr: str, timeout_s: float, what: str) -> None:
    """wait_js (the page's CSP refuses wait_for_function's eval) with the page's state in the failure message."""
    try:
        wait_js(page, expr, timeout_s, what)
    except AssertionError as exc:
        state = page.evaluate("({status: document.getElementById('status').textContent, "
                              "detail: document.getElementById('status-detail').textContent, "
                              "plan: document.getElementById('plan').textContent, "
                              "control: document.getElementById('control').textContent, "
                              "question: document.getElementById('clarification').textContent, "
                              "last: window.mapgMetrics.at(-1), "
                              "events: window.mapgEvents.filter(e => !['pose', 'map', 'graph', 'status', 'control']"
                              ".includes(e)).slice(-25)})")
        raise AssertionError(f"{exc}; page: {state}") from None
