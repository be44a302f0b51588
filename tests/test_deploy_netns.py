"""Issue 17: the split deployment across hosts, as Linux network namespaces on one bridge (root only).

One secure site (mapg bus gen-certs, every process with its role's certificate, tls/ only, the router's
role ACL): robot (router, `mapg sim --live`, `mapg node control`), edge (`mapg run --nodes
grounding,planner`), operator (the consoles' client), the robot's link shaped like Wi-Fi
(bench/netns.py: tc netem when the kernel has it; without it only the rate, and the test says so).
Real processes in real namespaces (`ip netns exec`), torn down after, even on failure. Waits poll
events with deadlines, never fixed sleeps (an outage is held for its length by design).
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from mapg_robot.bench.netns import netns_unavailable

REASON = netns_unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"no network namespaces here: {REASON}")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from mapg_robot.bench.deploy import Deployment

    with Deployment(tmp_path_factory.mktemp("deploy"), secure=True) as d:
        print(f"\nrobot link: {d.shaping.note}")
        d.command("go to the fridge")  # warm-up: the grounding node's first query builds its caches
        d.stop()
        d.settle()
        yield d


def _cmd_timeout() -> float:
    from mapg_robot.config.app import load_config

    from tests.conftest import REPO

    return load_config(REPO / "configs" / "deploy" / "robot.yaml", environ={}).robot.base.cmd_timeout_s


def drive(site, text: str = "go to the fridge") -> dict:
    r = site.command(text)
    states = [(e["status"], e["reason"]) for e in site.base.after(r["sent"], "state")]  # the control node's view
    assert r["reply"] is not None and r["reply"]["status"] == "grounded", (r, states)
    assert r.get("traj") is not None and r.get("moving") is not None, (r, states)
    return r


def test_the_authorised_console_drives_through_the_router_and_stops_it(site):
    r = drive(site)
    print(f"command -> trajectory on the robot {r['traj'] - r['sent']:.3f} s, plan {r['plan']}")
    t_stop, t_zero = site.stop()
    assert t_zero is not None and t_zero - t_stop < 0.5, "STOP did not reach the base as a zero Twist"
    print(f"stop -> zero Twist on the robot {1e3 * (t_zero - t_stop):.1f} ms")
    assert site.settle()


@pytest.mark.parametrize("hold_s", [0.5, 5.0])
def test_a_link_outage_stops_the_base_and_nothing_resumes_until_a_new_command(site, hold_s):
    timeout = _cmd_timeout()
    drive(site, "go two meters in front of the sofa")
    out = site.outage(hold_s, watch_s=2.0)
    print(f"outage {hold_s:g} s: zero Twist {out['zero_s']:.3f} s after the cut, speed < 5 cm/s after {out['slow_s']}")
    assert out["zero_s"] is not None and out["zero_s"] <= timeout, out  # stale localisation: the base's zero
    assert out["replayed"] == 0 and out["speed_after"] is not None and out["speed_after"] < 0.01, out
    # a new command moves it again. Known: after 5 s under TLS the edge's planner gets fresh poses only
    # some seconds after the link is back; it refuses to plan from its pre-outage pose (stale_pose, one
    # sentence: edge.yaml planner_node.max_pose_age_s), so the operator's command is repeated, as a person would
    refusals = []
    for attempt in range(4):
        r = site.command("go to the fridge")
        if r.get("moving") is not None:
            break
        refusals.append((r.get("plan") or {}).get("message") or (r.get("reply") or {}).get("message"))
        site.stop()
        site.settle()
    print(f"moving again after the outage at the command's attempt {attempt + 1}; before: {refusals}")
    assert r.get("moving") is not None, r
    # never planned from a stale pose: the start pose was at most max_pose_age_s old when planning began, which
    # was after the command was sent (the namespaces share one clock)
    from mapg_robot.config.app import load_config

    from tests.conftest import REPO

    limit = load_config(REPO / "configs" / "deploy" / "edge.yaml", environ={}).planner_node.max_pose_age_s
    traj = next(e for e in site.base.after(r["sent"], "traj"))
    assert traj["age_s"] <= limit + (traj["t"] - r["sent"]), (traj, r)
    site.stop()
    assert site.settle()


def _replayed_motion(site, out: dict, reply: dict | None) -> tuple[dict | None, dict | None]:
    """After the reply to the command typed during the outage: any trajectory or motion since the link came
    back (waited for: the command, if it drove, would be planned and followed within these bounds)."""
    from mapg_robot.bench.deploy import moving

    print(f"reply to the command typed during the outage: {reply}")
    traj = site.base.wait_for(lambda e: e["ev"] == "traj" and e["t"] > out["back"], 10.0)
    motion = site.base.wait_for(lambda e: moving(e) and e["t"] > out["back"], 5.0)
    return traj, motion


def test_a_command_typed_during_the_outage_is_not_replayed_as_motion(site):
    """Layer 1: the console's pings go unanswered, so it does not send, and says so in one sentence."""
    from mapg_robot.console.client import NOT_REACHABLE

    drive(site, "go to the fridge")  # the same goal again during the outage: it plans from where the base stopped
    out = site.outage(4.0, watch_s=0.0, during="go to the fridge")  # typed once the console saw the link down
    try:
        reply = site.console.wait_for(lambda e: e["ev"] == "reply" and e["t"] > out["cut"], 40.0)
        assert reply is not None and reply["kind"] == "not_reachable" and reply["message"] == NOT_REACHABLE, reply
        traj, motion = _replayed_motion(site, out, reply)
    finally:
        site.stop()
        site.settle()
    assert out["replayed"] == 0 and traj is None and motion is None, (reply, traj, motion)
    from tests.conftest import wait_for

    wait_for(site.link_fresh, 30.0, "the console to see the robot again (its pings answered)")


def test_a_command_that_left_during_the_outage_is_refused_by_its_age(site):
    """Layer 2: sent anyway (the console's check skipped), it waits in the reliable link; when the link is
    back the grounding node receives it seconds old and refuses it in one sentence: nothing moves."""
    drive(site, "go to the fridge")
    out = site.outage(2.0, watch_s=0.0, during="go to the fridge", force=True)
    try:  # TCP delivers the queued query once it retransmits: wait for that reply, then for a plan and motion
        reply = site.console.wait_for(lambda e: e["ev"] == "reply" and e["t"] > out["cut"], 40.0)
        assert reply is not None, "the command sent during the outage never reached the grounding node"
        assert reply["status"] == "error" and reply["kind"] == "stale_command", reply
        assert "s ago" in reply["message"] and "\n" not in reply["message"], reply
        traj, motion = _replayed_motion(site, out, reply)
    finally:
        site.stop()
        site.settle()
    assert out["replayed"] == 0 and traj is None and motion is None, (reply, traj, motion)


def test_a_peer_without_credentials_on_the_operator_network_gets_nothing(site):
    res = site.intrude(4.0)
    assert res == {"received": 0, "replies": 0, "reached_base": 0, "teleop_reached": 0, "planned": 0}, res


def test_the_intruder_probe_does_reach_an_open_router(tmp_path):
    """The negative control of the test above: the same intruder, an open router, a base listening."""
    from mapg_robot.bench.deploy import PORT, Probe
    from mapg_robot.bench.netns import Lan

    from tests.conftest import REPO

    robot_cfg = REPO / "configs" / "deploy" / "robot.yaml"
    env = {**__import__("os").environ, "MAPG_BUS__DOMAIN_ID": "30"}
    with Lan(["robot", "operator"]) as lan:
        log = open(tmp_path / "router.log", "w")
        lan.spawn("robot", [sys.executable, "-m", "mapg_robot", "bus", "router", "-c", str(robot_cfg), "--listen",
                            f"tcp/0.0.0.0:{PORT}"], {**env, "MAPG_BUS__CONNECT": "[]"}, stdout=log)
        end = time.monotonic() + 120
        while "listening on" not in (tmp_path / "router.log").read_text() and time.monotonic() < end:
            time.sleep(0.05)  # an event in the router's output, polled
        base = Probe(lan, "robot", "base", robot_cfg, env)
        assert base.wait_for(lambda e: e["ev"] == "ready", 120.0) is not None
        ep = f"tcp/{lan.ip['robot']}:{PORT}"
        p = subprocess.run(lan.argv("operator", [sys.executable, "-m", "mapg_robot.bench.deploy_probe", "intruder",
                                                 ep, "-", "3"]), capture_output=True, text=True, env=env, timeout=120)
        res = next(json.loads(line) for line in p.stdout.splitlines() if '"intruder"' in line)
        assert res["replies"] > 0  # the base probe's liveliness tokens at least
        assert base.wait_for(lambda e: e["ev"] == "twist" and e["v"][0] > 5.0, 10.0) is not None
        assert base.wait_for(lambda e: e["ev"] == "teleop" and e["v"][0] > 5.0, 10.0) is not None
        log.close()

