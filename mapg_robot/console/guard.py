"""What the web console answers to: the Host and Origin allow-lists (DNS rebinding, CSRF) and security headers.

- **Host**: every request's `Host` must name the console: localhost, 127.0.0.1 or [::1] with the
  port the console listens on, the interface it binds (`console.host`, unless 0.0.0.0 / ::), or an
  entry of `console.allowed_hosts` (`name`: with the console's port or none; `name:port`: that port
  exactly, for an SSH tunnel or a reverse proxy). Anything else gets 421 and one sentence: a page
  from evil.example whose name was re-pointed at 127.0.0.1 (DNS rebinding) sends
  `Host: evil.example:PORT` and reaches nothing, not even the page.
- **Origin** (CSRF): a websocket handshake and every request other than GET / HEAD / OPTIONS that
  carries `Origin` must come from the page's own origin (Origin's host:port = Host); `Origin: null`
  and a `Sec-Fetch-Site` other than same-origin / none are refused with 403. A request with
  neither header is not a browser's (curl, scripts) and passes on to the token / login check. The
  session and token cookies are SameSite=Strict (console/auth.py), so another site's page sends
  none either. The operator's own STOP (a websocket message, or POST /stop from the page) carries
  its own origin and is never refused; only a stop forged by another site's page is.
- **Headers** on every response: a Content-Security-Policy without inline script (the login
  page's one inline `<style>` is allowed by its SHA-256), frame-ancestors 'none' and
  X-Frame-Options DENY (no clickjacking of STOP), nosniff, Referrer-Policy same-origin (with
  no-referrer Chromium sends `Origin: null` on the page's own form posts; same-origin still keeps a
  `?token=` URL from other sites), no camera / geolocation.
"""

from __future__ import annotations

import base64
import hashlib
import re
from pathlib import Path
from typing import Any, Callable
from urllib.parse import urlsplit

from aiohttp import hdrs, web

from mapg_robot.config.console import host_entry

STATIC = Path(__file__).resolve().parent / "static"
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
WILDCARD_BINDS = ("", "0.0.0.0", "::", "[::]")
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
BAD_HOST = ("this console does not answer to Host {host!r}: open it as localhost, 127.0.0.1 or [::1], or add "
            "the name to console.allowed_hosts\n")
BAD_ORIGIN = ("{what} are only accepted from the console's own page (Origin {origin!r}, Sec-Fetch-Site "
              "{site!r}, Host {host!r})\n")


def inline_style_hashes(page: Path) -> list[str]:
    """CSP sources ('sha256-...') of the inline <style> blocks of `page`."""
    blocks = re.findall(r"<style>(.*?)</style>", page.read_text(encoding="utf-8"), re.S)
    return [f"'sha256-{base64.b64encode(hashlib.sha256(b.encode()).digest()).decode()}'" for b in blocks]


STYLE_SRC = " ".join(["'self'", *inline_style_hashes(STATIC / "login.html")])


def split_host(entry: str) -> tuple[str, int | None]:
    """('name', port or None) of a normalised host[:port] ('[::1]:80' -> ('[::1]', 80))."""
    if entry.endswith("]") or ":" not in entry:
        return entry, None
    name, _, port = entry.rpartition(":")
    return name, int(port)


class Guard:
    """Host / Origin checks (an aiohttp middleware) and security headers (an on_response_prepare hook)."""

    def __init__(self, c: Any):
        self.names: set[str] = set(LOOPBACK_NAMES)  # with the console's own port (or none)
        self.pinned: set[str] = set()  # "name:port": that port exactly
        bind = str(c.host).strip().lower()
        if bind not in WILDCARD_BINDS:
            self.names.add(host_entry(f"[{bind}]" if ":" in bind and not bind.startswith("[") else bind))
        for entry in c.allowed_hosts:
            (self.pinned if split_host(entry)[1] is not None else self.names).add(entry)

    def allowed_host(self, host: str | None, local_port: int | None) -> bool:
        """True when `host` (a Host header) names this console listening on `local_port`."""
        try:
            name, port = split_host(host_entry(host or ""))
        except ValueError:
            return False
        if port is None:
            return name in self.names or f"{name}:80" in self.pinned or f"{name}:443" in self.pinned
        return (name in self.names and port == local_port) or f"{name}:{port}" in self.pinned

    @staticmethod
    def same_origin(request: web.Request) -> bool:
        """True unless the request carries browser evidence (Origin, Sec-Fetch-Site) of another origin."""
        origin, site = request.headers.get(hdrs.ORIGIN), request.headers.get("Sec-Fetch-Site")
        if site is not None and site.lower() not in ("same-origin", "none"):
            return False
        if origin is None:
            return True
        parts = urlsplit(origin.strip())
        host = request.headers.get(hdrs.HOST, "")
        return parts.scheme in ("http", "https") and parts.netloc.lower() == host.lower() and parts.path in ("", "/")

    @web.middleware
    async def middleware(self, request: web.Request, handler: Callable) -> web.StreamResponse:
        host = request.headers.get(hdrs.HOST)
        sock = request.transport.get_extra_info("sockname") if request.transport is not None else None
        if not self.allowed_host(host, sock[1] if sock else None):
            raise web.HTTPMisdirectedRequest(text=BAD_HOST.format(host=host))
        upgrade = request.headers.get(hdrs.UPGRADE, "").lower() == "websocket"
        if (upgrade or request.method not in SAFE_METHODS) and not self.same_origin(request):
            what = "websockets" if upgrade else f"{request.method} {request.path} requests"
            raise web.HTTPForbidden(text=BAD_ORIGIN.format(what=what, origin=request.headers.get(hdrs.ORIGIN),
                                                           site=request.headers.get("Sec-Fetch-Site"), host=host))
        return await handler(request)

    @staticmethod
    async def headers(request: web.Request, response: web.StreamResponse) -> None:
        """Security headers on every response (pages, static files, errors, the websocket handshake)."""
        host = request.headers.get(hdrs.HOST, "")
        sockets = f" ws://{host} wss://{host}" if host and re.fullmatch(r"[A-Za-z0-9.:\[\]-]+", host) else ""
        csp = ("default-src 'none'; script-src 'self'; style-src " + STYLE_SRC + "; img-src 'self' data:; "
               f"connect-src 'self'{sockets}; form-action 'self'; frame-ancestors 'none'; base-uri 'none'; "
               "object-src 'none'")
        for name, value in (("Content-Security-Policy", csp), ("X-Frame-Options", "DENY"),
                            ("X-Content-Type-Options", "nosniff"), ("Referrer-Policy", "same-origin"),
                            ("Cross-Origin-Opener-Policy", "same-origin"),
                            ("Cross-Origin-Resource-Policy", "same-origin"),
                            ("Permissions-Policy", "microphone=(self), camera=(), geolocation=()")):
            response.headers.setdefault(name, value)
