"""The secure profile's ACL with namespaced keys (bus/namespace.py): two robots, /robot1 and /robot2, behind
one TLS router (the robot role). Only control drives either robot's base; the authorised console commands,
queries and stops each robot through the router; a peer without credentials gets and moves nothing.
Real sessions on loopback, certificates made in a tmp dir (the helpers of test_bus_security)."""

from __future__ import annotations


import pytest

from mapg_robot.bus import Bus, certs
from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import serialize
from tests.test_bus_security import (TWIST, WAIT_S, Inbox, String, bare_peers, client, free_port, poll, secure,
                                     twist)

NS = ("/robot1", "/robot2")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> certs.SiteFiles:
    return certs.generate_site(tmp_path_factory.mktemp("site"))


@pytest.fixture()
def fleet(site):
    """(endpoint, {ns: base inbox}): a TLS router and one base per namespace subscribed to its /cmd_vel."""
    ep = f"tls/127.0.0.1:{free_port()}"
    router = Bus(secure(site, "robot", mode="router", listen=[ep]))
    bases, inboxes = [], {}
    for ns in NS:
        base = Bus(secure(site, "robot", mode="client", connect=[ep], namespace=ns))
        inboxes[ns] = Inbox()
        base.subscribe("/cmd_vel", TWIST, inboxes[ns])
        bases.append(base)
    yield ep, inboxes
    for b in bases:
        b.close()
    router.close()


def test_only_control_drives_each_namespaced_base(site, fleet):
    ep, inboxes = fleet
    with client(site, ep, "control") as ctl, client(site, ep, "console") as con, client(site, ep, "node") as node:
        pubs = []
        for i, ns in enumerate(NS):
            pubs.append((ctl.in_namespace(ns).publisher("/cmd_vel", TWIST), 0.1 * (i + 1)))  # 0.1 / 0.2 m/s
            pubs += [(con.in_namespace(ns).publisher("/cmd_vel", TWIST), 9.99),
                     (node.in_namespace(ns).publisher("/cmd_vel", TWIST), 5.0)]

        def tick():
            for pub, v in pubs:
                pub.publish(twist(v))

        assert poll(lambda: all(len(b.snapshot()) >= 10 for b in inboxes.values()), tick=tick)
    assert {m.linear.x for m in inboxes["/robot1"].snapshot()} == {0.1}
    assert {m.linear.x for m in inboxes["/robot2"].snapshot()} == {0.2}


def test_the_console_commands_and_stops_each_robot_through_the_router(site, fleet):
    ep, _inboxes = fleet
    with client(site, ep, "node") as edge, client(site, ep, "console") as con, client(site, ep, "control") as ctl:
        got = {ns: {"command": Inbox(), "stop": Inbox()} for ns in NS}
        for ns in NS:
            g = edge.in_namespace(ns)  # one edge session serving both robots' grounding nodes
            g.subscribe("/mapg/command", "std_msgs/msg/String", got[ns]["command"])
            g.subscribe("/mapg/stop", "std_msgs/msg/String", got[ns]["stop"])
            g.queryable("mapg/command", lambda _k, p, ns=ns: {"robot": ns, "echo": p.decode()})
        r1, r2 = con.in_namespace("/robot1"), con.in_namespace("/robot2")
        cmd1 = r1.publisher("/mapg/command", "std_msgs/msg/String")
        stop2 = r2.publisher("/mapg/stop", "std_msgs/msg/String")
        ctl_cmd = ctl.in_namespace("/robot1").publisher("/mapg/command", "std_msgs/msg/String")

        def tick():
            cmd1.publish(String(data="go, robot1"))
            stop2.publish(String(data="stop robot2"))
            ctl_cmd.publish(String(data="from control"))

        assert poll(lambda: len(got["/robot1"]["command"].snapshot()) >= 5 and got["/robot2"]["stop"].snapshot(),
                    tick=tick)
        assert {m.data for m in got["/robot1"]["command"].snapshot()} == {"go, robot1"}  # control's dropped
        assert got["/robot2"]["command"].snapshot() == [] and got["/robot1"]["stop"].snapshot() == []
        assert r1.query_json("mapg/command", "go", timeout_s=WAIT_S) == {"robot": "/robot1", "echo": "go"}
        assert r2.query_json("mapg/command", "go", timeout_s=WAIT_S) == {"robot": "/robot2", "echo": "go"}
        with pytest.raises(MapgError, match="no reply"):
            ctl.in_namespace("/robot1").query("mapg/command", "go", timeout_s=1.0)  # the ACL drops it


def test_a_peer_without_credentials_gets_nothing_in_any_namespace(site, fleet):
    ep, inboxes = fleet
    payload = serialize(twist(9.99), TWIST)
    intruders = bare_peers(site, ep)
    seen = Inbox()
    keys = [f"30/{ns.strip('/')}/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_"
            "9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a" for ns in NS]
    for s in intruders:
        s.declare_subscriber("**", lambda sample: sample.payload.to_bytes() != payload and seen(sample))
    with client(site, ep, "control") as ctl, client(site, ep, "node") as edge:
        edge.in_namespace("/robot1").queryable("mapg/command", lambda _k, _p: {"ok": True})
        pubs = [ctl.in_namespace(ns).publisher("/cmd_vel", TWIST) for ns in NS]

        def tick():
            for s in intruders:
                for k in keys:
                    s.put(k, payload, attachment=bytes(33))
            for pub in pubs:
                pub.publish(twist(0.1))

        assert poll(lambda: all(len(b.snapshot()) >= 10 for b in inboxes.values()), tick=tick)
        replies = [r for s in intruders for r in s.get("mapg/**", timeout=1.0)]
        lv = [r for s in intruders for k in ("**", "@ros2_lv/**") for r in s.liveliness().get(k, timeout=1.0)]
    for s in intruders:
        s.close()
    assert all({m.linear.x for m in b.snapshot()} == {0.1} for b in inboxes.values())
    assert not seen.snapshot() and not [r for r in replies if r.ok is not None] and not lv
