"""Issue 5, faults: a node crashing leaves the others running and the base stopped.

Real Zenoh loopback throughout. (1) presence tokens join / leave, also when the owning process is
SIGKILLed; (2) in one process (`Runtime`): the planner's worker dies mid-motion -> the control node
stops the base at once and refuses trajectories, grounding still answers, the runtime keeps running;
(3) one node per process: `mapg node planner` is SIGKILLed while the base follows its trajectory ->
zero Twist, the grounding node in the other process still answers.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import REPO, free_port, loopback_bus_config, wait_until
from tests.test_node_runtime import GT, PoseFeed, _moving, fixed_map_rig, running, ticks_pass


def _bus(endpoint: str, listen: bool, domain: int = 41, name: str = "t"):
    from mapg_robot.bus.session import Bus

    return Bus(loopback_bus_config(endpoint, name, listen, domain))


def test_presence_watch_sees_nodes_join_and_leave(loopback_endpoint):
    from mapg_robot.bus.presence import PresenceWatch, declare_presence

    events = []
    with _bus(loopback_endpoint, True) as a, _bus(loopback_endpoint, False) as b:
        early = declare_presence(b, "mapping")  # alive before the watch: reported through history
        time.sleep(0.2)
        watch = PresenceWatch(a, lambda n, alive: events.append((n, alive)))
        assert wait_until(lambda: watch.alive() == {"mapping"}, 3.0)
        token = declare_presence(b, "planner")
        assert wait_until(lambda: ("planner", True) in events, 3.0)
        token.close()
        assert wait_until(lambda: ("planner", False) in events, 3.0)
        assert watch.alive() == {"mapping"} and watch.lost() == {"planner"}
        early.close()
        assert wait_until(lambda: watch.lost() == {"mapping", "planner"}, 3.0)
        other_domain = _bus(loopback_endpoint, False, domain=42)
        declare_presence(other_domain, "grounding")
        time.sleep(0.3)
        assert "grounding" not in watch.alive()  # another ROS domain is another robot
        other_domain.close()
    with pytest.raises(Exception, match="not a node name"):
        from mapg_robot.bus.presence import presence_key

        with _bus(f"tcp/127.0.0.1:{free_port()}", True) as c:
            presence_key(c, "a/b")


def test_a_killed_process_is_seen_gone_at_once(loopback_endpoint):
    from mapg_robot.bus.presence import PresenceWatch

    code = ("import sys, time\n"
            "from tests.test_node_faults import _bus\n"
            "from mapg_robot.bus.presence import declare_presence\n"
            f"b = _bus({loopback_endpoint!r}, False)\n"
            "declare_presence(b, 'planner'); print('ready', flush=True); time.sleep(60)\n")
    with _bus(loopback_endpoint, True) as a:
        watch = PresenceWatch(a)
        proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "ready"
            assert wait_until(lambda: "planner" in watch.alive(), 5.0)
            t0 = time.monotonic()
            proc.send_signal(signal.SIGKILL)
            assert wait_until(lambda: "planner" in watch.lost(), 3.0)
            print(f"\nSIGKILLed peer seen gone after {1e3 * (time.monotonic() - t0):.0f} ms")
        finally:
            proc.kill()
            proc.wait(5)


@pytest.fixture
def rig():
    with running(fixed_map_rig(43)) as rig:
        yield rig


def _state(rig, since: float, pred, timeout_s: float = 3.0):
    got = rig.inbox["state"].wait_for(lambda t, m: t > since and pred(json.loads(m.data)), timeout_s)
    return None if got is None else json.loads(got[1].data)


def test_a_dead_planner_worker_stops_the_base_and_the_others_keep_running(rig):
    from mapg_robot.msgs.nav import string_msg

    rt = rig.runtime
    planner, control = rt.nodes["planner"], rt.nodes["control"]
    with PoseFeed(rig):
        out = rig.send("go two meters in front of the sofa")
        assert out.trajectory is not None, out.plan or out.result
        assert rig.cmd_vel.wait_for(lambda t, m: t > out.sent_s and _moving(m), 3.0) is not None

        def fault(*_a, **_k):
            raise RuntimeError("injected fault")

        planner._planner.plan = fault  # the next goal kills the planner's worker thread
        t_fault = time.perf_counter()
        rig.command_pub.publish(string_msg("go to the fridge"))
        st = _state(rig, t_fault, lambda d: d["peers_lost"] == ["planner"] and d["status"] == "cancelled")
        assert st is not None and "node 'planner' went away" in st["reason"]
        zero = rig.cmd_vel.wait_for(lambda t, m: t > t_fault and not _moving(m), 2.0)
        assert zero is not None
        ticks_pass(control)
        assert not any(_moving(m) for t, m in rig.cmd_vel.items() if t > zero[0] + 0.05)
        assert planner.failure and "injected fault" in planner.failure
        assert control.status().level == 2 and "planner" in control.status().message
        # the others keep running: the runtime is not stopping, grounding answers, control ticks
        assert not rt.wait(0.0)
        reply = json.loads(rig.probe.query(rig.cfg.grounding_node.command_key, "where is the bed?", timeout_s=5))
        assert reply["status"] == "grounded"
        ticks_pass(control, 5)
        assert rt.failures == [planner.failure]


def test_a_peer_lost_while_idle_sends_no_twist_and_refuses_trajectories(rig):
    rt = rig.runtime
    planner, control = rt.nodes["planner"], rt.nodes["control"]
    with PoseFeed(rig):
        assert wait_until(lambda: "planner" in control.peers.alive(), 3.0)
        t0 = time.perf_counter()
        planner._withdraw_presence()  # as when its process ends: the token goes, nothing was moving
        st = _state(rig, t0, lambda d: d["peers_lost"] == ["planner"])
        assert st is not None and st["status"] != "cancelled"
        ticks_pass(control)
        assert not [m for t, m in rig.cmd_vel.items() if t > t0], "an idle base got Twist for a lost peer"
        assert control.status().level == 2 and "planner" in control.status().message


def test_the_nodes_event_topics_are_never_dropped(rig):
    """Stop, cancel, results, trajectories and graph deltas go out with EVENT_QOS (congestion: block)."""
    import zenoh

    from mapg_robot.bus.keys import EVENT_QOS

    g, p = rig.runtime.nodes["grounding"], rig.runtime.nodes["planner"]
    for pub in (g.stop_pub, g.cancel_pub, g.result_pub, p.traj_pub, p.path_pub, p.result_pub, p.cancel_pub,
                rig.command_pub):
        assert pub.qos == EVENT_QOS and pub._pub.congestion_control == zenoh.CongestionControl.BLOCK, pub.key


def _env(rig) -> dict[str, str]:
    # the node listens too: Zenoh peers gossip locators, so the probe (connect-only) reaches it directly
    listen = [f"tcp/127.0.0.1:{free_port()}"]
    return {**os.environ, "MAPG_BUS__CONNECT": json.dumps([rig.endpoint]), "MAPG_BUS__LISTEN": json.dumps(listen),
            "MAPG_BUS__DOMAIN_ID": str(rig.cfg.bus.domain_id), "MAPG_BUS__MULTICAST_SCOUTING": "false"}


def test_killing_the_planner_process_mid_motion_stops_the_base():
    """Grounding + control in this process, `mapg node planner` in another, SIGKILLed while driving."""
    from mapg_robot.bus.presence import PresenceWatch

    rig = fixed_map_rig(44, nodes=("grounding", "control"))
    cfg, proc = rig.cfg, None
    try:
        rig.start()
        rig.wait_ready(10.0)
        watch = PresenceWatch(rig.probe)
        proc = subprocess.Popen([sys.executable, "-m", "mapg_robot", "node", "planner", "--map", str(GT)],
                                cwd=REPO, env=_env(rig), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        assert wait_until(lambda: "planner" in watch.alive() or proc.poll() is not None, 60.0), "planner never came up"
        assert proc.poll() is None, proc.stderr.read()
        # its subscriptions propagate (a loaded CI box took more than the 1 s once): the grounding's
        # goal candidates must reach it before the command goes out
        goals = rig.runtime.nodes["grounding"].candidates_pub
        assert goals.wait_for_subscribers(20.0, settle_s=0.5), "the planner process never subscribed to the goals"
        with PoseFeed(rig):
            out = rig.send("go two meters in front of the sofa", timeout_s=20.0)
            assert out.trajectory is not None, out.plan or out.result
            assert rig.cmd_vel.wait_for(lambda t, m: t > out.sent_s and _moving(m), 3.0) is not None
            t_kill = time.perf_counter()
            proc.send_signal(signal.SIGKILL)
            proc.wait(5)
            st = _state(rig, t_kill, lambda d: d["peers_lost"] == ["planner"], 3.0)
            assert st is not None and st["status"] == "cancelled", st
            zero = rig.cmd_vel.wait_for(lambda t, m: t > t_kill and not _moving(m), 2.0)
            assert zero is not None
            print(f"\nplanner SIGKILLed -> zero Twist after {1e3 * (zero[0] - t_kill):.0f} ms")
            ticks_pass(rig.runtime.nodes["control"])
            assert not any(_moving(m) for t, m in rig.cmd_vel.items() if t > zero[0] + 0.05)
            reply = json.loads(rig.probe.query(cfg.grounding_node.command_key, "where is the bed?", timeout_s=5))
            assert reply["status"] == "grounded"
            assert not rig.runtime.wait(0.0) and rig.runtime.failures == []
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(5)
        rig.close()
