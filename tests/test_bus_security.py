"""Bus security, enforced by Zenoh: real sessions on loopback with real certificates made in a tmp dir.

A router (the robot role, as rmw_zenohd would run with `mapg bus zenoh-config`) listens on tls/ under
the secure profile; the base (robot role) subscribes /cmd_vel; control, node and console clients and
intruders connect. Waits poll with deadlines, never fixed sleeps.
"""

from __future__ import annotations

import datetime as dt
import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from mapg_robot.bus import Bus, certs
from mapg_robot.bus.presence import declare_presence
from mapg_robot.bus.zconfig import zenoh_settings
from mapg_robot.config.app import load_config
from mapg_robot.config.bus import BusConfig
from mapg_robot.errors import MapgError
from mapg_robot.msgs.typestore import msg_class, serialize
from tests.conftest import REPO

WAIT_S = 15.0
TWIST = "geometry_msgs/msg/Twist"
TWIST_KEY = "30/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
Twist = msg_class(TWIST)
Vector3 = msg_class("geometry_msgs/msg/Vector3")
String = msg_class("std_msgs/msg/String")


def twist(x: float):
    return Twist(linear=Vector3(x=x, y=0.0, z=0.0), angular=Vector3(x=0.0, y=0.0, z=0.0))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Inbox:
    def __init__(self) -> None:
        self.items: list = []
        self._lock = threading.Lock()

    def __call__(self, msg, _info=None) -> None:
        with self._lock:
            self.items.append(msg)

    def snapshot(self) -> list:
        with self._lock:
            return list(self.items)


def poll(pred, timeout_s: float = WAIT_S, tick=None) -> bool:
    """Call `tick` (e.g. publish once) and check `pred` until it holds or the deadline passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if tick is not None:
            tick()
        if pred():
            return True
        time.sleep(0.02)
    return pred()


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> certs.SiteFiles:
    return certs.generate_site(tmp_path_factory.mktemp("site"))


def tls_section(site: certs.SiteFiles, role: str, **extra) -> dict:
    cert, key = site.certificates[role]
    return {"root_ca_certificate": str(site.ca_certificate), "certificate": str(cert), "private_key": str(key), **extra}


def secure(site, role: str, *, tls: dict | None = None, auth: dict | None = None, **bus) -> BusConfig:
    security = {"profile": "secure", "tls": tls or tls_section(site, role), "auth": auth or {}}
    return BusConfig(domain_id=30, node_name=role, security=security, **bus)


@pytest.fixture()
def router(site):
    """(endpoint, router bus, base bus subscribed to /cmd_vel, its inbox)."""
    ep = f"tls/127.0.0.1:{free_port()}"
    r = Bus(secure(site, "robot", mode="router", listen=[ep]))
    base = Bus(secure(site, "robot", mode="client", connect=[ep]))
    inbox = Inbox()
    base.subscribe("/cmd_vel", TWIST, inbox)
    yield ep, r, base, inbox
    base.close()
    r.close()


def client(site, ep: str, role: str, **kw) -> Bus:
    return Bus(secure(site, role, mode="client", connect=[ep], **kw))


def bare_peers(site, ep: str) -> list:
    """Zenoh peers without credentials at the router's port: tcp/, and tls/ trusting the CA but showing no
    certificate (a peer "opens" and keeps retrying in the background)."""
    port = ep.rsplit(":", 1)[1]
    peers = []
    for locator in (f"tcp/127.0.0.1:{port}", ep):
        conf = zenoh.Config()
        conf.insert_json5("mode", json.dumps("peer"))
        conf.insert_json5("connect/endpoints", json.dumps([locator]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        if locator.startswith("tls/"):
            conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(site.ca_certificate)))
        peers.append(zenoh.open(conf))
    return peers


def test_only_the_control_role_drives_and_reads_cmd_vel(site, router):
    ep, _r, _base, inbox = router
    with client(site, ep, "control") as ctl, client(site, ep, "console") as con, client(site, ep, "node") as node:
        ctl_pub, con_pub, node_pub = (b.publisher("/cmd_vel", TWIST) for b in (ctl, con, node))
        state_pub = ctl.publisher("/mapg/control/state", "std_msgs/msg/String")
        con_cmd_vel, con_state = Inbox(), Inbox()
        con.subscribe("/cmd_vel", TWIST, con_cmd_vel)
        con.subscribe("/mapg/control/state", "std_msgs/msg/String", con_state)

        def tick():  # the console and a pipeline node try 9.99 m/s while control sends 0.1
            con_pub.publish(twist(9.99))
            node_pub.publish(twist(5.0))
            ctl_pub.publish(twist(0.1))
            state_pub.publish(String(data="driving"))

        assert poll(lambda: len(inbox.snapshot()) >= 20 and con_state.snapshot(), tick=tick)
        assert {m.linear.x for m in inbox.snapshot()} == {0.1}  # nothing but control's reached the base
        # the console's own session delivers its own sample locally; control's never reaches it
        assert 0.1 not in {m.linear.x for m in con_cmd_vel.snapshot()}


def test_commands_only_from_consoles_and_latched_topics_and_liveliness_pass(site, router):
    ep, _r, _base, _inbox = router
    with client(site, ep, "node") as grounding, client(site, ep, "console") as con, client(site, ep, "control") as ctl:
        commands, latched = Inbox(), Inbox()
        grounding.subscribe("/mapg/command", "std_msgs/msg/String", commands)
        grounding.queryable("mapg/command", lambda _k, payload: {"echo": payload.decode()})
        grounding.publisher("/tf_static", "std_msgs/msg/String").publish(String(data="latched"))
        con_cmd, ctl_cmd = (b.publisher("/mapg/command", "std_msgs/msg/String") for b in (con, ctl))

        def tick():
            ctl_cmd.publish(String(data="from control"))
            con_cmd.publish(String(data="from console"))

        assert poll(lambda: len(commands.snapshot()) >= 5, tick=tick)
        assert {m.data for m in commands.snapshot()} == {"from console"}
        assert con.query_json("mapg/command", "go", timeout_s=WAIT_S) == {"echo": "go"}
        with pytest.raises(MapgError, match="no reply"):
            ctl.query("mapg/command", "go", timeout_s=1.0)  # the ACL drops control's query at the router
        # transient_local (zenoh-ext @adv keys) and rmw_zenoh liveliness (@ros2_lv) pass the ACL
        con.subscribe("/tf_static", "std_msgs/msg/String", latched)
        assert poll(lambda: latched.snapshot())

        def console_token_seen() -> bool:
            replies = ctl.session.liveliness().get("@ros2_lv/**", timeout=2.0)
            return any(r.ok is not None and str(r.ok.key_expr).endswith("/console") for r in replies)

        assert poll(console_token_seen)
        # a console's presence token passes, one posing as the planner does not
        fake, own = declare_presence(con, "planner"), declare_presence(con, "console")

        def presence() -> set[str]:
            replies = ctl.session.liveliness().get("mapg/nodes/**", timeout=2.0)
            return {str(r.ok.key_expr).split("/")[-2] for r in replies if r.ok is not None}

        assert poll(lambda: "console" in presence())
        assert "planner" not in presence()
        fake.close(), own.close()


def test_a_console_teleops_through_the_router_and_a_peer_without_credentials_cannot(site, router):
    """The console's teleop intent (control_node.teleop_topic, the same topic as on one machine) reaches the
    control node through the secure router; a bare peer's does not, and it does not receive the console's."""
    ep, _r, _base, _inbox = router
    topic = load_config(None, environ={}).control_node.teleop_topic
    key = TWIST_KEY.replace("30/cmd_vel/", f"30/{topic.strip('/')}/")
    bare = bare_peers(site, ep)
    payload = serialize(twist(9.99), TWIST)
    heard = Inbox()
    for s in bare:
        s.declare_subscriber(key, lambda sample: sample.payload.to_bytes() != payload and heard(sample))
    with client(site, ep, "control") as ctl, client(site, ep, "console") as con:
        intents = Inbox()
        ctl.subscribe(topic, TWIST, intents)
        pub = con.publisher(topic, TWIST)

        def tick():
            for s in bare:
                s.put(key, payload, attachment=bytes(33))
            pub.publish(twist(0.2))

        assert poll(lambda: len(intents.snapshot()) >= 20, tick=tick)
    for s in bare:
        s.close()
    assert {m.linear.x for m in intents.snapshot()} == {0.2} and not heard.snapshot()


def test_an_unauthenticated_peer_can_do_nothing(site, router):
    """The issue's intruder: a bare Zenoh peer with no credentials putting Twist at 9.99 m/s."""
    ep, _r, _base, inbox = router
    attachment = bytes(33)
    payload = serialize(twist(9.99), TWIST)
    intruders = bare_peers(site, ep)
    seen = Inbox()  # samples that are not the intruders' own (those their sessions deliver locally)
    for s in intruders:
        s.declare_subscriber(TWIST_KEY, lambda sample: sample.payload.to_bytes() != payload and seen(sample))
    with client(site, ep, "control") as ctl:
        pub = ctl.publisher("/cmd_vel", TWIST)

        def tick():
            for s in intruders:
                s.put(TWIST_KEY, payload, attachment=attachment)
            pub.publish(twist(0.1))

        assert poll(lambda: len(inbox.snapshot()) >= 20, tick=tick)
    for s in intruders:
        s.close()
    assert {m.linear.x for m in inbox.snapshot()} == {0.1} and not seen.snapshot()


def test_a_client_without_a_certificate_is_refused_in_one_sentence(site, router):
    ep = router[0]
    cfg = BusConfig(mode="client", connect=[ep], security={"tls": {"root_ca_certificate": str(site.ca_certificate)}})
    with pytest.raises(MapgError) as err:
        Bus(cfg)
    assert "TLS handshake failed" in str(err.value) and "\n" not in str(err.value)


def test_server_only_tls_without_the_profile(site):
    """TLS without mTLS: the client checks the listener's certificate and shows none itself."""
    ep = f"tls/127.0.0.1:{free_port()}"
    listen_tls = tls_section(site, "robot", enable_mtls=False)
    with Bus(BusConfig(domain_id=30, listen=[ep], security={"tls": listen_tls})) as listener, \
            Bus(BusConfig(domain_id=30, mode="client", connect=[ep], security={"tls": {
                "root_ca_certificate": str(site.ca_certificate), "enable_mtls": False}})) as talker:
        inbox = Inbox()
        listener.subscribe("/chatter", "std_msgs/msg/String", inbox)
        pub = talker.publisher("/chatter", "std_msgs/msg/String")
        assert poll(lambda: inbox.snapshot(), tick=lambda: pub.publish(String(data="hi")))


def test_a_certificate_of_another_ca_is_refused(site, router, tmp_path):
    ep = router[0]
    other = certs.generate_site(tmp_path / "other", roles=["control"])
    cert, key = other.certificates["control"]
    # trusting our CA: our own check says so before Zenoh is involved
    with pytest.raises(MapgError, match="was not issued by the CA"):
        client(site, ep, "control", tls=tls_section(site, "control", certificate=str(cert), private_key=str(key)))
    # a consistent other site: the router refuses the handshake
    with pytest.raises(MapgError, match="TLS handshake failed") as err:
        client(other, ep, "control")
    assert "\n" not in str(err.value)


def test_an_expired_certificate_is_refused(site, router, tmp_path):
    ep = router[0]
    ca_key = certs.load_private_key(site.directory / "ca.key")
    ca_cert = certs.load_certificate(site.ca_certificate)
    key, cert = certs.issue(ca_key, ca_cert, "control", days=1,
                            not_before=dt.datetime.now(dt.timezone.utc) - dt.timedelta(days=3))
    certs.write_pair(key, cert, tmp_path / "old.pem", tmp_path / "old.key")
    expired = tls_section(site, "control", certificate=str(tmp_path / "old.pem"), private_key=str(tmp_path / "old.key"))
    with pytest.raises(MapgError, match="expired on"):
        client(site, ep, "control", tls=expired)
    with pytest.raises(MapgError, match="TLS handshake failed"):  # without our check, Zenoh's handshake refuses it
        client(site, ep, "control", tls={**expired, "check_files": False})


def test_user_password_on_top_of_mtls(site, tmp_path):
    ep = f"tls/127.0.0.1:{free_port()}"
    auth = {"dictionary_file": str(site.dictionary_file)}
    with Bus(secure(site, "robot", mode="router", listen=[ep], auth=auth)):
        good = {"user": "control", "password_file": str(site.password_files["control"])}
        with client(site, ep, "control", auth=good):
            pass
        (tmp_path / "wrong").write_text("not-the-password\n")
        with pytest.raises(MapgError, match="user 'control' or its password was refused") as err:
            client(site, ep, "control", auth={"user": "control", "password_file": str(tmp_path / "wrong")})
        assert "not-the-password" not in str(err.value)
        with pytest.raises(MapgError, match="TLS handshake failed|refused"):
            client(site, ep, "control")  # the right certificate, no password


def test_a_custom_acl_by_interface_is_written_out_as_is():
    """bus.security.acl without the profile: plain tcp on loopback, subject = interface lo, chatter only."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    acl = {"enabled": True, "default_permission": "deny",
           "rules": [{"id": "chatter", "messages": ["put", "declare_subscriber", "liveliness_token"],
                      "key_exprs": ["*/chatter/**", "@ros2_lv/**"], "permission": "allow"}],
           "subjects": [{"id": "local", "interfaces": ["lo"]}],
           "policies": [{"rules": ["chatter"], "subjects": ["local"]}]}
    with Bus(BusConfig(domain_id=30, listen=[ep], security={"acl": acl})) as listener, \
            Bus(BusConfig(domain_id=30, connect=[ep])) as talker:
        chatter, cmd_vel = Inbox(), Inbox()
        listener.subscribe("/chatter", "std_msgs/msg/String", chatter)
        listener.subscribe("/cmd_vel", TWIST, cmd_vel)
        pub, twist_pub = talker.publisher("/chatter", "std_msgs/msg/String"), talker.publisher("/cmd_vel", TWIST)

        def tick():
            twist_pub.publish(twist(9.99))
            pub.publish(String(data="hi"))

        assert poll(lambda: len(chatter.snapshot()) >= 10, tick=tick)
        assert not cmd_vel.snapshot()


def test_secure_profile_config_rules_and_no_secret_in_dumps(site, tmp_path):
    with pytest.raises(ValueError, match="needs tls.root_ca_certificate"):
        BusConfig(security={"profile": "secure"})
    with pytest.raises(ValueError, match="only tls/ or quic/ endpoints"):
        secure(site, "control", connect=["tcp/127.0.0.1:7447"])
    with pytest.raises(ValueError, match="unknown|Input should be"):
        BusConfig(security={"acl": {"rules": [{"id": "r", "messages": ["publish"], "permission": "allow",
                                               "key_exprs": ["**"]}]}})
    cfg = secure(site, "control", robot="192.168.1.10",
                 auth={"user": "control", "password_file": str(site.password_files["control"])})
    assert cfg.connect_endpoints() == ["tls/192.168.1.10:7447"]
    assert not BusConfig().multicast_scouting
    password = site.password_files["control"].read_text().strip()
    masked = json.dumps(zenoh_settings(cfg, secrets=False))
    assert password not in masked and "********" in masked and "access_control" not in masked  # a client
    yaml_file = tmp_path / "site.yaml"
    yaml_file.write_text("bus:\n  " + json.dumps({"mode": "client", "security": cfg.security.model_dump(mode="json")}) + "\n")
    loaded = load_config(yaml_file)
    assert loaded.bus.security.auth.password_file == site.password_files["control"]
    p = subprocess.run([sys.executable, "-m", "mapg_robot", "config", "dump", "-c", str(yaml_file)],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert p.returncode == 0 and "security:" in p.stdout and "profile: secure" in p.stdout and password not in p.stdout
    with open(site.certificates["control"][1]) as f:
        assert f.read().splitlines()[1] not in p.stdout


def test_gen_certs_cli_and_router_config(tmp_path):
    run = lambda *a, **env: subprocess.run([sys.executable, "-m", "mapg_robot", *a], capture_output=True, text=True,
                                           cwd=REPO, timeout=120, env={**__import__("os").environ, **env})
    p = run("bus", "gen-certs", str(tmp_path / "s"), "--host", "ai-worker.local")
    assert p.returncode == 0, p.stderr
    for name in ("ca.pem", "robot.pem", "robot.key", "control.pem", "console.password", "usrpwd.txt"):
        assert (tmp_path / "s" / name).exists()
    assert (tmp_path / "s" / "control.key").stat().st_mode & 0o077 == 0
    assert certs.check_certificate(tmp_path / "s" / "console.pem", tmp_path / "s" / "console.key",
                                   tmp_path / "s" / "ca.pem") == "console"
    again = run("bus", "gen-certs", str(tmp_path / "s"))
    assert again.returncode == 1 and again.stderr.strip().count("\n") == 0 and "--overwrite" in again.stderr
    s = tmp_path / "s"
    env = {"MAPG_BUS__MODE": "router", "MAPG_BUS__LISTEN": '["tls/127.0.0.1:7447"]',
           "MAPG_BUS__SECURITY__PROFILE": "secure", "MAPG_BUS__SECURITY__TLS__ROOT_CA_CERTIFICATE": str(s / "ca.pem"),
           "MAPG_BUS__SECURITY__TLS__CERTIFICATE": str(s / "robot.pem"),
           "MAPG_BUS__SECURITY__TLS__PRIVATE_KEY": str(s / "robot.key")}
    out = run("bus", "zenoh-config", "-o", str(tmp_path / "router.json5"), **env)
    assert out.returncode == 0, out.stderr
    doc = json.loads((tmp_path / "router.json5").read_text())
    assert doc["access_control"]["default_permission"] == "deny" and doc["transport"]["link"]["tls"]["enable_mtls"]
    conf = zenoh.Config.from_file(str(tmp_path / "router.json5"))  # what rmw_zenohd would load
    assert json.loads(str(conf))["access_control"]["enabled"] is True
