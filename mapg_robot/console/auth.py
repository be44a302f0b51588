"""Who may use the web console: the token, the password login and its sessions, the same-origin rule, TLS.

- `console.token`: `?token=` on the page load (then an HttpOnly cookie), the cookie, or
  `Authorization: Bearer`; compared in constant time.
- `console.password_hash`: GET `/login` is a form; POST `/login` checks the password against the
  scrypt hash (console/password.py, off the event loop) and sets a random session cookie
  (HttpOnly, SameSite=Strict, Secure under TLS) that lasts `session_ttl_s`; POST `/logout` ends it.
  Every wrong password waits `login_fail_delay_s`; `login_max_failures` of them from one address,
  or `login_account_max_failures` from all addresses together, lock the address (the login) out for
  `login_lockout_s` (the right password included) — one sentence each, no control. A check is
  counted before the form is read and hashed (`Throttle.reserve`), so concurrent guesses are bound
  by the same limits as sequential ones.
- Nothing configured: open (the console then binds loopback only, see web.serve).
"""

from __future__ import annotations

import asyncio
import hmac
import html
import secrets
import ssl
import threading
import time
from pathlib import Path
from typing import Any

from aiohttp import web

from mapg_robot.console.guard import Guard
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
ACCOUNT_LOCKED = "too many wrong passwords from several addresses: the login is locked for everyone for {s} s"
ACCOUNT = "account"  # the console has one password: one account


def check_token(request: web.Request, token: str | None) -> bool:
    """True when no token is configured or the request carries it (query, cookie or Bearer header)."""
    if token is None:
        return True
    auth = request.headers.get("Authorization", "")
    given = [request.query.get("token"), request.cookies.get(COOKIE),
             auth[7:] if auth.lower().startswith("bearer ") else None]
    return any(g is not None and hmac.compare_digest(g.encode(), token.encode()) for g in given)


def same_origin(request: web.Request) -> bool:
    """A request whose Origin (when sent) is this server's Host and whose Sec-Fetch-Site is not another site."""
    return Guard.same_origin(request)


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
    """Password checks per client address and for the (one) account, counted *before* the slow hash.

    `reserve` takes an attempt slot for the address and the account under a lock, atomically; a
    slot is free while wrong passwords + checks in flight < the limit, so N concurrent guesses
    cannot all pass a "not locked yet" test during the ~50 ms scrypt. `failed` turns the slot into a
    wrong password (the limit-th locks the scope out for `lockout_s`, the right password included);
    `succeeded` frees it and forgets the address's failures; `release` frees it unused.
    """

    def __init__(self, max_failures: int, lockout_s: float, account_max_failures: int):
        self.lockout_s = lockout_s
        self._limit = {"address": max_failures, "account": account_max_failures}
        self._lock = threading.Lock()
        self._fails: dict[str, int] = {}
        self._busy: dict[str, int] = {}
        self._until: dict[str, float] = {}

    @staticmethod
    def _keys(who: str) -> tuple[tuple[str, str], ...]:
        return ("address", f"address {who}"), ("account", ACCOUNT)

    def locked_for(self, who: str) -> tuple[str, float] | None:
        """(scope, seconds left) when `who` or the account is locked out now, else None."""
        with self._lock:
            return self._held(who, time.monotonic(), busy=False)

    def _held(self, who: str, now: float, busy: bool) -> tuple[str, float] | None:
        for scope, key in self._keys(who):
            left = self._until.get(key, 0.0) - now
            if left > 0:
                return scope, left
            if busy and self._fails.get(key, 0) + self._busy.get(key, 0) >= self._limit[scope]:
                return scope, self.lockout_s  # the checks in flight use up what is left
        return None

    def reserve(self, who: str) -> tuple[str, float] | None:
        """Take one check for `who` (None: go ahead, then failed / succeeded / release), else (scope, s to wait)."""
        with self._lock:
            now = time.monotonic()
            if len(self._fails) + len(self._until) > 20_000:  # many addresses guessing: forget the idle ones
                keep = {k for k, t in self._until.items() if t > now} | {k for k, n in self._busy.items() if n}
                self._fails = {k: v for k, v in self._fails.items() if k in keep or k == ACCOUNT}
                self._until = {k: t for k, t in self._until.items() if k in keep}
            held = self._held(who, now, busy=True)
            if held is None:
                for _scope, key in self._keys(who):
                    self._busy[key] = self._busy.get(key, 0) + 1
            return held

    def _done(self, who: str, wrong: bool) -> None:
        now = time.monotonic()
        for scope, key in self._keys(who):
            n = self._busy.get(key, 0) - 1
            if n > 0:
                self._busy[key] = n
            else:
                self._busy.pop(key, None)
            if wrong:
                self._fails[key] = self._fails.get(key, 0) + 1
                if self._fails[key] >= self._limit[scope]:
                    self._until[key], self._fails[key] = now + self.lockout_s, 0

    def failed(self, who: str) -> None:
        with self._lock:
            self._done(who, wrong=True)

    def release(self, who: str) -> None:
        with self._lock:
            self._done(who, wrong=False)

    def succeeded(self, who: str) -> None:
        with self._lock:
            self._done(who, wrong=False)
            self._fails.pop(f"address {who}", None)


class ConsoleAuth:
    """Access checks and the /login, /logout handlers for one console (`cfg.console`)."""

    def __init__(self, c: Any):
        self.c = c
        self.tls = c.tls_cert is not None
        self.sessions = Sessions(c.session_ttl_s)
        self.throttle = Throttle(c.login_max_failures, c.login_lockout_s, c.login_account_max_failures)
        self.checks = 0  # passwords hashed and compared (the lockout bounds it; tests read it)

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
        held = self.throttle.reserve(who)  # before reading the form and hashing: concurrent guesses count
        if held is not None:
            return await self.login_page(request, _locked(who, held), 429)
        ok: bool | None = None
        try:
            given = (await request.post()).get("password")
            ok = False
            if isinstance(given, str):
                self.checks += 1
                ok = await asyncio.get_running_loop().run_in_executor(None, verify_password, given,
                                                                      self.c.password_hash)
        finally:
            (self.throttle.release if ok is None else self.throttle.succeeded if ok else self.throttle.failed)(who)
        if not ok:
            await asyncio.sleep(self.c.login_fail_delay_s)
            held = self.throttle.locked_for(who)
            return await self.login_page(request, _locked(who, held) if held else WRONG_PASSWORD,
                                         429 if held else 401)
        resp = web.Response(status=303, headers={"Location": "/", "Cache-Control": "no-store"})
        resp.set_cookie(SESSION_COOKIE, self.sessions.new(), httponly=True, samesite="Strict", secure=self.tls,
                        max_age=int(self.c.session_ttl_s), path="/")
        return resp

    def logout(self, request: web.Request) -> str | None:
        """End the request's session; returns its id (the caller closes its websockets)."""
        sid = request.cookies.get(SESSION_COOKIE)
        self.sessions.drop(sid)
        return sid


def _locked(who: str, held: tuple[str, float]) -> str:
    scope, left = held
    return (LOCKED if scope == "address" else ACCOUNT_LOCKED).format(who=who, s=int(left) + 1)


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
