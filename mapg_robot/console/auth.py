"""Who may use the web console: the token, the password login and its sessions, the same-origin rule, TLS.

- `console.token`: `?token=` on the page load (then an HttpOnly cookie), the cookie, or
  `Authorization: Bearer`; compared in constant time.
- `console.password_hash`: GET `/login` is a form; POST `/login` checks the password against the
  scrypt hash (console/password.py, off the event loop) and sets a random session cookie
  (HttpOnly, SameSite=Strict, Secure under TLS) that lasts `session_ttl_s`; POST `/logout` ends it.
  Every wrong password waits `login_fail_delay_s`; `login_max_failures` of them from one address
  lock it out for `login_lockout_s` (the right password included) — one sentence each, no control.
- Nothing configured: open (the console then binds loopback only, see web.serve).
"""

from __future__ import annotations

import asyncio
import hmac
import html
import secrets
import ssl
import time
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from aiohttp import web

from mapg_robot.console.password import verify_password
from mapg_robot.errors import MapgError

COOKIE = "mapg_console_token"
SESSION_COOKIE = "mapg_console_session"
LOGIN_PAGE = Path(__file__).resolve().parent / "static" / "login.html"
OPEN_PATHS = frozenset({"/login", "/favicon.ico"})
UNAUTHORIZED = "wrong or missing console token: open the page as {scheme}://<host>:<port>/?token=<console.token>"
NOT_LOGGED_IN = "not logged in: open {scheme}://<host>:<port>/login and enter the console password"
WRONG_PASSWORD = "wrong password; nothing can be controlled until the right one is given"
LOCKED = "too many wrong passwords from {who}: try again in {s} s"


def check_token(request: web.Request, token: str | None) -> bool:
    """True when no token is configured or the request carries it (query, cookie or Bearer header)."""
    if token is None:
        return True
    auth = request.headers.get("Authorization", "")
    given = [request.query.get("token"), request.cookies.get(COOKIE),
             auth[7:] if auth.lower().startswith("bearer ") else None]
    return any(g is not None and hmac.compare_digest(g.encode(), token.encode()) for g in given)


def same_origin(request: web.Request) -> bool:
    """A request whose Origin (when sent) is this server (host and port as the browser sees them)."""
    origin = request.headers.get("Origin")
    return origin is None or urlsplit(origin).netloc == request.host


class Sessions:
    """Random session ids -> expiry (monotonic s), in memory: a restart logs everybody out."""

    def __init__(self, ttl_s: float):
        self.ttl_s = ttl_s
        self._expiry: dict[str, float] = {}

    def new(self) -> str:
        now = time.monotonic()
        self._expiry = {k: t for k, t in self._expiry.items() if t > now}
        sid = secrets.token_urlsafe(32)
        self._expiry[sid] = now + self.ttl_s
        return sid

    def valid(self, sid: str | None) -> bool:
        if not sid:
            return False
        # constant time over the ids: a timing difference must not reveal a prefix of a live session
        match = [k for k in list(self._expiry) if hmac.compare_digest(k.encode(), sid.encode())]
        return bool(match) and self._expiry.get(match[0], 0.0) > time.monotonic()

    def drop(self, sid: str | None) -> None:
        self._expiry.pop(sid or "", None)


class Throttle:
    """Wrong passwords per client address: after `max_failures` the address waits `lockout_s`."""

    def __init__(self, max_failures: int, lockout_s: float):
        self.max_failures, self.lockout_s = max_failures, lockout_s
        self._fails: dict[str, int] = {}
        self._until: dict[str, float] = {}

    def locked_for(self, who: str) -> float:
        """Seconds of lockout left for `who` (0 = may try)."""
        return max(0.0, self._until.get(who, 0.0) - time.monotonic())

    def failed(self, who: str) -> None:
        if len(self._fails) > 10_000:  # many addresses guessing: forget those not locked out now
            now = time.monotonic()
            self._fails = {k: v for k, v in self._fails.items() if self._until.get(k, 0.0) > now}
            self._until = {k: t for k, t in self._until.items() if t > now}
        n = self._fails.get(who, 0) + 1
        if n >= self.max_failures:
            self._until[who], n = time.monotonic() + self.lockout_s, 0
        self._fails[who] = n

    def succeeded(self, who: str) -> None:
        self._fails.pop(who, None)
        self._until.pop(who, None)


class ConsoleAuth:
    """Access checks and the /login, /logout handlers for one console (`cfg.console`)."""

    def __init__(self, c: Any):
        self.c = c
        self.tls = c.tls_cert is not None
        self.sessions = Sessions(c.session_ttl_s)
        self.throttle = Throttle(c.login_max_failures, c.login_lockout_s)

    @property
    def password(self) -> bool:
        return self.c.password_hash is not None

    def session_of(self, request: web.Request) -> str | None:
        sid = request.cookies.get(SESSION_COOKIE)
        return sid if self.password and self.sessions.valid(sid) else None

    def allowed(self, request: web.Request) -> bool:
        """True when the request may use the console (open, a valid token, or a live session)."""
        if not self.c.protected or request.path in OPEN_PATHS:
            return True
        if self.c.token is not None and check_token(request, self.c.token):
            return True
        return self.session_of(request) is not None

    def refusal(self, request: web.Request) -> web.HTTPException:
        """What a request without access gets: the login page for a page load, else 401 + one sentence."""
        scheme = "https" if self.tls else "http"
        if self.password and request.method == "GET" and request.path == "/":
            return web.HTTPSeeOther("/login")
        text = NOT_LOGGED_IN if self.password else UNAUTHORIZED
        extra = " (or use ?token=<console.token>)" if self.password and self.c.token is not None else ""
        return web.HTTPUnauthorized(text=text.format(scheme=scheme) + extra + "\n")

    def set_token_cookie(self, request: web.Request, resp: web.StreamResponse) -> None:
        if self.c.token is not None and request.query.get("token") and check_token(request, self.c.token):
            resp.set_cookie(COOKIE, self.c.token, httponly=True, samesite="Strict", secure=self.tls)

    # -- handlers ------------------------------------------------------------------------------
    async def login_page(self, request: web.Request, message: str = "", status: int = 200) -> web.Response:
        if not self.password:
            raise web.HTTPNotFound(text="this console has no password login (console.password_hash is not set)\n")
        page = LOGIN_PAGE.read_text(encoding="utf-8").replace("<!--message-->", html.escape(message))
        return web.Response(text=page, status=status, content_type="text/html",
                            headers={"Cache-Control": "no-store"})

    async def login(self, request: web.Request) -> web.Response:
        if not self.password:
            raise web.HTTPNotFound(text="this console has no password login (console.password_hash is not set)\n")
        if not same_origin(request):
            raise web.HTTPForbidden(text="logins are only accepted from the console's own login page\n")
        who = request.remote or "?"
        left = self.throttle.locked_for(who)
        if left > 0:
            return await self.login_page(request, LOCKED.format(who=who, s=int(left) + 1), 429)
        form = await request.post()
        given = form.get("password")
        ok = isinstance(given, str) and await asyncio.get_running_loop().run_in_executor(
            None, verify_password, given, self.c.password_hash)
        if not ok:
            self.throttle.failed(who)
            await asyncio.sleep(self.c.login_fail_delay_s)
            left = self.throttle.locked_for(who)
            msg = LOCKED.format(who=who, s=int(left) + 1) if left > 0 else WRONG_PASSWORD
            return await self.login_page(request, msg, 429 if left > 0 else 401)
        self.throttle.succeeded(who)
        resp = web.Response(status=303, headers={"Location": "/", "Cache-Control": "no-store"})
        resp.set_cookie(SESSION_COOKIE, self.sessions.new(), httponly=True, samesite="Strict", secure=self.tls,
                        max_age=int(self.c.session_ttl_s), path="/")
        return resp

    def logout(self, request: web.Request) -> str | None:
        """End the request's session; returns its id (the caller closes its websockets)."""
        sid = request.cookies.get(SESSION_COOKIE)
        self.sessions.drop(sid)
        return sid


def ssl_context(cfg: Any) -> ssl.SSLContext | None:
    """TLS from console.tls_cert / tls_key, or None; MapgError when the files do not load."""
    c = cfg.console
    if c.tls_cert is None:
        return None
    ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    try:
        ctx.load_cert_chain(str(c.tls_cert), str(c.tls_key))
    except (OSError, ssl.SSLError) as exc:
        raise MapgError(f"cannot load the console TLS certificate {c.tls_cert} / key {c.tls_key}: {exc}") from None
    return ctx
