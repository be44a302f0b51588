"""The terminal console with several robots (console/terminal_robots.py): `mapg console` (terminal.run) driven
through prompt_toolkit's pipe input on loopback Zenoh, two robots (/robot1, /robot2) each with a real grounding
node (tests/console_rig.py's GroundingRig on logs/default.gt.json, in its namespace) and a real control node, all
through one Zenoh router (bus/router.py, the site's hub).
The console lists both with their state, its prompt names the robot it commands, a command, teleop and STOP go
to the selected robot only, `:robot robot2` moves its client and presence there, a STOP typed while switching
reaches the new robot and never the old one, and an unknown robot is one sentence."""

from __future__ import annotations

import io
import threading
from collections.abc import Callable

import pytest

from tests.conftest import loopback_bus_config, wait_for
from tests.console_rig import GT, GroundingRig

DOMAIN = 38
ROBOTS = ("/robot1", "/robot2")
CAP_S = 30.0  # a loaded 2-core box


def _client(endpoint: str, name: str, namespace: str = "/"):
    """A session of the site: a Zenoh client of the router on `endpoint` (peers do not route through it)."""
    return loopback_bus_config(endpoint, name, False, DOMAIN).model_copy(update={"mode": "client",
                                                                                "namespace": namespace})


def _in(ns: str, endpoint: str) -> Callable:
    """GroundingRig's `configure`: the robot's nodes in `ns`, on a client of the router."""
    def configure(cfg) -> None:
        cfg.robot.namespace = ns
        cfg.bus = _client(endpoint, "nodes" + ns.replace("/", "_"), ns)
    return configure


@pytest.fixture
def two_robots(loopback_endpoint):
    """(probe bus, {ns: (rig, control node, {"stop" | "teleop" | "result" | "cmd_vel": Inbox})}) through one router."""
    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.router import Router
    from mapg_robot.bus.session import Bus
    from mapg_robot.nodes.control_node import ControlNode

    robots: dict = {}
    router = Router(loopback_bus_config(loopback_endpoint, "router", True, DOMAIN), [loopback_endpoint], [])
    probe = Bus(_client(loopback_endpoint, "probe"))
    try:
        for ns in ROBOTS:
            rig = GroundingRig(GT, DOMAIN, endpoint=loopback_endpoint, configure=_in(ns, loopback_endpoint))
            control = ControlNode(rig.cfg, bus=rig.bus)
            control.start()
            robots[ns] = (rig, control, {})
            g, c, view = rig.cfg.grounding_node, rig.cfg.control_node, probe.in_namespace(ns)
            for what, topic, msgtype in (("stop", g.stop_topic, g.stop_msgtype),
                                         ("teleop", c.teleop_topic, "geometry_msgs/msg/Twist"),
                                         ("result", g.result_topic, "std_msgs/msg/String"),
                                         ("cmd_vel", rig.cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist")):
                robots[ns][2][what] = box = Inbox()
                view.subscribe(topic, msgtype, box)
        yield probe, robots
    finally:
        probe.close()
        for rig, control, _ in robots.values():
            control.close()
            rig.close()
        router.close()


class Terminal:
    """terminal.run on its own thread, typed at through a pipe input; its lines and its screen (the prompts)."""

    def __init__(self, endpoint: str, namespace: str):
        from prompt_toolkit.input import create_pipe_input
        from prompt_toolkit.output.plain_text import PlainTextOutput

        from mapg_robot.config.app import load_config
        from mapg_robot.console import terminal

        cfg = load_config(None, environ={"MAPG_ROBOT__NAMESPACE": namespace})
        cfg.bus = _client(endpoint, "console", namespace)
        cfg.console.command_timeout_s = CAP_S
        self.lines: list[str] = []
        self.screen = io.StringIO()
        self._pipe = create_pipe_input()
        self.input = self._pipe.__enter__()
        self.code: list[int] = []
        self.thread = threading.Thread(target=lambda: self.code.append(terminal.run(
            cfg, input=self.input, output=PlainTextOutput(self.screen), out=self.lines.append)), daemon=True)
        self.thread.start()

    def type(self, text: str) -> int:
        """Type `text` (lines end with "\\n"); the number of lines printed before it."""
        n = len(self.lines)
        self.input.send_text(text)
        return n

    def after(self, n: int, pred: Callable[[str], bool], what: str) -> str:
        """The first line printed since line `n` that `pred` accepts (waited for)."""
        return wait_for(lambda: next((x for x in self.lines[n:] if pred(x)), None), CAP_S, what)

    def listing(self) -> list[str]:
        """`:robots`'s lines."""
        n = self.type(":robots\n")
        self.after(n, lambda x: x.startswith("  2. ") or x.startswith("* 2. "), "the robot list")
        head = next(i for i in range(n, len(self.lines)) if self.lines[i].startswith("robots on domain"))
        return self.lines[head:head + 3]

    def quit(self) -> int:
        self.input.send_text("quit\n")
        self.thread.join(CAP_S)
        self._pipe.__exit__(None, None, None)
        assert self.code, f"the console did not end: {self.lines}"
        return self.code[0]


def test_the_terminal_console_lists_switches_and_commands_the_selected_robot_only(loopback_endpoint, two_robots):
    from mapg_robot.bus.presence import PresenceWatch

    probe, robots = two_robots
    box = {ns: r[2] for ns, r in robots.items()}
    presence = {ns: PresenceWatch(probe.in_namespace(ns)) for ns in ROBOTS}
    term = Terminal(loopback_endpoint, "/robot1")
    try:
        banner = term.after(0, lambda x: x.startswith("mapg console:"), "the console's prompt")
        assert "commanding the robot in /robot1" in banner and ":robot NAME" in banner, banner
        announced = term.after(0, lambda x: x.startswith("robots: "), "the robot list announced")
        assert announced.startswith("robots: /robot1 (commanding), /robot2"), announced
        wait_for(lambda: "mapg /robot1>" in term.screen.getvalue(), CAP_S, "the prompt naming /robot1")
        wait_for(lambda: "console" in presence["/robot1"].alive(), CAP_S, "the console present in /robot1")

        # both robots with their nodes and their control node's state (10 Hz; the first `:robots` may precede it)
        def idle() -> list[str] | None:
            ls = term.listing()
            return ls if all("state: idle" in x for x in ls[1:]) else None

        listing = wait_for(idle, CAP_S, "both robots listed with their control state", step_s=0.2)
        assert listing[1].startswith("* 1. /robot1  commanding  nodes: control, grounding  state: idle"), listing
        assert listing[2].startswith("  2. /robot2  nodes: control, grounding  state: idle"), listing

        # a command and a STOP of /robot1 reach /robot1 only
        n = term.type("go to the fridge\n")
        assert "anchor: fridge" in term.after(n, lambda x: x.startswith("  anchor:"), "robot1's reply")
        assert box["/robot1"]["result"].wait_for(lambda _t, _m: True, CAP_S) is not None
        n = term.type("stop\n")
        assert term.after(n, lambda x: x.startswith("status: stopped"), "the stop line") == \
            "status: stopped - stop published to /robot1"
        assert box["/robot1"]["stop"].wait_for(lambda _t, _m: True, CAP_S) is not None

        # an unknown robot: one sentence, nothing changes
        n = term.type(":robot robot9\n")
        err = term.after(n, lambda x: x.startswith("status: error"), "the refusal")
        assert err == "status: error - there is no robot /robot9 on the bus (seen: /robot1, /robot2); still " \
                      "commanding /robot1", err

        # switch, and a STOP typed before the switch has finished: the new robot's, never the old one's
        n = term.type(":robot robot2\nstop\n")
        now = term.after(n, lambda x: x.startswith("robot: now commanding"), "the switch")
        assert now.startswith("robot: now commanding the robot in /robot2 (nodes: control, grounding)"), now
        assert term.after(n, lambda x: x.startswith("status: stopped"), "the stop line") == \
            "status: stopped - stop published to /robot2"
        assert box["/robot2"]["stop"].wait_for(lambda _t, _m: True, CAP_S) is not None
        wait_for(lambda: "console" in presence["/robot2"].alive() and "console" not in presence["/robot1"].alive(),
                 CAP_S, "the console's presence moved to /robot2")
        wait_for(lambda: "mapg /robot2>" in term.screen.getvalue(), CAP_S, "the prompt naming /robot2")

        # a command and teleop now reach /robot2 (its control node drives its own cmd_vel)
        n = term.type("go to the bed\n")
        assert "anchor: bed" in term.after(n, lambda x: x.startswith("  anchor:"), "robot2's reply")
        assert box["/robot2"]["result"].wait_for(lambda _t, _m: True, CAP_S) is not None
        n = term.type(":drive\n")
        term.after(n, lambda x: x.startswith("drive: arrows"), "the drive mode")
        wait_for(lambda: term.type("w") is not None and box["/robot2"]["teleop"].wait_for(
            lambda _t, m: m.linear.x > 0.0, 0.2), CAP_S, "teleop intent on /robot2")
        assert box["/robot2"]["cmd_vel"].wait_for(lambda _t, m: m.linear.x > 0.0, CAP_S) is not None
        n = term.type("x")
        term.after(n, lambda x: x == "drive: left the drive mode (zero sent)", "the drive mode left")

        listing = term.listing()
        assert listing[1].startswith("  1. /robot1  nodes: control, grounding"), listing
        assert listing[2].startswith("* 2. /robot2  commanding  nodes: control, grounding"), listing
    finally:
        code = term.quit()
        print("terminal console output:\n" + "\n".join(term.lines))
    assert code == 0, term.lines
    # /robot1 got its own command and STOP and nothing after the switch; /robot2 nothing before it
    assert len(box["/robot1"]["stop"].items()) == 1 and len(box["/robot1"]["result"].items()) == 1, term.lines
    assert len(box["/robot1"]["teleop"].items()) == 0, term.lines
    assert not any(m.linear.x > 0.0 for _, m in box["/robot1"]["cmd_vel"].items())
    assert len(box["/robot2"]["stop"].items()) == 1 and len(box["/robot2"]["result"].items()) == 1, term.lines
    assert "anchor: fridge" in "\n".join(term.lines) and "anchor: bed" in "\n".join(term.lines)


def test_console_help_shows_the_robot_options_and_a_bad_namespace_is_one_sentence():
    from typer.testing import CliRunner

    from mapg_robot.cli.main import app

    res = CliRunner().invoke(app, ["console", "--help"], env={"COLUMNS": "160"})
    assert res.exit_code == 0, res.output
    assert "--robot-namespace" in res.output and "mapg console -c configs/loopback.yaml --robot-namespace /robot2" \
        in res.output, res.output
    assert ":robots" in res.output and ":robot robot1" in res.output, res.output
    bad = CliRunner().invoke(app, ["console", "--robot-namespace", "1robot"])
    assert bad.exit_code == 1 and str(bad.exception).startswith("--robot-namespace: the namespace '1robot' is not"), \
        bad.exception
