"""The hardened console in a real headless Chromium (Debian's /usr/bin/chromium via Playwright) against
`mapg console --web` in a subprocess: the login page and the console work under the CSP (a typed
command and STOP reach the bus, the push-to-talk worklet loads), an injected inline script does not
run, and an attacker page (another origin on the same host: the SameSite cookie still goes along)
cannot stop, command or frame the robot's console, nor reach it by a re-pointed name (DNS rebinding)."""

from __future__ import annotations

import http.server
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from mapg_robot.console.password import hash_password
from tests.console_browser import wait_js
from tests.conftest import REPO, free_port, loopback_bus_config, page_up, wait_for

PASSWORD = "correct horse battery"
CHROMIUM = Path("/usr/bin/chromium")
SHOTS = REPO / "out" / "screenshots"
VIOLATIONS = """window.__csp = [];
document.addEventListener('securitypolicyviolation', (e) => window.__csp.push(e.effectiveDirective));"""
EVIL = """<!doctype html><html><body><h1>cute cats</h1>
<iframe id="frame" src="http://127.0.0.1:{port}/"></iframe>
<script>
window.done = [];
fetch("http://127.0.0.1:{port}/stop", {{method: "POST", mode: "no-cors", credentials: "include"}})
  .then(() => done.push("stop answered"), () => done.push("stop failed"));
const ws = new WebSocket("ws://127.0.0.1:{port}/ws");
ws.onopen = () => {{ done.push("ws open"); ws.send(JSON.stringify({{type: "stop"}}));
  ws.send(JSON.stringify({{type: "command", text: "go to the door"}})); }};
ws.onclose = () => done.push("ws closed");
</script></body></html>"""


class Inbox:
    def __init__(self):
        self.items, self.lock = [], threading.Lock()

    def __call__(self, msg, _info):
        with self.lock:
            self.items.append(str(getattr(msg, "data", msg)))

    def snapshot(self) -> list[str]:
        with self.lock:
            return list(self.items)


def _attacker_site(console_port: int) -> tuple[http.server.ThreadingHTTPServer, int]:
    page = EVIL.format(port=console_port).encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server's name)
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(page)

        def log_message(self, *_args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, server.server_address[1]


def test_console_works_under_its_csp_and_an_attacker_page_cannot_drive_it(loopback_endpoint):
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    g = cfg.grounding_node
    stops, commands = Inbox(), Inbox()
    port = free_port()
    env = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([loopback_endpoint]), "MAPG_BUS__LISTEN": "[]",
           "MAPG_BUS__DOMAIN_ID": "37", "MAPG_BUS__MULTICAST_SCOUTING": "false", "MAPG_BUS__NODE_NAME": "console",
           "MAPG_CONSOLE__PASSWORD_HASH": hash_password(PASSWORD), "MAPG_CONSOLE__LOGIN_FAIL_DELAY_S": "0.2"}
    SHOTS.mkdir(parents=True, exist_ok=True)
    with Bus(loopback_bus_config(loopback_endpoint, "probe", True, domain_id=37)) as probe:
        probe.subscribe(g.stop_topic, g.stop_msgtype, stops)
        probe.subscribe(g.command_topic, "std_msgs/msg/String", commands)
        web = subprocess.Popen([sys.executable, "-m", "mapg_robot", "console", "--web", "--port", str(port)],
                               env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        evil, evil_port = _attacker_site(port)
        url = f"http://127.0.0.1:{port}/"
        try:
            wait_for(lambda: web.poll() is not None or page_up(url + "login"), 60, "the web console to start")
            assert web.poll() is None, "the web console exited"
            args = ["--use-fake-device-for-media-stream", "--use-fake-ui-for-media-stream",
                    "--host-resolver-rules=MAP evil.example 127.0.0.1"]
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=args)
                context = browser.new_context(viewport={"width": 1200, "height": 800})
                context.add_init_script(VIOLATIONS)
                page = context.new_page()
                errors: list[str] = []
                page.on("pageerror", lambda e: errors.append(str(e)))

                # the login page under the CSP: its hashed inline style applies, nothing is refused
                page.goto(url)
                assert page.url.endswith("/login")
                assert page.evaluate("getComputedStyle(document.body).backgroundColor") == "rgb(29, 32, 37)"
                page.fill("#password", PASSWORD)
                page.click("#submit")
                wait_js(page, "window.mapgEvents && window.mapgEvents.includes('hello')", 15)
                assert page.evaluate("window.__csp") == []

                # the console under the CSP: a typed command and STOP reach the bus, the mic worklet loads
                page.fill("#command", "go to the fridge")
                page.press("#command", "Enter")
                wait_for(lambda: "go to the fridge" in commands.snapshot(), 20, "the typed command on the bus")
                page.click("#stop")
                wait_for(lambda: len(stops.snapshot()) >= 1, 10, "STOP on the bus")
                page.evaluate("window.mapgMic.start()")
                wait_js(page, "document.getElementById('mic').classList.contains('recording') || "
                              "document.getElementById('speech').textContent.includes('unavailable')", 15)
                assert "unavailable" not in page.inner_text("#speech"), page.inner_text("#speech")
                assert page.evaluate("window.__csp") == [], page.evaluate("window.__csp")
                page.screenshot(path=str(SHOTS / "console_csp.png"))
                # a script injected into the page (an XSS) does not run
                ran = page.evaluate("() => { const s = document.createElement('script'); s.textContent = "
                                    "'window.injected = 1'; document.body.appendChild(s); return window.injected; }")
                assert ran is None
                wait_js(page, "window.__csp.includes('script-src-elem')", 5)

                # an attacker page on another port of the same host: forged STOP, websocket, frame
                attacker = context.new_page()
                attacker.goto(f"http://127.0.0.1:{evil_port}/")
                wait_js(attacker, "done.length >= 2", 15)
                done = attacker.evaluate("done")
                print("the attacker page:", done)
                assert "ws open" not in done and "ws closed" in done, done
                # frame-ancestors 'none': Chromium shows its error page in the frame, not the console's STOP
                wait_for(lambda: len(attacker.frames) > 1 and attacker.frames[1].url.startswith("chrome-error:"), 10,
                      "the framed console to be refused")
                # DNS rebinding: evil.example resolves to 127.0.0.1, the console does not answer to it
                resp = attacker.goto(f"http://evil.example:{port}/")
                assert resp.status == 421 and "does not answer to Host" in attacker.inner_text("body")
                attacker.screenshot(path=str(SHOTS / "console_rebinding_refused.png"))

                page.bring_to_front()  # the operator's STOP still works, and is the only other one on the bus
                page.click("#stop")
                wait_for(lambda: len(stops.snapshot()) >= 2, 10, "the second STOP on the bus")
                assert len(stops.snapshot()) == 2 and commands.snapshot() == ["go to the fridge"]
                browser.close()
            assert not errors, errors
        finally:
            evil.shutdown()
            web.terminate()
            print("web console output:\n", web.communicate(timeout=20)[0][-3000:])
