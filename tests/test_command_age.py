"""Commands carry their age (issue 17): a command that arrives late is refused, never queued and driven.

Pure: the stamp fields of a JSON command and the guard (nodes/command_age.py). Over loopback Zenoh, a
real grounding node on the default GT map and the consoles' client (console/client.py, its link pings
in console/link.py): a console whose clock is 30 s off still gets its commands grounded (the offset
comes from its pings); a command stamped 5 s ago is refused with one sentence and no goal goes out; a
stop is never too old; a repeated command number is refused; a console whose pings go unanswered
does not send. Waits are on events (replies, goals, counters), never fixed sleeps.
"""

from __future__ import annotations

import json
import threading
import time

import pytest

from tests.conftest import wait_for
from tests.console_rig import GT, GroundingRig


def test_the_stamp_of_a_json_command_is_on_the_receivers_clock():
    from mapg_robot.errors import MapgError
    from mapg_robot.nodes.commands import CommandIds, parse_command

    ids = CommandIds()
    cmd = parse_command(json.dumps({"text": "go to the fridge", "sent_s": 100.0, "clock_offset_s": -30.5,
                                    "origin": "c1", "seq": 3}), ids, "query")
    assert cmd.stamp.sent_ns == 69_500_000_000 and cmd.stamp.origin == "c1" and cmd.stamp.seq == 3
    assert parse_command("go to the fridge", ids, "topic").stamp is None  # plain text: no age
    for bad in ({"sent_s": "now"}, {"sent_s": float("nan")}, {"sent_s": 1.0, "seq": -1},
                {"sent_s": 1.0, "origin": ""}, {"sent_s": 1.0, "clock_offset_s": True}, {"sent_s": 10**400}):
        with pytest.raises(MapgError) as exc:
            parse_command(json.dumps({"text": "go to the fridge", **bad}), ids, "query")
        assert "\n" not in str(exc.value)


def test_the_guard_refuses_old_future_and_repeated_commands():
    from mapg_robot.nodes.command_age import CommandAge
    from mapg_robot.nodes.commands import Command, Stamp

    guard, now = CommandAge(1.0), 1_000 * 10**9
    cmd = lambda dt, seq, origin="c1": Command("go to the fridge", "x", now, "query",  # noqa: E731
                                                Stamp(now - int(dt * 1e9), origin, seq))
    assert guard.refusal(cmd(0.2, 1), now) is None
    old = guard.refusal(cmd(3.0, 2), now)
    assert "3.0 s ago" in old and "not executed" in old
    assert "in the future" in guard.refusal(cmd(-5.0, 3), now)
    assert guard.refusal(cmd(0.1, 4), now) is None
    assert "came after number 4" in guard.refusal(cmd(0.1, 4), now)  # the same number again
    assert guard.refusal(cmd(0.1, 1, "c2"), now) is None  # another console counts on its own
    assert guard.refusal(Command("go to the fridge", "y", now, "topic"), now) is None  # no stamp, no age
    assert guard.refused == 3


def test_a_ping_is_told_from_a_command_that_mentions_it():
    from mapg_robot.nodes.command_age import is_ping, pong

    assert is_ping(b'{"schema": "mapg-ping/1"}') and not is_ping(b"go to the mapg-ping/1 sign")
    assert not is_ping(json.dumps({"text": "mapg-ping/1"}).encode()) and not is_ping(None)
    assert json.loads(pong("grounding", 1.0))["schema"] == "mapg-pong/1"


class Rig(GroundingRig):
    """A grounding node (fixed GT map) on a loopback hub, a probe bus, goals counted as they go out."""

    def __init__(self):
        super().__init__(GT, 41)
        self.goals: list[int] = []  # the command receipt stamps of the goal candidates that went out
        self._lock = threading.Lock()
        self.probe.subscribe(self.cfg.grounding_node.goal_candidates_topic, "nav_msgs/msg/Path", self._on_goal)
        self.publish_pose((1.0, 4.705, 0.0))  # the GT start

    def _on_goal(self, msg, _info) -> None:
        with self._lock:
            self.goals.append(int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec))

    def raw(self, **doc) -> dict:
        return self.ask(doc)


@pytest.fixture(scope="module")
def rig():
    r = Rig()
    try:
        yield r
    finally:
        r.close()


def test_a_console_with_its_clock_30_s_off_is_grounded(rig):
    from mapg_robot.console.client import ConsoleClient

    client = ConsoleClient(rig.probe, rig.cfg, clock=lambda: time.time() + 30.0)
    try:
        wait_for(lambda: client.link.offset() is not None, 10.0, "an answered ping")
        off, err = client.link.offset()
        assert abs(off + 30.0) <= err + 0.05, (off, err)
        reply = client.send_command("go to the fridge")
        assert reply["status"] == "grounded" and reply["will_move"], reply
        wait_for(lambda: reply["stamp_ns"] in rig.goals, 10.0, "its goal")
    finally:
        client.close()


def test_a_command_sent_5_s_ago_is_refused_and_no_goal_goes_out(rig):
    before = rig.node.grounded
    old = rig.raw(text="go to the sofa", sent_s=time.time() - 5.0, clock_offset_s=0.0, origin="t-old", seq=1)
    assert old["status"] == "error" and old["kind"] == "stale_command" and old["will_move"] is False, old
    assert "s ago" in old["message"] and "\n" not in old["message"] and old["age_s"] >= 5.0
    fresh = rig.raw(text="go to the sofa", sent_s=time.time(), clock_offset_s=0.0, origin="t-old", seq=2)
    assert fresh["status"] == "grounded", fresh
    wait_for(lambda: fresh["stamp_ns"] in rig.goals, 10.0, "the fresh command's goal")
    assert old["stamp_ns"] not in rig.goals  # one worker, in order: the stale one would have gone out first
    assert rig.node.grounded == before + 1


def test_a_stop_is_never_too_old_and_a_repeated_number_is_refused(rig):
    stop = rig.raw(text="stop", sent_s=time.time() - 60.0, clock_offset_s=0.0, origin="t-stop", seq=1)
    assert stop["status"] == "stopped", stop
    first = rig.raw(text="go to the tv", sent_s=time.time(), clock_offset_s=0.0, origin="t-rep", seq=7)
    again = rig.raw(text="go to the tv", sent_s=time.time(), clock_offset_s=0.0, origin="t-rep", seq=7)
    assert first["status"] == "grounded" and again["kind"] == "stale_command", (first, again)
    assert "came after number 7" in again["message"]


def test_a_console_whose_pings_go_unanswered_does_not_send(rig):
    """A command queryable that holds every query (a hung node, or one behind a dead link) is matched,
    so the command would go out and wait; the console's pings get no answer and it does not send."""
    from mapg_robot.console.client import NOT_REACHABLE, ConsoleClient

    cfg = rig.cfg.model_copy(deep=True)
    cfg.grounding_node.command_key = "mapg/command_hung"
    cfg.console.link_wait_s = 0.3
    held: list = []
    q = rig.bus.session.declare_queryable(cfg.grounding_node.command_key, held.append)  # on the hub's session
    client = ConsoleClient(rig.probe, cfg)
    try:
        assert client.grounding_present(10.0)
        reply = client.send_command("go to the fridge")
        assert reply["status"] == "error" and reply["kind"] == "not_reachable" and reply["sent"] is False, reply
        assert reply["message"] == reply["error"] == NOT_REACHABLE and reply["will_move"] is False
        bodies = [x.payload.to_bytes() for x in held if x.payload is not None]
        assert bodies and all(b"mapg-ping/1" in b for b in bodies), bodies  # only pings reached it
    finally:
        client.close()
        q.undeclare()
