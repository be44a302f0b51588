"""`bus.security` rendered into Zenoh session settings: TLS / mTLS, user/password, access control.

Zenoh enforces all of it: the TLS handshake (a certificate of the site's CA on both sides with mTLS),
`transport/auth/usrpwd` (a listener with a dictionary refuses a session without a listed user and its
password), and `access_control` on every face of a session that has it (ingress: what a neighbour may
send us; egress: what we pass on to it). ACL subjects are per face: traffic relayed by a router arrives
with the router's identity, so the robot role (routers, the base, the simulator) is trusted to relay
everything, and every session that accepts connections gets the role ACL under `profile: secure`, so
each publisher meets it at its first hop.

What we check before Zenoh sees it: the files exist and the certificate is valid now, from the CA and
matches its key (bus/certs.py), so those faults are one sentence here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mapg_robot.config.bus import BusConfig
from mapg_robot.config.bus_security import ALL_MESSAGES, BusSecurity
from mapg_robot.errors import MapgError

SECRET = "********"
TLS_PROTOCOLS = ("tls", "quic")
#: Key expressions covering everything: '**' does not match verbatim chunks ('@...'), which rmw_zenoh
#: liveliness tokens (@ros2_lv) and zenoh-ext's advanced publishers (<key>/@adv/...) use.
EVERYTHING = ["**", "@ros2_lv/**", "**/@adv/**"]
_READ_MESSAGES = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]
#: A console's liveliness tokens: rmw_zenoh's graph and its own presence (bus/presence.py), so it cannot
#: pose as a pipeline node whose presence the control node watches.
CONSOLE_TOKENS = ["@ros2_lv/**", "mapg/nodes/*/*/console/*"]


def _topic_keys(topics: list[str]) -> list[str]:
    """Key expressions of these ROS topics in any domain, any type and any robot namespace (bus/namespace.py):
    '/cmd_vel' -> '*/cmd_vel/**' and '*/**/cmd_vel/**' (30/robot1/cmd_vel/..., 30/site/robot2/cmd_vel/...)."""
    return [k for t in topics for k in (f"*/{t.strip('/')}/**", f"*/**/{t.strip('/')}/**")]


def _raw_keys(keys: list[str]) -> list[str]:
    """Raw mapg/ keys with and without a robot namespace: 'mapg/command' -> 'mapg/command', 'mapg/*/command'
    (a namespace is one mangled chunk after mapg/: mapg/%robot1/command)."""
    return [v for k in keys for v in (k, f"mapg/*/{k[len('mapg/'):]}")]


def _rule(rid: str, messages: list[str] | tuple[str, ...], flows: list[str], permission: str, keys: list[str]) -> dict:
    return {"id": rid, "messages": list(messages), "flows": flows, "permission": permission, "key_exprs": keys}


def secure_acl(sec: BusSecurity, use_usernames: bool) -> dict[str, Any]:
    """The `access_control` of the secure profile: roles by certificate common name (and user name)."""
    r = sec.roles
    cmd_vel, commands = _topic_keys(r.cmd_vel_topics), _topic_keys(r.command_topics)
    console_puts = _topic_keys([*r.command_topics, *r.stop_topics, *r.teleop_topics])
    both, ingress, egress = ["ingress", "egress"], ["ingress"], ["egress"]
    rules = [
        _rule("everything", ALL_MESSAGES, both, "allow", EVERYTHING),
        _rule("console_read", _READ_MESSAGES, ingress, "allow", EVERYTHING),
        _rule("console_receive", ALL_MESSAGES, egress, "allow", EVERYTHING),
        _rule("console_put", ["put"], ingress, "allow", console_puts),
        _rule("console_tokens", ["liveliness_token"], ingress, "allow", CONSOLE_TOKENS),
        _rule("no_cmd_vel_put", ["put", "delete"], ingress, "deny", cmd_vel),
        _rule("no_cmd_vel_read", ["put", "declare_subscriber"], both, "deny", cmd_vel),
        _rule("no_command_put", ["put", "delete"], ingress, "deny", commands),
        _rule("no_command_query", ["query"], ingress, "deny", _raw_keys(r.command_keys)),
        _rule("no_serving", ["declare_queryable", "reply"], ingress, "deny", EVERYTHING),
    ]
    groups = {"robot": r.robot, "control": r.control, "nodes": r.nodes, "consoles": r.consoles}
    subjects = []
    for gid, names in groups.items():
        for name in names:
            subject: dict[str, Any] = {"id": f"{gid}_{name}", "cert_common_names": [name]}
            if use_usernames:
                subject["usernames"] = [name]
            subjects.append(subject)

    def ids(*gs: str) -> list[str]:
        return [f"{g}_{n}" for g in gs for n in groups[g]]

    policies = [
        {"id": "trusted", "rules": ["everything"], "subjects": ids("robot", "control", "nodes")},
        {"id": "consoles", "rules": ["console_read", "console_receive", "console_put", "console_tokens", "no_serving"],
         "subjects": ids("consoles")},
        {"id": "only_control_drives", "rules": ["no_cmd_vel_put", "no_cmd_vel_read"], "subjects": ids("nodes", "consoles")},
        {"id": "only_consoles_command", "rules": ["no_command_put", "no_command_query"], "subjects": ids("control", "nodes")},
    ]
    policies = [p for p in policies if p["subjects"]]
    used = {s for p in policies for s in p["subjects"]}
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": [s for s in subjects if s["id"] in used], "policies": policies}


def accepts_connections(config: BusConfig) -> bool:
    """A router, or a session with listen endpoints: others connect to it, so it enforces the ACL."""
    return config.mode == "router" or bool(config.listen)


def _abs(path: Path) -> str:
    """An absolute path: the rendered config may be loaded from another directory (rmw_zenohd)."""
    return str(Path(path).expanduser().absolute())


def _readable(path: Path, what: str) -> bytes:
    try:
        return Path(path).expanduser().read_bytes()
    except OSError as exc:
        raise MapgError(f"the {what} {path} cannot be read: {exc.strerror or exc}") from None


def read_password(path: Path) -> str:
    """The first line of a password file; raises MapgError when it is missing or empty."""
    text = _readable(path, "password file (bus.security.auth.password_file)").decode("utf-8", "replace")
    password = text.splitlines()[0].strip() if text.strip() else ""
    if not password:
        raise MapgError(f"the password file {path} is empty: its first line is the password")
    return password


def check_dictionary(path: Path) -> None:
    """Every non-empty line of a usrpwd dictionary is 'user:password'."""
    text = _readable(path, "credentials file (bus.security.auth.dictionary_file)").decode("utf-8", "replace")
    for n, line in enumerate(text.splitlines(), 1):
        if line.strip() and (":" not in line or not line.split(":", 1)[0] or not line.split(":", 1)[1]):
            raise MapgError(f"line {n} of the credentials file {path} is not 'user:password'")


def security_settings(config: BusConfig, secrets: bool = True) -> list[tuple[str, Any]]:
    """(Zenoh key, value) pairs for `config.security`; reads the password file only when `secrets`
    (else the password shows as ********). Raises MapgError on a missing file or a bad certificate."""
    sec = config.security
    tls, auth = sec.tls, sec.auth
    endpoints = [*config.listen, *config.connect_endpoints()]
    if any(ep.partition("/")[0] in TLS_PROTOCOLS for ep in endpoints) and tls.root_ca_certificate is None:
        raise MapgError("a tls/ or quic/ endpoint needs bus.security.tls.root_ca_certificate (the CA to trust), "
                        "and certificate + private_key to listen or for mutual TLS")
    if any(ep.partition("/")[0] in TLS_PROTOCOLS for ep in config.listen) and tls.certificate is None:
        raise MapgError("listening on a tls/ or quic/ endpoint needs bus.security.tls.certificate and private_key")
    out: list[tuple[str, Any]] = []
    if tls.configured:
        t: dict[str, Any] = {"enable_mtls": tls.enable_mtls, "verify_name_on_connect": tls.verify_name_on_connect}
        if tls.root_ca_certificate is not None:
            _readable(tls.root_ca_certificate, "CA certificate (bus.security.tls.root_ca_certificate)")
            t["root_ca_certificate"] = _abs(tls.root_ca_certificate)
        if tls.certificate is not None and tls.private_key is not None:
            cert, key = _abs(tls.certificate), _abs(tls.private_key)
            if tls.check_files:
                from mapg_robot.bus.certs import check_certificate

                check_certificate(Path(cert), Path(key), tls.root_ca_certificate)
            t.update(listen_certificate=cert, listen_private_key=key, connect_certificate=cert, connect_private_key=key)
        out.append(("transport/link/tls", t))
    if auth.user is not None and auth.password_file is not None:
        out.append(("transport/auth/usrpwd/user", auth.user))
        out.append(("transport/auth/usrpwd/password", read_password(auth.password_file) if secrets else SECRET))
    if auth.dictionary_file is not None:
        check_dictionary(auth.dictionary_file)
        out.append(("transport/auth/usrpwd/dictionary_file", _abs(auth.dictionary_file)))
    acl = sec.acl
    if sec.profile == "secure" and not acl.rules:
        if accepts_connections(config):
            out.append(("access_control", secure_acl(sec, use_usernames=auth.dictionary_file is not None)))
    elif acl.enabled or acl.rules:
        doc = acl.model_dump(mode="json", exclude_none=True)
        doc["subjects"] = [{k: v for k, v in subj.items() if v != []} for subj in doc["subjects"]]  # Zenoh refuses []
        out.append(("access_control", doc))
    if sec.profile == "secure":
        out.append(("transport/link/protocols", list(TLS_PROTOCOLS)))
    return out


def uses_credentials(config: BusConfig) -> bool:
    """True when opening the session involves TLS or a password, so a failure may be a refused credential."""
    sec = config.security
    tls_ep = any(ep.partition("/")[0] in TLS_PROTOCOLS for ep in [*config.listen, *config.connect_endpoints()])
    return tls_ep or sec.auth.configured


def refused_sentence(config: BusConfig) -> str:
    """The one sentence for a session whose connection was refused while credentials were in play."""
    target = ", ".join(config.connect_endpoints()) or ", ".join(config.listen)
    causes = []
    if any(ep.partition("/")[0] in TLS_PROTOCOLS for ep in config.connect_endpoints()):
        causes.append("the TLS handshake failed (the other side did not accept our certificate, or its "
                      "certificate is not from our CA, expired, or does not name that host)")
    elif config.security.profile == "secure":
        causes.append("the secure profile speaks TLS only")
    if config.security.auth.user is not None:
        causes.append(f"the user '{config.security.auth.user}' or its password was refused")
    if not causes:
        causes.append("the other side may require TLS or a user and password")
    return (f"could not open a Zenoh session to {target}: nothing answered there, or " + "; or ".join(causes))
