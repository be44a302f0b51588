"""`mapg console --robot-namespace NS` (the terminal console): a namespace named on the command line must have a
robot on the bus, as with --web (console/robots.py `require_robot`); one set only by config or environment is not
checked (a console may start before its robot).

One robot (/robot1) with a real grounding node (GroundingRig on logs/default.gt.json) and a real control node, both
clients of one Zenoh router on loopback (the terminal robots test's site, one robot of it). `--robot-namespace
/robot9` as a subprocess is one sentence naming the robot seen, exit code 1, before the console says anything or
joins /robot9; `--robot-namespace /robot1` (the CLI command in-process, typed at through prompt_toolkit's pipe
input) commands /robot1; MAPG_ROBOT__NAMESPACE=/robot9 alone still starts the console, with its warning."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import threading

import pytest

from tests import test_console_terminal_robots as site
from tests.conftest import REPO, loopback_bus_config, wait_for
from tests.console_rig import GT, GroundingRig

DOMAIN, CAP_S = site.DOMAIN, site.CAP_S


def _env(endpoint: str) -> dict[str, str]:
    """The console's MAPG_* environment: a client of the router on `endpoint`."""
    return {"MAPG_BUS__CONNECT": json.dumps([endpoint]), "MAPG_BUS__LISTEN": "[]", "MAPG_BUS__MODE": "client",
            "MAPG_BUS__DOMAIN_ID": str(DOMAIN), "MAPG_BUS__MULTICAST_SCOUTING": "false",
            "MAPG_BUS__NODE_NAME": "console", "MAPG_CONSOLE__COMMAND_TIMEOUT_S": str(CAP_S)}


@pytest.fixture
def one_robot(loopback_endpoint):
    """(probe bus, {"result" | "stop": Inbox of /robot1's topics}): /robot1's grounding + control nodes."""
    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.router import Router
    from mapg_robot.bus.session import Bus
    from mapg_robot.nodes.control_node import ControlNode

    router = Router(loopback_bus_config(loopback_endpoint, "router", True, DOMAIN), [loopback_endpoint], [])
    probe = Bus(site._client(loopback_endpoint, "probe"))
    rig = control = None
    try:
        rig = GroundingRig(GT, DOMAIN, endpoint=loopback_endpoint, configure=site._in("/robot1", loopback_endpoint))
        control = ControlNode(rig.cfg, bus=rig.bus)
        control.start()
        g, view, box = rig.cfg.grounding_node, probe.in_namespace("/robot1"), {}
        for what, topic in (("result", g.result_topic), ("stop", g.stop_topic)):
            box[what] = Inbox()
            view.subscribe(topic, g.stop_msgtype if what == "stop" else "std_msgs/msg/String", box[what])
        yield probe, box
    finally:
        probe.close()
        if control is not None:
            control.close()
        if rig is not None:
            rig.close()
        router.close()


class Cli(site.Terminal):
    """`mapg console [--robot-namespace NS]` in-process on its own thread (the CLI command: options, config from
    the environment), its terminal.run typed at through a pipe input (`type` / `after` as site.Terminal's);
    what the CLI passed to it, its lines."""

    def __init__(self, monkeypatch, endpoint: str, robot_namespace: str | None, env: dict[str, str] | None = None):
        from prompt_toolkit.input import create_pipe_input
        from prompt_toolkit.output.plain_text import PlainTextOutput

        from mapg_robot.cli.console_cmd import console_cmd
        from mapg_robot.console import terminal

        for k, v in {**_env(endpoint), **(env or {})}.items():
            monkeypatch.setenv(k, v)
        self.lines: list[str] = []
        self.screen = io.StringIO()
        self._pipe = create_pipe_input()
        self.input = self._pipe.__enter__()
        self.passed: dict = {}
        real = terminal.run

        def run(cfg, **kw):  # the real console, on the pipe instead of the process's terminal
            self.passed.update(kw)
            return real(cfg, **kw, input=self.input, output=PlainTextOutput(self.screen), out=self.lines.append)

        monkeypatch.setattr(terminal, "run", run)
        self.ended: list[BaseException | None] = []

        def main() -> None:
            try:
                console_cmd(robot_namespace=robot_namespace)
                self.ended.append(None)
            except BaseException as exc:  # typer.Exit (a non-zero code) or a MapgError
                self.ended.append(exc)

        self.thread = threading.Thread(target=main, daemon=True)
        self.thread.start()

    def quit(self) -> BaseException | None:  # type: ignore[override]
        """quit typed; what the command ended with (None: exit code 0)."""
        self.input.send_text("quit\n")
        self.thread.join(CAP_S)
        self._pipe.__exit__(None, None, None)
        assert self.ended, f"the console did not end: {self.lines}"
        return self.ended[0]


def test_a_named_namespace_without_a_robot_is_one_sentence_and_exit_code_1(loopback_endpoint, one_robot):
    from mapg_robot.bus.presence import PresenceWatch

    probe, _ = one_robot
    robot9 = PresenceWatch(probe.in_namespace("/robot9"))
    env = {**os.environ, **_env(loopback_endpoint)}
    done = subprocess.run([sys.executable, "-m", "mapg_robot", "console", "--robot-namespace", "robot9"], env=env,
                          cwd=REPO, stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, (done.returncode, done.stdout, done.stderr)
    err = done.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert err == "error: there is no robot /robot9 on the bus (seen: /robot1): start its nodes (mapg run with " \
                  "robot.namespace /robot9) or name one of those", err
    assert "bus:" not in done.stdout and "mapg console:" not in done.stdout, done.stdout  # refused before anything
    assert "console" not in robot9.alive() | robot9.lost()  # it never joined /robot9


def test_a_named_namespace_with_its_robot_on_the_bus_is_commanded(monkeypatch, loopback_endpoint, one_robot):
    from mapg_robot.bus.presence import PresenceWatch

    probe, box = one_robot
    presence = PresenceWatch(probe.in_namespace("/robot1"))
    cli = Cli(monkeypatch, loopback_endpoint, "/robot1")
    try:
        banner = cli.after(0, lambda x: x.startswith("mapg console:"), "the console's prompt")
        assert "commanding the robot in /robot1" in banner, banner
        assert cli.passed.get("require_robot") is True, cli.passed  # the option named it: it was checked
        assert not any(x.startswith("nothing answers commands here yet") for x in cli.lines), cli.lines
        wait_for(lambda: "console" in presence.alive(), CAP_S, "the console present in /robot1")
        n = cli.type("go to the fridge\n")
        assert "anchor: fridge" in cli.after(n, lambda x: x.startswith("  anchor:"), "robot1's reply")
        assert box["result"].wait_for(lambda _t, _m: True, CAP_S) is not None
        n = cli.type("stop\n")
        assert cli.after(n, lambda x: x.startswith("status: stopped"), "the stop line") == \
            "status: stopped - stop published to /robot1"
        assert box["stop"].wait_for(lambda _t, _m: True, CAP_S) is not None
    finally:
        ended = cli.quit()
        print("terminal console output:\n" + "\n".join(cli.lines))
    assert ended is None, (ended, cli.lines)


def test_a_namespace_from_the_environment_only_is_not_checked(monkeypatch, loopback_endpoint, one_robot):
    cli = Cli(monkeypatch, loopback_endpoint, None, env={"MAPG_ROBOT__NAMESPACE": "/robot9"})
    try:
        banner = cli.after(0, lambda x: x.startswith("mapg console:"), "the console's prompt")
        assert "commanding the robot in /robot9" in banner, banner
        assert cli.passed.get("require_robot") is False, cli.passed
        warning = cli.after(0, lambda x: x.startswith("nothing answers commands here yet"), "the warning")
        assert "no grounding node of /robot9" in warning, warning
    finally:
        ended = cli.quit()
        print("terminal console output:\n" + "\n".join(cli.lines))
    assert ended is None, (ended, cli.lines)
