"""The web teleop console: an aiohttp page + websocket in front of a `ConsoleClient`.

`mapg console --web` serves `static/` (HTML, JS modules, CSS; no CDN, no build step) and one websocket
`/ws`. Server -> browser: JSON events (`map`, `density`, `pose`, `graph`, `candidates`, `path`,
`trajectory`, `control`, `result`, `plan`, `status`, `speech`, `error`, `stopped`, `reset`, `notice`:
console/narrate.py). Browser -> server: `{"type": "teleop", "forward", "left", "turn"}` (fractions;
console/teleop.py; zero on release and disconnect), `{"type": "command", "text"}` (text that only
replies to the question waiting, "yes", "no", "2" or an option's words, is sent as its answer),
`{"type": "answer", "clarification_id", "option_id"}` (a question's button), `{"type": "stop"}`,
`{"type": "ptt_start"}` / `{"type": "ptt_end"}` around binary frames of 16 kHz mono int16 PCM
(console/web_speech.py). Every robot's pose and state: `{"type": "fleet"}` (console/fleet.py).
Several robots (console/robots.py): `{"type": "robots", "robots", "selected"}` lists them, `{"type":
"select", "robot"}` commands another; every message carries the `robot` the page shows: a command,
answer or teleop for another robot than the selected one is refused, a STOP goes to that robot only.

Access (console/auth.py): loopback by default; with `console.token` and/or `console.password_hash`
every request needs the token (`?token=`, then a cookie; or `Authorization: Bearer`) or a session
from `/login`, else 401 (a page load without a session is sent to /login). Binding any other
interface with neither is refused. First (guard.py): a foreign Host gets 421, a websocket or POST
from another origin 403, every response CSP and anti-framing headers. Logging out closes the
session's websockets. A browser that disconnects while the robot moves triggers stop unless
`console.stop_on_disconnect` is false.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

from mapg_robot.console.auth import COOKIE, SESSION_COOKIE, ConsoleAuth, check_token, same_origin, ssl_context
from mapg_robot.console.answers import answer_command
from mapg_robot.console.client import ConsoleClient
from mapg_robot.console.events import event_of, result_event
from mapg_robot.console.fleet import FleetWatch, Throttle, fleet_event
from mapg_robot.console.guard import Guard
from mapg_robot.console.narrate import web_notices
from mapg_robot.console.robots import RobotList, Selection, robots_event, select_robot, watch_client
from mapg_robot.console.web_speech import WebSpeech, load_recognizer
from mapg_robot.errors import MapgError
from mapg_robot.grounding.options import reply_option

log = logging.getLogger(__name__)

STATIC = Path(__file__).resolve().parent / "static"
ENDED_STATES = ("arrived", "stopped", "cancelled")  # follower states after which a command is over
__all__ = ["COOKIE", "SESSION_COOKIE", "WebConsole", "check_token", "same_origin", "serve", "ssl_context"]


class WebConsole:
    """One web console process: the aiohttp app, its websockets and the bus client behind them."""

    def __init__(self, cfg: Any, client: ConsoleClient, recognizer: Callable[[], Any] | None = None):
        self.cfg, self.c = cfg, cfg.console
        self.selection = Selection(client.bus, cfg, ConsoleClient, client=client)  # which robot it commands
        self.robot_list: RobotList | None = None
        self.fleet: FleetWatch | None = None  # every listed robot's pose, state and map id (console/fleet.py)
        self.auth, self.guard = ConsoleAuth(cfg.console), Guard(cfg.console)
        self.speech = WebSpeech(cfg, recognizer or (lambda: load_recognizer(cfg, client.latest.scene_graph)))
        self.sockets: set[web.WebSocketResponse] = set()
        self._owners: dict[web.WebSocketResponse, str | None] = {}  # websocket -> the login session it runs in
        self.loop: asyncio.AbstractEventLoop | None = None
        self._pending_pose: dict[str, Any] | None = None
        self._pose_throttle: Throttle | None = None
        self._control_status: str | None = None
        self._ended_ns = 0  # wall ns of the follower's last change to an ENDED_STATES status

    @property
    def client(self) -> ConsoleClient:
        """The selected robot's client."""
        return self.selection.client

    # -- app -----------------------------------------------------------------------------------
    def app(self) -> web.Application:
        app = web.Application(middlewares=[self.guard.middleware, self._auth])
        app.on_response_prepare.append(self.guard.headers)
        app.router.add_get("/", self._index)
        app.router.add_get("/login", self.auth.login_page)
        app.router.add_post("/login", self.auth.login)
        app.router.add_post("/logout", self._logout)
        app.router.add_get("/ws", self._ws)
        app.router.add_post("/stop", self._stop_http)
        app.router.add_get("/favicon.ico", _no_content)
        app.router.add_static("/static/", STATIC, show_index=False)
        app.on_startup.append(self._startup)
        return app

    async def _startup(self, _app: web.Application) -> None:
        self.loop = asyncio.get_running_loop()
        watch_client(self, self.client)
        web_notices(self)  # one sentence per cancel, refusal, lag, ... (console/narrate.py)
        self._pose_throttle = Throttle(self.loop, self.c.pose_hz, self._flush_pose)
        fleet_throttle = Throttle(self.loop, self.c.pose_hz, lambda: self.broadcast(fleet_event(self)))
        self.fleet = FleetWatch(self.selection.root, self.cfg,
                                lambda: self.loop.call_soon_threadsafe(fleet_throttle.poke))
        self.robot_list = RobotList(self.selection.root, lambda: self.loop.call_soon_threadsafe(self._robots_changed))
        self._robots_changed()
        self.loop.run_in_executor(None, self.client.refresh_scene_graph, 2.0)

    def _robots_changed(self) -> None:
        """A robot came or went (on the loop): the selector, and the fleet watches off the loop."""
        ev = robots_event(self)
        self.broadcast(ev)
        fleet = self.fleet
        if fleet is not None:
            self.loop.run_in_executor(None, fleet.sync, [r["namespace"] for r in ev["robots"]])

    @web.middleware
    async def _auth(self, request: web.Request, handler: Callable) -> web.StreamResponse:
        if not self.auth.allowed(request):
            raise self.auth.refusal(request)
        resp = await handler(request)
        if isinstance(resp, web.StreamResponse) and not resp.prepared:
            self.auth.set_token_cookie(request, resp)
        return resp

    async def _logout(self, request: web.Request) -> web.Response:
        """POST /logout: end the session, close its websockets, back to the login page."""
        sid = self.auth.logout(request)
        for ws, owner in list(self._owners.items()):
            if sid is not None and owner == sid:
                await ws.close(message=b"logged out")
        resp = web.Response(status=303, headers={"Location": "/login" if self.auth.password else "/"})
        resp.del_cookie(SESSION_COOKIE, path="/")
        return resp

    async def _index(self, _request: web.Request) -> web.Response:
        return web.FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def _stop_http(self, request: web.Request) -> web.Response:
        """POST /stop: the page's fallback when its websocket is down (same origin only: the guard)."""
        robot = request.query.get("robot")
        await self._run(self.selection.stop, robot, "operator pressed STOP in the web console (HTTP)")
        self.broadcast({"type": "stopped", "by": "operator", "robot": robot or self.selection.namespace})
        return web.Response(text="stop sent\n")

    # -- bus -> browsers -----------------------------------------------------------------------
    def _from_bus(self, kind: str, value: Any) -> None:
        """ConsoleClient hook (a Zenoh thread): convert, then hand over to the event loop."""
        try:
            ev = event_of(kind, value)
        except Exception:  # a malformed message must not kill the bus thread
            log.exception("cannot show a %s update", kind)
            return
        if ev is None or self.loop is None or self.loop.is_closed():
            return
        if kind == "control_state":
            status = str(value.get("status"))
            if status != self._control_status and status in ENDED_STATES:
                self._ended_ns = time.time_ns()
            self._control_status = status
        if kind == "scene_graph":
            self.speech.graph_changed(value)
        if kind == "pose":
            self.loop.call_soon_threadsafe(self._pose, ev)
        else:
            self.loop.call_soon_threadsafe(self.broadcast, ev)

    def _pose(self, ev: dict[str, Any]) -> None:
        """Rate-limit poses to console.pose_hz (the newest one always goes out)."""
        self._pending_pose = ev
        if self._pose_throttle is not None:
            self._pose_throttle.poke()

    def _flush_pose(self) -> None:
        if self._pending_pose is not None:
            ev, self._pending_pose = self._pending_pose, None
            self.broadcast(ev)

    def broadcast(self, ev: dict[str, Any]) -> None:
        text = json.dumps(ev, allow_nan=False, default=str)
        for ws in list(self.sockets):
            if not ws.closed:
                asyncio.ensure_future(_send(ws, text))

    def snapshot(self) -> list[dict[str, Any]]:
        """Everything known so far, for a browser that just connected."""
        L = self.client.latest
        items = [("map", L.map), ("goal_density", L.goal_density), ("scene_graph", L.scene_graph),
                 ("goal_candidates", L.goal_candidates_xyyaw), ("path", L.path_xyyaw), ("trajectory", L.trajectory),
                 ("grounding_result", L.grounding_result), ("control_state", L.control_state),
                 ("pose", L.pose_xyyaw)]
        out = [e for k, v in items if v is not None and (e := event_of(k, v)) is not None]
        return out + [event_of("status", (n, h)) for n, h in list(L.statuses.items())]

    # -- browser -> bus ------------------------------------------------------------------------
    async def _ws(self, request: web.Request) -> web.WebSocketResponse:  # Host and Origin: the guard
        ws = web.WebSocketResponse(heartbeat=5.0, max_msg_size=4 * 1024 * 1024)
        await ws.prepare(request)
        self.sockets.add(ws)
        self._owners[ws] = self.auth.session_of(request)
        session = {"audio": None, "sent_at": None, "result": None}
        await ws.send_json({"type": "hello", "token_required": self.c.token is not None,
                            "login": self.auth.password, "stop_on_disconnect": self.c.stop_on_disconnect,
                            "teleop_hz": self.c.teleop_hz})
        await ws.send_json(robots_event(self))
        await ws.send_json(fleet_event(self))
        for ev in self.snapshot():
            await ws.send_str(json.dumps(ev, allow_nan=False, default=str))
        try:
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    await self._on_text(ws, session, msg.data)
                elif msg.type == WSMsgType.BINARY:
                    self.speech.add_audio(session, msg.data)
        finally:
            self.sockets.discard(ws)
            self._owners.pop(ws, None)
            await self._on_disconnect(session)
        return ws

    async def _on_disconnect(self, session: dict[str, Any]) -> None:
        """Stop when the robot moves, or when this browser's last command has not ended yet."""
        if session.get("teleop"):  # the control node's deadman would stop it too, later
            self.client.teleop.send(0, 0, 0)
        sent_ns = session["sent_at"]
        if self.c.stop_on_disconnect and (self.client.latest.moving or sent_ns is not None and not self._ended(sent_ns)):
            log.warning("a console browser disconnected while the robot may be moving: stop")
            await self._run(self.client.stop, "console browser disconnected mid-motion")

    def _ended(self, since_ns: int) -> bool:
        """True when the follower changed to arrived / stopped / cancelled after `since_ns` (wall ns)."""
        return self._ended_ns > since_ns

    async def _run(self, fn: Callable, *args: Any) -> Any:
        assert self.loop is not None
        return await self.loop.run_in_executor(None, fn, *args)

    async def _on_text(self, ws: web.WebSocketResponse, session: dict[str, Any], data: str) -> None:
        try:
            msg = json.loads(data)
            kind = msg.get("type")
        except (ValueError, AttributeError):
            await ws.send_json({"type": "error", "message": "the console sent a message that is not JSON"})
            return
        try:
            robot = msg.get("robot") if isinstance(msg.get("robot"), str) else None  # the robot the page shows
            if kind in ("teleop", "command", "answer", "ptt_end"):
                self.selection.check(robot)  # never another robot than the one selected
            if kind == "stop":  # first, before anything that can wait; to that robot only
                await self._run(self.selection.stop, robot, "operator pressed STOP in the web console")
                session["sent_at"] = None
                self.broadcast({"type": "stopped", "by": "operator", "robot": robot or self.selection.namespace})
            elif kind == "select":
                await select_robot(self, str(msg.get("robot") or ""))
            elif kind == "teleop":  # intent to the control node's teleop topic, never /cmd_vel
                session["teleop"] = self.client.teleop.from_message(msg)
            elif kind == "command":
                await self._command(ws, session, str(msg.get("text", "")), msg.get("source", "typed"))
            elif kind == "answer":
                await self._answer(ws, session, msg)
            elif kind == "ptt_start":
                session["audio"] = bytearray()
                await ws.send_json({"type": "speech", "state": "listening"})
                self.loop.run_in_executor(None, self.speech.warm)  # build the grammar while the operator talks
            elif kind == "ptt_end":
                try:
                    await self.speech.finish(ws, session, self._run,
                                             lambda text: self._command(ws, session, text, "speech"))
                except MapgError as exc:
                    await ws.send_json({"type": "speech", "state": "error", "message": str(exc)})
            else:
                await ws.send_json({"type": "error", "message": f"unknown console message type {kind!r}"})
        except MapgError as exc:
            await ws.send_json({"type": "error", "message": str(exc)})
        except Exception as exc:  # a bug: say so on the page, keep the socket (and STOP) alive
            log.exception("console message %r failed", kind)
            await ws.send_json({"type": "error", "message": f"internal error: {type(exc).__name__}: {exc}"})

    async def _command(self, ws: web.WebSocketResponse, session: dict[str, Any], text: str, source: str) -> None:
        text = text.strip()
        if not text:
            raise MapgError("the command is empty: type what the robot should do, e.g. 'go to the fridge'")
        q = session["result"] or {}
        if q.get("status") == "clarification" and q.get("clarification_id") and source != "answer":
            k = reply_option(text, q.get("options") or [])
            if k is not None:  # "yes", "no", "2" typed while the question waits: its answer, not a command
                opt = q["options"][k]
                await self._answer(ws, session, {"clarification_id": q["clarification_id"],
                                                 "option_id": str(opt.get("option_id")), "label": text})
                return
        session["sent_at"] = time.time_ns()
        await ws.send_json({"type": "sent", "text": text, "source": source})
        reply = await self._run(self.client.send_command, text)
        if not _still_open(reply):
            session["result"] = reply
        if reply.get("status") in ("sent", "error"):  # grounded/clarification replies come through the hook
            await ws.send_json(result_event(reply))

    async def _answer(self, ws: web.WebSocketResponse, session: dict[str, Any], msg: dict[str, Any]) -> None:
        """A question's button: the grounding node resumes that command with the option chosen."""
        qid, oid = msg.get("clarification_id"), msg.get("option_id")
        if not qid:  # a node without mapg-clarification-answer/1: the answer as a rewritten command
            res = session["result"] or self.client.latest.grounding_result or {}
            opt = next((o for o in res.get("options") or [] if str(o.get("option_id")) == str(oid)), None)
            if opt is None or res.get("clarification_id"):
                raise MapgError("that clarification option is not on offer any more; type the command again")
            await self._command(ws, session, answer_command(res, opt), "answer")
            return
        if not isinstance(qid, str) or not isinstance(oid, str) or not oid:
            raise MapgError("an answer needs the question's clarification_id and the chosen option_id")
        session["sent_at"] = time.time_ns()
        await ws.send_json({"type": "sent", "text": str(msg.get("label") or oid), "source": "answer"})
        reply = await self._run(self.client.answer, qid, oid)
        if not _still_open(reply):
            session["result"] = reply
        if reply.get("status") in ("sent", "error"):  # grounded/clarification replies come through the hook
            await ws.send_json(result_event(reply))


def _still_open(reply: dict[str, Any]) -> bool:
    """A refused answer that leaves the question open (an option not offered, a bare "yes" to a choice)."""
    return reply.get("kind") == "bad_answer" and (reply.get("answer_to") or {}).get("reason") == "not_offered"


async def _send(ws: web.WebSocketResponse, text: str) -> None:
    try:
        await ws.send_str(text)
    except (ConnectionError, RuntimeError):  # the browser went away meanwhile: its handler cleans up
        pass


async def _no_content(_request: web.Request) -> web.Response:
    return web.Response(status=204)


def serve(cfg: Any, announce: Callable[[str], None] = print, require_robot: bool = False) -> None:
    """Join the bus, serve the console on cfg.console.host:port until Ctrl-C / SIGTERM, stop on exit if moving.

    `require_robot` (`--robot-namespace` given): MapgError, before anything is served, unless a node of the
    robot in cfg.robot.namespace is on the bus (console/robots.py `require_robot`)."""
    from mapg_robot.bus.session import Bus
    from mapg_robot.console.robots import require_robot as robot_seen

    c = cfg.console
    if not c.loopback_only and not c.protected:
        raise MapgError(f"the web console only binds {c.host} with a token or a password: set console.token "
                        "(e.g. MAPG_CONSOLE__TOKEN=<at least 8 characters>) or console.password_hash (from "
                        "mapg console --hash-password), or use --host 127.0.0.1")
    ctx = ssl_context(cfg)
    with Bus(cfg.bus) as bus:
        if require_robot:  # before the console's presence token appears in that namespace
            robot_seen(bus, cfg.robot.namespace)
        client = ConsoleClient(bus, cfg)
        console = WebConsole(cfg, client)
        scheme = "https" if ctx else "http"
        shown = f"[{c.host}]" if ":" in c.host else c.host
        how = "?token=..." if c.token else ("login" if c.password_hash else "")
        announce(f"mapg console on {scheme}://{shown}:{c.port}/{how}")
        try:  # the robot list and the selection's clients close with the bus
            web.run_app(console.app(), host=c.host, port=c.port, ssl_context=ctx, print=None,
                        handle_signals=True, shutdown_timeout=2.0)
        except OSError as exc:
            raise MapgError(f"cannot listen on {c.host}:{c.port}: {exc.strerror or exc}") from None
        finally:
            if console.client.latest.moving and c.stop_on_disconnect:
                console.client.stop("web console exiting while the robot moves")
            if console.robot_list is not None:
                console.robot_list.close()
            if console.fleet is not None:
                console.fleet.close()
            console.selection.close()
