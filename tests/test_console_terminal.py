"""The terminal console driven through prompt_toolkit's pipe input: a typed command and a recorded
(espeak-ng) command reach the real grounding node (logs/default.gt.json as its fixed map) on a
loopback Zenoh bus, and the result is printed; `--wav --dry-run` without a robot."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from mapg_robot.console.terminal_lines import clause_lines, result_lines

REPO = Path(__file__).resolve().parent.parent
GT = REPO / "logs" / "default.gt.json"

from tests.conftest import loopback_bus_config


def _bus_cfg(endpoint: str, name: str, listen: bool):
    return loopback_bus_config(endpoint, name, listen, domain_id=31)


def _wav(tmp_path: Path, text: str) -> Path:
    if shutil.which("espeak-ng") is None:
        pytest.skip("espeak-ng is not installed (make installs it)")
    p = tmp_path / "cmd.wav"
    subprocess.run(["espeak-ng", "-v", "en-us", "-s", "150", "-w", str(p), text], check=True, capture_output=True)
    return p


def test_result_lines_say_clauses_anchor_goal_and_question():
    doc = {"status": "grounded", "message": "going right of the fridge",
           "clauses": [{"predicate": "right_of", "anchor": {"head": "fridge", "attributes": [], "relations": []},
                        "anchor2": None, "distance_m": 2.0, "frame": "relative", "hedged": False}],
           "anchor": {"id": "fridge_1", "label": "fridge", "probability": 0.97}, "nav_pose": [1.0, 2.0, 0.5]}
    lines = result_lines(doc)
    assert lines[0] == "status: grounded - going right of the fridge"
    assert "clause: right_of(fridge, 2 m, frame relative)" in lines[1]
    assert "anchor: fridge fridge_1 (p=0.97)" in lines[2] and "x=1.00 y=2.00" in lines[3]
    q = result_lines({"status": "clarification", "clarification": "Which chair?", "clarification_id": "a-q1",
                      "options": [{"id": "chair_2", "description": "the red one", "option_id": "chair_2"},
                                  {"frame": "intrinsic", "goal_xyz": [1.0, 2.5, 0.4], "option_id": "intrinsic"}]})
    assert "  question: Which chair?" in q and "    1. the red one" in q
    assert "    2. from its own front (intrinsic frame, goal x=1.00 y=2.50)" in q
    assert q[-1] == "  answer with its number (1-2), or type a new command"
    assert clause_lines([]) == []


def _terminal_session(endpoint: str, typed: list[str]) -> tuple[int, list[str]]:
    """A real grounding node on the GT map; `mapg console` (terminal) on its own bus types `typed`
    through prompt_toolkit's pipe input; (exit code, printed lines)."""
    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output import DummyOutput

    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.console import terminal
    from mapg_robot.nodes.grounding_node import GroundingNode

    cfg = load_config(None, environ={})
    cfg.bus = _bus_cfg(endpoint, "nodes", True)
    node_bus = Bus(cfg.bus)
    node = GroundingNode(cfg, bus=node_bus, map_path=GT)
    node.start()
    lines: list[str] = []
    try:
        ccfg = cfg.model_copy(deep=True)
        ccfg.bus = _bus_cfg(endpoint, "console", False)
        ccfg.console.command_timeout_s = 30.0
        with create_pipe_input() as inp:
            for line in typed:
                inp.send_text(line + "\n")
            code = terminal.run(ccfg, input=inp, output=DummyOutput(), out=lines.append)
    finally:
        node.close()
        node_bus.close()
    return code, lines


def test_typed_and_spoken_commands_reach_the_grounding_node(loopback_endpoint, tmp_path):
    wav = _wav(tmp_path, "go to the bed")
    code, lines = _terminal_session(loopback_endpoint, ["go two meters to the right of the fridge", f":wav {wav}",
                                                        "quit"])
    text = "\n".join(lines)
    assert code == 0, text
    assert "clause: right_of(fridge, 2 m" in text, text
    assert "anchor: fridge" in text and "goal: nav pose" in text, text
    assert 'heard: "go to the bed"' in text, text
    assert "clause: near(bed" in text and "anchor: bed" in text, text
    assert text.count("status: grounded") == 2, text


def test_wav_dry_run_prints_text_and_clauses_without_a_robot(tmp_path):
    from mapg_robot.cli.main import app
    from typer.testing import CliRunner

    wav = _wav(tmp_path, "go to the bed")
    res = CliRunner().invoke(app, ["console", "--wav", str(wav), "--dry-run", "--map", str(GT)])
    assert res.exit_code == 0, res.output
    assert 'heard: "go to the bed"' in res.output and "clause: near(bed, frame auto)" in res.output
    bad = CliRunner().invoke(app, ["console", "--wav", str(tmp_path / "none.wav"), "--dry-run"])
    assert bad.exit_code == 1 and "does not exist" in str(bad.exception)


def test_a_question_is_answered_with_its_number(loopback_endpoint):
    """'go to the chair' asks which of the four; '9' is no option, '3' answers; the grounding node
    resumes with that chair (its id, from the printed list) and a later number has nothing to answer."""
    import re

    code, lines = _terminal_session(loopback_endpoint, ["go to the chair", "9", "3", "2", "quit"])
    text = "\n".join(lines)
    assert code == 0, text
    assert "status: clarification" in text and "answer with its number (1-4), or type a new command" in text, text
    third = next(line for line in lines if line.startswith("    3. "))[7:]  # e.g. "the white one"
    colour = third.removeprefix("the ").removesuffix(" one")
    gt = {o["id"]: o for o in json.loads(GT.read_text())["objects"]}
    chosen = next(i for i, o in gt.items() if o["label"] == "chair" and o["attributes"].get("color") == colour)
    assert "there is no option 9; choose 1-4 or type a new command" in text, text
    assert f"answer: 3. {third}" in text, text
    assert re.search(rf"status: grounded - going to x=.*\(chair {chosen}\)", text), text
    assert f"anchor: chair {chosen}" in text, text
    assert "no question is waiting for an answer" in text, text  # "2" after the answer


def test_drive_lines_for_our_control_node_and_for_nav2() -> None:
    from mapg_robot.console.terminal_lines import drive_line

    assert drive_line({"status": "idle"}) is None and drive_line(None) is None
    assert drive_line({"status": "moving", "progress": 0.42, "reason": ""}) == "drive: moving, 42 %"
    assert drive_line({"source": "nav2", "status": "moving", "progress": 0.5, "reason": "",
                       "nav2": {"distance_remaining_m": 1.26}}) == "Nav2: moving, 50 %, 1.3 m to go"
    assert drive_line({"source": "nav2", "status": "error", "progress": None,
                       "reason": "Nav2 does not answer"}) == "Nav2: error, Nav2 does not answer"


def test_the_terminal_console_prints_the_drive_state_from_the_bus() -> None:
    """Nav2 progress published by the bridge (mapg-control-state/1, source nav2) on loopback Zenoh reaches
    the terminal console's output once per status / progress decile."""
    import json
    import threading

    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.console.client import ConsoleClient
    from mapg_robot.console.terminal import TerminalConsole
    from mapg_robot.msgs.nav import string_msg
    from tests.conftest import free_port, loopback_bus_config

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = load_config(None, environ={})
    lines: list[str] = []
    seen = threading.Event()

    def out(line: str) -> None:
        lines.append(line)
        if "Nav2: arrived" in line:
            seen.set()

    with Bus(loopback_bus_config(endpoint, "hub", True, 34)) as hub, \
            Bus(loopback_bus_config(endpoint, "console", False, 34)) as bus:
        client = ConsoleClient(bus, cfg)
        try:
            TerminalConsole(client, cfg, out)
            pub = hub.publisher(cfg.control_node.state_topic, "std_msgs/msg/String")
            assert pub.wait_for_subscribers(10.0)
            for st in ({"status": "moving", "progress": 0.1, "nav2": {"distance_remaining_m": 3.0}},
                       {"status": "moving", "progress": 0.12, "nav2": {"distance_remaining_m": 2.9}},
                       {"status": "arrived", "progress": 1.0, "nav2": {"distance_remaining_m": 0.0}}):
                pub.publish(string_msg(json.dumps({"schema": "mapg-control-state/1", "source": "nav2", "reason": "", **st})))
            assert seen.wait(10.0), lines
        finally:
            client.close()
    drive = [line for line in lines if not line.startswith("status: ")]
    assert drive == ["Nav2: moving, 10 %, 3.0 m to go", "Nav2: arrived, 100 %, 0.0 m to go"], lines
    assert set(lines) - set(drive) <= {"status: Arrived at the goal."}, lines  # the status line's sentence


def test_the_terminal_console_says_which_bus_it_is_on_and_that_nobody_answers(loopback_endpoint):
    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output import DummyOutput

    from mapg_robot.config.app import load_config
    from mapg_robot.console import terminal

    cfg = load_config(None, environ={})
    cfg.bus = _bus_cfg(loopback_endpoint, "lonely", True)
    lines: list[str] = []
    with create_pipe_input() as inp:
        inp.send_text("quit\n")
        assert terminal.run(cfg, input=inp, output=DummyOutput(), out=lines.append) == 0
    assert lines[0] == f"bus: domain 31, listening on {loopback_endpoint}", lines
    assert lines[1].startswith("nothing answers commands here yet: no grounding node on domain 31"), lines


def test_terminal_drive_keys_reach_the_control_node_and_come_out_clamped_on_cmd_vel(loopback_endpoint):
    """`:drive` through prompt_toolkit's pipe input: W held (auto-repeat) -> clamped forward Twist on
    /cmd_vel from the real control node; Space -> zero; X leaves the mode, quit ends the console."""
    import threading
    import time

    from prompt_toolkit.input import create_pipe_input
    from prompt_toolkit.output import DummyOutput

    from mapg_robot.bench.motion_live import Inbox
    from mapg_robot.bus.session import Bus
    from mapg_robot.config.app import load_config
    from mapg_robot.console import terminal
    from mapg_robot.nodes.control_node import ControlNode

    cfg = load_config(None, environ={})
    cfg.bus = _bus_cfg(loopback_endpoint, "nodes", True)
    bus = Bus(cfg.bus)
    node = ControlNode(cfg, bus=bus)
    node.start()
    twists = Inbox()
    bus.subscribe(cfg.robot.base.cmd_vel_topic, "geometry_msgs/msg/Twist", twists)
    lines: list[str] = []
    ccfg = cfg.model_copy(deep=True)
    ccfg.bus = _bus_cfg(loopback_endpoint, "console", False)
    try:
        with create_pipe_input() as inp:
            done: list[int] = []
            t = threading.Thread(target=lambda: done.append(terminal.run(ccfg, input=inp, output=DummyOutput(),
                                                                         out=lines.append)), daemon=True)
            t.start()
            deadline = time.monotonic() + 30
            while not any(line.startswith("mapg console:") for line in lines):
                assert time.monotonic() < deadline and t.is_alive(), f"the console did not start: {lines}"
                time.sleep(0.05)
            inp.send_text(":drive\n")
            while not any(line.startswith("drive: arrows") for line in lines):
                assert time.monotonic() < deadline, f"no drive mode: {lines}"
                time.sleep(0.05)
            t0 = time.perf_counter()
            got = None
            while got is None:  # auto-repeat of a held key
                assert time.monotonic() < deadline, "no forward Twist on /cmd_vel from the terminal's W"
                inp.send_text("w")
                got = twists.wait_for(lambda ts, m: ts > t0 and m.linear.x > 0.0, 0.1)
            inp.send_text(" ")
            t1 = time.perf_counter()
            assert twists.wait_for(lambda ts, m: ts > t1 and m.linear.x == 0.0, 10.0) is not None
            limit = min(ccfg.console.teleop_linear_mps, cfg.control_node.teleop_max_linear_mps)
            assert max(m.linear.x for _, m in twists.items()) <= limit + 1e-9
            inp.send_text("x")
            inp.send_text("quit\n")
            t.join(20)
            assert done == [0], lines
        assert "drive: left the drive mode (zero sent)" in lines
        assert any("Teleop driving" in line for line in lines)  # the status line, from the control state
    finally:
        node.close()
        bus.close()
