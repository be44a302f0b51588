"""Console hardening over real HTTP (issue 16 item 2): the lockout holds under concurrent guessing (per
address and per account), foreign Host / Origin are refused (DNS rebinding, CSRF) for the page, the
websocket, POST /stop and commands while loopback works, and security headers are on every response.
The browser half (a real Chromium against `mapg console --web`) is tests/test_console_web_csp.py."""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
import time

import pytest

from mapg_robot.console.password import hash_password
from tests.conftest import free_port, loopback_bus_config

PASSWORD = "correct horse battery"
HEADERS = ("Content-Security-Policy", "X-Frame-Options", "X-Content-Type-Options", "Referrer-Policy")


class Inbox:
    """Messages of one bus topic, in arrival order."""

    def __init__(self):
        self.items, self.lock = [], threading.Lock()

    def __call__(self, msg, _info):
        with self.lock:
            self.items.append(msg)

    def texts(self) -> list[str]:
        with self.lock:
            return [str(getattr(m, "data", m)) for m in self.items]


async def _until(pred, timeout_s: float, what: str, step_s: float = 0.02):
    deadline = time.monotonic() + timeout_s
    while not (got := pred()):
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        await asyncio.sleep(step_s)
    return got


@contextlib.asynccontextmanager
async def _console(endpoint: str, cfg, probe_boxes: dict | None = None):
    """A real WebConsole on 127.0.0.1 (its bus listens on `endpoint`); yields (base url, console, port)."""
    from aiohttp import web

    from mapg_robot.bus.session import Bus
    from mapg_robot.console.client import ConsoleClient
    from mapg_robot.console.web import WebConsole

    port = free_port()
    with Bus(loopback_bus_config(endpoint, "console", True, domain_id=36)) as bus:
        for (topic, msgtype), box in (probe_boxes or {}).items():
            bus.subscribe(topic, msgtype, box)
        client = ConsoleClient(bus, cfg)
        console = WebConsole(cfg, client)
        runner = web.AppRunner(console.app())
        await runner.setup()
        await web.TCPSite(runner, "127.0.0.1", port).start()
        try:
            yield f"http://127.0.0.1:{port}", console, port
        finally:
            await runner.cleanup()
            client.close()


def _cfg(**console):
    from mapg_robot.config.app import load_config

    cfg = load_config(None, environ={})
    for k, v in console.items():
        setattr(cfg.console, k, v)
    return cfg


def _slow_hash() -> str:
    """A hash whose check takes ~1 s (scrypt p=8): the window in which concurrent guesses used to slip by."""
    return hash_password(PASSWORD, p=8)


async def _login(base: str, password: str, source: str) -> tuple[int, str]:
    import aiohttp

    conn = aiohttp.TCPConnector(local_addr=(source, 0), force_close=True)
    async with aiohttp.ClientSession(connector=conn) as http:
        async with http.post(base + "/login", data={"password": password}, headers={"Origin": base},
                             allow_redirects=False) as r:
            return r.status, await r.text()


# ------------------------------------------------------------------------------------- the lockout
def test_concurrent_guesses_from_one_address_are_bound_by_the_lockout(loopback_endpoint):
    cfg = _cfg(password_hash=_slow_hash(), login_max_failures=5, login_lockout_s=60.0, login_fail_delay_s=0.2,
               login_account_max_failures=100)

    async def run() -> None:
        async with _console(loopback_endpoint, cfg) as (base, console, _port):
            auth = console.auth
            wrong = [asyncio.ensure_future(_login(base, f"guess {k}", "127.0.0.2")) for k in range(50)]
            # the 5 slots are taken by checks in flight (each hash takes ~1 s): the right password now
            await _until(lambda: auth.checks >= 5, 30, "five password checks to start")
            in_flight = auth.throttle.locked_for("127.0.0.2") is None
            status, body = await _login(base, PASSWORD, "127.0.0.2")
            assert status == 429 and "too many wrong passwords from 127.0.0.2" in body, body
            results = await asyncio.gather(*wrong)
            print(f"50 concurrent wrong passwords + the right one: {auth.checks} hashed "
                  f"(the right one was refused {'while 5 checks were in flight' if in_flight else 'after the lock'})")
            assert auth.checks == 5  # at most login_max_failures hashed; the other 45 and the right one: none
            assert {s for s, _ in results} <= {401, 429}
            assert sum(1 for s, b in results if "wrong password;" in b) <= 5
            status, body = await _login(base, PASSWORD, "127.0.0.2")  # still locked: the right one gets nothing
            assert status == 429 and "try again in" in body
            assert auth.checks == 5
            status, _ = await _login(base, PASSWORD, "127.0.0.3")  # another address is not locked out
            assert status == 303 and auth.checks == 6

    asyncio.run(run())


def test_one_account_guessed_from_many_addresses_is_locked_for_all(loopback_endpoint):
    cfg = _cfg(password_hash=_slow_hash(), login_max_failures=5, login_lockout_s=60.0, login_fail_delay_s=0.2,
               login_account_max_failures=8)

    async def run() -> None:
        async with _console(loopback_endpoint, cfg) as (base, console, _port):
            sources = [f"127.0.0.{10 + k}" for k in range(30)]
            results = await asyncio.gather(*(_login(base, f"guess from {s}", s) for s in sources))
            print(f"30 addresses, one wrong password each, concurrently: {console.auth.checks} hashed")
            assert console.auth.checks == 8  # login_account_max_failures, not 30
            assert sum(1 for s, _ in results if s == 429) >= 22
            status, body = await _login(base, PASSWORD, "127.0.0.99")  # a fresh address, the right password
            assert status == 429 and "locked for everyone" in body, body
            assert console.auth.checks == 8

    asyncio.run(run())


def test_throttle_slots_are_reserved_before_the_check():
    from mapg_robot.console.auth import Throttle

    t = Throttle(max_failures=3, lockout_s=30.0, account_max_failures=10)
    assert [t.reserve("a") for _ in range(3)] == [None, None, None]
    scope, left = t.reserve("a")  # three checks in flight fill the address's budget: refused before hashing
    assert scope == "address" and left == 30.0 and t.locked_for("a") is None
    t.release("a")  # a check that never ran (no form): its slot comes back
    assert t.reserve("a") is None
    for _ in range(3):
        t.failed("a")
    assert t.locked_for("a")[0] == "address" and t.reserve("a")[0] == "address"
    assert t.reserve("b") is None
    t.succeeded("b")
    assert t.locked_for("b") is None


# ------------------------------------------------------------------------------------- Host and Origin
def test_hosts_allowed_by_default_and_by_config():
    from mapg_robot.config.app import load_config
    from mapg_robot.console.guard import Guard
    from mapg_robot.errors import ConfigError

    g = Guard(_cfg().console)
    for host in ("localhost:8080", "127.0.0.1:8080", "[::1]:8080", "LOCALHOST:8080", "localhost"):
        assert g.allowed_host(host, 8080), host
    for host in ("evil.example:8080", "localhost:9000", "127.0.0.2:8080", "", None, "localhost:8080/x",
                 "user@localhost:8080", "127.0.0.1.evil.example:8080", "[::2]:8080"):
        assert not g.allowed_host(host, 8080), host
    g = Guard(_cfg(host="0.0.0.0", allowed_hosts=["robot.lan", "localhost:9000"]).console)
    assert g.allowed_host("robot.lan:8080", 8080) and g.allowed_host("localhost:9000", 8080)
    assert not g.allowed_host("robot.lan:9000", 8080) and not g.allowed_host("0.0.0.0:8080", 8080)
    assert Guard(_cfg(host="10.0.0.5").console).allowed_host("10.0.0.5:8080", 8080)
    cfg = load_config(None, environ={"MAPG_CONSOLE__ALLOWED_HOSTS": '["Robot.LAN", "[fd00::5]:443"]'})
    assert cfg.console.allowed_hosts == ["robot.lan", "[fd00::5]:443"]
    for bad in ("http://robot.lan", "robot.lan/console", "*.lan", "fd00::5"):
        with pytest.raises(ConfigError, match="allowed_hosts") as exc:
            load_config(None, environ={"MAPG_CONSOLE__ALLOWED_HOSTS": json.dumps([bad])})
        assert "not a host name" in str(exc.value) and "\n" not in str(exc.value)


def test_foreign_host_and_origin_are_refused_and_loopback_works(loopback_endpoint):
    import aiohttp

    cfg = _cfg(allowed_hosts=["robot.lan"])
    g = cfg.grounding_node
    stops, commands = Inbox(), Inbox()
    boxes = {(g.stop_topic, g.stop_msgtype): stops, (g.command_topic, "std_msgs/msg/String"): commands}

    async def run() -> None:
        async with _console(loopback_endpoint, cfg, boxes) as (base, _console_, port):
            ws_url = base.replace("http", "ws") + "/ws"
            evil = f"evil.example:{port}"
            async with aiohttp.ClientSession() as http:
                # DNS rebinding: the page, a static file, the websocket and STOP under a foreign name
                for method, path in (("GET", "/"), ("GET", "/static/console.js"), ("POST", "/stop"),
                                     ("GET", "/login")):
                    async with http.request(method, base + path, headers={"Host": evil}) as r:
                        body = await r.text()
                        assert r.status == 421 and "does not answer to Host" in body, (method, path, body)
                        assert all(h in r.headers for h in HEADERS)
                for headers in ({"Host": evil, "Origin": f"http://{evil}"}, {"Host": f"localhost:{port + 1}"}):
                    with pytest.raises(aiohttp.WSServerHandshakeError) as exc:
                        await http.ws_connect(ws_url, headers=headers)
                    assert exc.value.status == 421
                # CSRF: another origin's websocket (a command), a forged stop, a cross-site fetch
                for origin in (f"http://{evil}", f"http://localhost:{port}", "null", f"http://127.0.0.1:{port + 1}"):
                    with pytest.raises(aiohttp.WSServerHandshakeError) as exc:
                        await http.ws_connect(ws_url, headers={"Origin": origin})
                    assert exc.value.status == 403, origin
                    async with http.post(base + "/stop", headers={"Origin": origin}) as r:
                        assert r.status == 403 and "only accepted from the console's own page" in await r.text()
                async with http.post(base + "/stop", headers={"Sec-Fetch-Site": "cross-site"}) as r:
                    assert r.status == 403
                async with http.post(base + "/logout", headers={"Origin": f"http://{evil}"}) as r:
                    assert r.status == 403
                # loopback names work: the page, and headers on everything
                for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"[::1]:{port}", f"robot.lan:{port}"):
                    async with http.get(base + "/", headers={"Host": host}) as r:
                        assert r.status == 200 and "STOP" in await r.text(), host
                        csp = r.headers["Content-Security-Policy"]
                        assert "script-src 'self';" in csp and "frame-ancestors 'none'" in csp
                        assert "'unsafe-inline'" not in csp and f"ws://{host}" in csp
                        assert r.headers["X-Frame-Options"] == "DENY"
                        assert r.headers["X-Content-Type-Options"] == "nosniff"
                        assert r.headers["Referrer-Policy"] == "same-origin"
                for path in ("/static/console.js", "/static/tap-worklet.js", "/nope"):
                    async with http.get(base + path) as r:
                        assert all(h in r.headers for h in HEADERS), path
                # the page's own origin: a command and STOP over the websocket, and POST /stop
                async with http.ws_connect(ws_url, headers={"Origin": base}) as ws:
                    assert (await ws.receive_json(timeout=5))["type"] == "hello"
                    await ws.send_json({"type": "command", "text": "go to the fridge"})
                    await _until(lambda: "go to the fridge" in commands.texts(), 15, "the command on the bus")
                    await ws.send_json({"type": "stop"})
                    await _until(lambda: len(stops.items) >= 1, 10, "the websocket STOP on the bus")
                async with http.post(base + "/stop", headers={"Origin": base, "Sec-Fetch-Site": "same-origin"}) as r:
                    assert r.status == 200
                async with http.post(base + "/stop") as r:  # curl, a script: no browser, no Origin
                    assert r.status == 200
                await _until(lambda: len(stops.items) >= 3, 10, "the two HTTP STOPs on the bus")
            # the refused ones published nothing (one publisher, in order: they would have come first)
            assert len(stops.items) == 3 and commands.texts() == ["go to the fridge"]

    asyncio.run(run())


def test_the_login_page_style_is_allowed_by_its_hash():
    import base64
    import hashlib
    import re

    from mapg_robot.console.guard import STATIC, STYLE_SRC

    style = re.search(r"<style>(.*?)</style>", (STATIC / "login.html").read_text(), re.S).group(1)
    digest = base64.b64encode(hashlib.sha256(style.encode()).digest()).decode()
    assert f"'sha256-{digest}'" in STYLE_SRC
    for page in ("index.html", "login.html"):  # no inline script, no inline handlers, no style attributes
        text = (STATIC / page).read_text()
        assert not re.search(r"<script(?![^>]*\bsrc=)", text) and not re.search(r"\son[a-z]+=", text)
        assert "style=" not in text
    assert "createObjectURL" not in (STATIC / "console.js").read_text()
