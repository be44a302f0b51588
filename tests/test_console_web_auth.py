"""Password access to the web console: the scrypt hash in config, `mapg console --hash-password`,
the /login form and its session cookie over real HTTP (plain and TLS), the wrong-password delay and
lockout, logout; and a real headless Chromium logging in to `mapg console --web` (a subprocess)."""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from mapg_robot.console.password import hash_password, parse_hash, verify_password
from tests.console_browser import wait_js
from tests.conftest import REPO, free_port, page_up, loopback_bus_config, self_signed

PASSWORD = "correct horse battery"
TOKEN = "a-long-console-token"
CHROMIUM = Path("/usr/bin/chromium")
SHOTS = REPO / "out" / "screenshots"


@pytest.fixture(scope="module")
def encoded() -> str:
    return hash_password(PASSWORD)


# ------------------------------------------------------------------------------------- the hash
def test_hash_is_salted_scrypt_and_verifies_only_the_password(encoded):
    import base64
    import hashlib

    n, r, p, salt, key = parse_hash(encoded)
    assert encoded.startswith("scrypt$") and PASSWORD not in encoded
    # the stored key is scrypt of the password with the stored salt and parameters (hashlib, independently)
    assert key == hashlib.scrypt(PASSWORD.encode(), salt=salt, n=n, r=r, p=p, dklen=len(key), maxmem=64 << 20)
    assert verify_password(PASSWORD, encoded)
    assert not verify_password(PASSWORD + " ", encoded) and not verify_password("correct horse batterx", encoded)
    assert hash_password(PASSWORD) != encoded  # a new salt every time
    assert not verify_password(PASSWORD, encoded.replace("scrypt$", "bcrypt$"))  # malformed: never a match
    fields = encoded.split("$")
    fields[5] = base64.b64encode(b"\0" * 32).decode()
    assert not verify_password(PASSWORD, "$".join(fields))


def test_bad_hashes_and_short_passwords_are_one_sentence():
    from mapg_robot.config.app import load_config
    from mapg_robot.errors import ConfigError, MapgError

    for bad, words in (("hunter2", "not a scrypt$N$r$p$salt$hash"), ("scrypt$16384$8$1$!!$!!", "malformed"),
                       ("scrypt$1000$8$1$c2FsdHNhbHQ=$" + "a" * 44, "N must be a power of two")):
        with pytest.raises(ConfigError, match="console.password_hash") as exc:
            load_config(None, environ={"MAPG_CONSOLE__PASSWORD_HASH": bad})
        assert words in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(MapgError, match="at least 8 characters"):
        hash_password("short")


def test_hash_password_command_prints_a_hash_of_stdin():
    from typer.testing import CliRunner

    from mapg_robot.cli.main import app

    res = CliRunner().invoke(app, ["console", "--hash-password"], input=PASSWORD + "\n")
    assert res.exit_code == 0, res.output
    line = next(x for x in res.output.splitlines() if x.startswith("scrypt$"))
    assert verify_password(PASSWORD, line) and not verify_password("something else", line)
    short = CliRunner().invoke(app, ["console", "--hash-password"], input="short\n")
    assert short.exit_code == 1 and "at least 8 characters" in str(short.exception)
    both = CliRunner().invoke(app, ["console", "--hash-password", "--web"], input=PASSWORD + "\n")
    assert both.exit_code == 1 and "only prints a hash" in str(both.exception)


def test_serve_refuses_an_open_interface_without_token_or_password(encoded):
    from mapg_robot.config.app import load_config
    from mapg_robot.console.web import serve
    from mapg_robot.errors import MapgError

    cfg = load_config(None, environ={"MAPG_CONSOLE__HOST": "0.0.0.0"})
    with pytest.raises(MapgError, match="with a token or a password"):
        serve(cfg)
    assert load_config(None, environ={"MAPG_CONSOLE__HOST": "0.0.0.0",
                                      "MAPG_CONSOLE__PASSWORD_HASH": encoded}).console.protected


# ------------------------------------------------------------------------------------- HTTP
def _bus_cfg(endpoint: str, name: str, listen: bool):
    return loopback_bus_config(endpoint, name, listen, domain_id=33)


def _session_cookie(resp) -> str:
    return next((h for h in resp.headers.getall("Set-Cookie", []) if h.startswith("mapg_console_session=")), "")


@pytest.mark.parametrize("tls", [False, True])
def test_login_sets_a_strict_session_cookie_and_wrong_passwords_get_nothing(loopback_endpoint, tmp_path, encoded,
                                                                              tls):
    import aiohttp
    from aiohttp import web

    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.console.client import ConsoleClient
    from mapg_robot.console.web import WebConsole, ssl_context

    if tls and shutil.which("openssl") is None:
        pytest.skip("openssl is needed to make a test certificate")
    cfg = load_config(None, environ={})
    cfg.console.password_hash, cfg.console.token = encoded, TOKEN
    cfg.console.login_fail_delay_s, cfg.console.login_max_failures, cfg.console.login_lockout_s = 0.3, 3, 30.0
    if tls:
        cfg.console.tls_cert, cfg.console.tls_key = self_signed(tmp_path)
    port = free_port()
    base = f"{'https' if tls else 'http'}://127.0.0.1:{port}"
    own = {"Origin": base}

    async def run() -> None:
        with Bus(_bus_cfg(loopback_endpoint, "console", True)) as bus:
            client = ConsoleClient(bus, cfg)
            runner = web.AppRunner(WebConsole(cfg, client).app())
            await runner.setup()
            await web.TCPSite(runner, "127.0.0.1", port, ssl_context=ssl_context(cfg)).start()
            try:
                jar = aiohttp.CookieJar(unsafe=True)
                async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False), cookie_jar=jar) as http:
                    async with http.get(base + "/", allow_redirects=False) as r:  # a page load goes to the form
                        assert r.status == 303 and r.headers["Location"] == "/login"
                    for path in ("/static/console.js", "/ws"):
                        async with http.get(base + path) as r:
                            assert r.status == 401 and "not logged in" in await r.text(), path
                    async with http.post(base + "/stop") as r:
                        assert r.status == 401  # no control before the login
                    async with http.get(base + "/login") as r:
                        assert r.status == 200 and 'type="password"' in await r.text()
                    t0 = time.monotonic()
                    async with http.post(base + "/login", data={"password": "wrong horse"}, headers=own) as r:
                        body = await r.text()
                        assert r.status == 401 and "wrong password" in body and not _session_cookie(r)
                    assert time.monotonic() - t0 >= 0.3  # the delay after a wrong password
                    async with http.post(base + "/login", data={"password": PASSWORD},
                                         headers={"Origin": "http://evil.example"}) as r:
                        assert r.status == 403  # a form on another site cannot log the browser in
                    async with http.post(base + "/login", data={"password": PASSWORD}, headers=own,
                                         allow_redirects=False) as r:
                        assert r.status == 303 and r.headers["Location"] == "/"
                        cookie = _session_cookie(r).lower()
                    assert "httponly" in cookie and "samesite=strict" in cookie and ("secure" in cookie) == tls
                    async with http.get(base + "/") as r:
                        assert r.status == 200 and "STOP" in await r.text()
                    async with http.ws_connect(base.replace("http", "ws") + "/ws") as ws:
                        hello = await ws.receive_json(timeout=5)
                        assert hello["type"] == "hello" and hello["login"] is True
                        async with http.post(base + "/logout", headers=own, allow_redirects=False) as r:
                            assert r.status == 303 and r.headers["Location"] == "/login"
                        msg = await ws.receive(timeout=5)
                        while msg.type == aiohttp.WSMsgType.TEXT:  # snapshot events, then the close
                            msg = await ws.receive(timeout=5)
                        assert msg.type in (aiohttp.WSMsgType.CLOSE, aiohttp.WSMsgType.CLOSED)
                    async with http.get(base + "/", allow_redirects=False) as r:
                        assert r.status == 303  # logged out
                # the token keeps working beside the password
                async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(ssl=False)) as fresh:
                    async with fresh.get(base + "/", headers={"Authorization": f"Bearer {TOKEN}"}) as r:
                        assert r.status == 200
                    # a forged session cookie is no session
                    async with fresh.get(base + "/ws", headers={"Cookie": "mapg_console_session=forged"}) as r:
                        assert r.status == 401
                    # 3 wrong passwords lock this address out: then even the right one gets nothing
                    for k in range(3):
                        async with fresh.post(base + "/login", data={"password": f"guess {k}"}, headers=own) as r:
                            assert r.status == (429 if k == 2 else 401)
                    async with fresh.post(base + "/login", data={"password": PASSWORD}, headers=own,
                                          allow_redirects=False) as r:
                        body = await r.text()
                        assert r.status == 429 and "too many wrong passwords" in body and not _session_cookie(r)
            finally:
                await runner.cleanup()
                client.close()

    asyncio.run(run())


# ------------------------------------------------------------------------------------- the browser
def test_browser_logs_in_with_the_password_and_only_then_controls(loopback_endpoint, encoded):
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    stops: list[float] = []
    lock = threading.Lock()
    port = free_port()
    env = {**os.environ, "MAPG_BUS__CONNECT": json.dumps([loopback_endpoint]), "MAPG_BUS__LISTEN": "[]",
           "MAPG_BUS__DOMAIN_ID": "33", "MAPG_BUS__MULTICAST_SCOUTING": "false", "MAPG_BUS__NODE_NAME": "console",
           "MAPG_CONSOLE__PASSWORD_HASH": encoded, "MAPG_CONSOLE__LOGIN_FAIL_DELAY_S": "0.2"}
    SHOTS.mkdir(parents=True, exist_ok=True)
    with Bus(_bus_cfg(loopback_endpoint, "probe", True)) as probe:
        def on_stop(_msg, _info):
            with lock:
                stops.append(time.monotonic())

        probe.subscribe(cfg.grounding_node.stop_topic, cfg.grounding_node.stop_msgtype, on_stop)
        web = subprocess.Popen([sys.executable, "-m", "mapg_robot", "console", "--web", "--port", str(port)],
                               env=env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        url = f"http://127.0.0.1:{port}/"
        try:
            deadline = time.monotonic() + 30
            while not page_up(url + "login"):
                assert web.poll() is None and time.monotonic() < deadline, "the web console did not start"
                time.sleep(0.1)
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True)
                page = browser.new_page(viewport={"width": 1200, "height": 800})
                errors: list[str] = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.goto(url)
                assert page.url.endswith("/login")
                assert page.evaluate("fetch('/stop', {method: 'POST'}).then(r => r.status)") == 401

                page.fill("#password", "not the password")
                page.click("#submit")
                page.wait_for_load_state()
                assert page.url.endswith("/login") and "wrong password" in page.inner_text("#message")
                assert page.evaluate("typeof window.mapgEvents") == "undefined"  # no console, no websocket
                page.screenshot(path=str(SHOTS / "console_login_wrong.png"))

                page.fill("#password", PASSWORD)
                page.click("#submit")
                wait_js(page, "window.mapgEvents && window.mapgEvents.includes('hello')", 15)
                assert page.url == url and page.is_visible("#logout")
                cookies = {c["name"]: c for c in page.context.cookies()}
                session = cookies["mapg_console_session"]
                assert session["httpOnly"] and session["sameSite"] == "Strict"
                assert page.evaluate("document.cookie") == ""  # HttpOnly: the page's scripts cannot read it
                t0 = time.monotonic()
                page.click("#stop")
                deadline = time.monotonic() + 5
                while not [t for t in stops if t >= t0]:
                    assert time.monotonic() < deadline, "STOP after the login did not reach the bus"
                    time.sleep(0.02)
                page.screenshot(path=str(SHOTS / "console_login_ok.png"))

                page.click("#logout")
                page.wait_for_url("**/login", timeout=10_000)
                assert page.evaluate("fetch('/stop', {method: 'POST'}).then(r => r.status)") == 401
                browser.close()
            assert not errors, errors
        finally:
            web.terminate()
            print("web console output:\n", web.communicate(timeout=20)[0][-3000:])
