"""Bus security (`bus.security`): Zenoh's own TLS / mTLS, user/password authentication and access control.

Everything here is rendered into the Zenoh session config (`mapg_robot/bus/zsecurity.py`) and enforced
by Zenoh itself, key names as in zenoh 1.10:

- `tls` -> `transport/link/tls/{root_ca_certificate, listen_certificate, listen_private_key,
  connect_certificate, connect_private_key, enable_mtls, verify_name_on_connect}`;
- `auth` -> `transport/auth/usrpwd/{user, password, dictionary_file}`: the password comes from
  `password_file` when the session opens, so no config dump holds it;
- `acl` -> `access_control/{enabled, default_permission, rules, subjects, policies}`.

`profile: secure` is the site default: mTLS required on every endpoint, multicast scouting off unless
set, and on every session that accepts connections (a router, or a peer with `listen`) an ACL that
lets only the control roles put cmd_vel, only the console roles put commands and query the command
key (consoles also put stops, cancels and their teleop intent), and lets an unknown subject do nothing (default deny). `roles` says which certificate common
names (and, with `auth.dictionary_file`, user names) hold each role.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

AclMessage = Literal["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                     "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]
AclFlow = Literal["ingress", "egress"]
LinkProtocol = Literal["tcp", "udp", "tls", "quic", "serial", "unixpipe", "unixsock-stream", "vsock", "ws"]
ALL_MESSAGES: tuple[str, ...] = AclMessage.__args__  # type: ignore[attr-defined]
_ID = r"^[A-Za-z0-9_\-]+$"
_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")
_KEY_EXPR = re.compile(r"^(?:\*\*|\*|\$\*|[^/*$?#\s]+|[^/*$?#\s]*\$\*[^/*$?#\s]*)(?:/(?:\*\*|\*|[^/*$?#\s]+))*$")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class BusTls(_Strict):
    """TLS on `tls/` and `quic/` endpoints; with `enable_mtls` both sides show a certificate of the CA."""

    root_ca_certificate: Path | None = Field(None, description="PEM of the site's CA: the only issuer trusted")
    certificate: Path | None = Field(None, description="PEM certificate of this process (its common name is its "
                                     "role for the ACL); used to listen and to connect")
    private_key: Path | None = Field(None, description="PEM private key of `certificate` (keep it mode 0600)")
    enable_mtls: bool = Field(True, description="Ask the other side for a certificate of the CA too (mutual TLS)")
    verify_name_on_connect: bool = Field(True, description="Check the listener's certificate names the host "
                                         "connected to (subjectAltName)")
    check_files: bool = Field(True, description="Before opening, check the certificate is valid now, from the CA "
                              "and matches the key, so a bad one is one sentence here rather than a refused handshake")

    @model_validator(mode="after")
    def _pairs(self) -> BusTls:
        if (self.certificate is None) != (self.private_key is None):
            raise ValueError("bus.security.tls needs both certificate and private_key, or neither")
        if self.enable_mtls and self.certificate is not None and self.root_ca_certificate is None:
            raise ValueError("bus.security.tls.enable_mtls needs root_ca_certificate (the CA both sides trust)")
        return self

    @property
    def configured(self) -> bool:
        return any(p is not None for p in (self.root_ca_certificate, self.certificate))


class BusAuth(_Strict):
    """Zenoh user/password authentication (`transport/auth/usrpwd`)."""

    user: str | None = Field(None, description="User name this process authenticates as (with password_file)")
    password_file: Path | None = Field(None, description="File whose first line is this user's password; read when "
                                       "the session opens, never stored in the config")
    dictionary_file: Path | None = Field(None, description="Listening side: a file of 'user:password' lines; "
                                         "a connecting session must authenticate as one of them")

    @field_validator("user")
    @classmethod
    def _user(cls, v: str | None) -> str | None:
        if v is not None and not _NAME.match(v):
            raise ValueError(f"bus.security.auth.user {v!r} is not a plain name (letters, digits, '.', '-', '_')")
        return v

    @model_validator(mode="after")
    def _both(self) -> BusAuth:
        if (self.user is None) != (self.password_file is None):
            raise ValueError("bus.security.auth needs both user and password_file, or neither")
        return self

    @property
    def configured(self) -> bool:
        return self.user is not None or self.dictionary_file is not None


class AclRule(_Strict):
    """Zenoh `access_control.rules[]`: which messages on which key expressions, in which flows."""

    id: str = Field(pattern=_ID)
    messages: list[AclMessage] = Field(min_length=1)
    flows: list[AclFlow] = Field(default_factory=lambda: ["ingress", "egress"], min_length=1)
    permission: Literal["allow", "deny"]
    key_exprs: list[str] = Field(min_length=1, description="Zenoh key expressions, e.g. '*/cmd_vel/**'")

    @field_validator("key_exprs")
    @classmethod
    def _keys(cls, v: list[str]) -> list[str]:
        for k in v:
            if not _KEY_EXPR.match(k):
                raise ValueError(f"{k!r} is not a Zenoh key expression (chunks split by '/', '*' and '**' wildcards, "
                                 "no leading or trailing '/')")
        return v


class AclSubject(_Strict):
    """Zenoh `access_control.subjects[]`: a remote side, by any combination of these (all must match)."""

    id: str = Field(pattern=_ID)
    cert_common_names: list[str] = Field(default_factory=list)
    usernames: list[str] = Field(default_factory=list)
    interfaces: list[str] = Field(default_factory=list, description="Network interfaces, e.g. lo or eth0")
    link_protocols: list[LinkProtocol] = Field(default_factory=list)

    @model_validator(mode="after")
    def _something(self) -> AclSubject:
        if not (self.cert_common_names or self.usernames or self.interfaces or self.link_protocols):
            raise ValueError(f"bus.security.acl subject {self.id!r} names no cert_common_names, usernames, "
                             "interfaces or link_protocols")
        return self


class AclPolicy(_Strict):
    """Zenoh `access_control.policies[]`: rules applied to subjects."""

    id: str | None = Field(None, pattern=_ID)
    rules: list[str] = Field(min_length=1)
    subjects: list[str] = Field(min_length=1)


class BusAcl(_Strict):
    """Zenoh access control, written out as-is (`profile: secure` generates one when `rules` is empty)."""

    enabled: bool = False
    default_permission: Literal["allow", "deny"] = "deny"
    rules: list[AclRule] = Field(default_factory=list)
    subjects: list[AclSubject] = Field(default_factory=list)
    policies: list[AclPolicy] = Field(default_factory=list)

    @model_validator(mode="after")
    def _references(self) -> BusAcl:
        for kind, items in (("rule", self.rules), ("subject", self.subjects)):
            ids = [i.id for i in items]
            dup = sorted({i for i in ids if ids.count(i) > 1})
            if dup:
                raise ValueError(f"bus.security.acl has the {kind} id {dup[0]!r} twice")
        rules, subjects = {r.id for r in self.rules}, {s.id for s in self.subjects}
        for p in self.policies:
            for r in p.rules:
                if r not in rules:
                    raise ValueError(f"bus.security.acl policy names the rule {r!r}, which is not in acl.rules")
            for s in p.subjects:
                if s not in subjects:
                    raise ValueError(f"bus.security.acl policy names the subject {s!r}, which is not in acl.subjects")
        return self


class SecureRoles(_Strict):
    """Who holds each role under `profile: secure` (certificate common names = user names)."""

    robot: list[str] = Field(default_factory=lambda: ["robot"], description="The robot's router, base and "
                             "simulator: may do everything but put commands; the only readers of cmd_vel with control")
    control: list[str] = Field(default_factory=lambda: ["control"], description="May put cmd_vel")
    nodes: list[str] = Field(default_factory=lambda: ["node"], description="Mapping, grounding, planner: anything "
                             "but cmd_vel and commands")
    consoles: list[str] = Field(default_factory=lambda: ["console"], description="May put commands, stop, cancel and "
                                "teleop intents, query the command key and read everything but cmd_vel")
    cmd_vel_topics: list[str] = Field(default_factory=lambda: ["/cmd_vel"], description="Only `control` puts these")
    command_topics: list[str] = Field(default_factory=lambda: ["/mapg/command"], description="Only `consoles` put these")
    command_keys: list[str] = Field(default_factory=lambda: ["mapg/command"],
                                    description="Raw command queryables: only `consoles` query them")
    stop_topics: list[str] = Field(default_factory=lambda: ["/mapg/stop", "/mapg/cancel"],
                                   description="Consoles may put these besides commands (every authenticated role may)")
    teleop_topics: list[str] = Field(default_factory=lambda: ["/mapg/teleop"],
                                     description="Consoles may put these too: their teleop intent "
                                     "(control_node.teleop_topic), which only the control node turns into cmd_vel, "
                                     "through its collision monitor, clamp and deadman")

    @field_validator("robot", "control", "nodes", "consoles")
    @classmethod
    def _names(cls, v: list[str]) -> list[str]:
        for name in v:
            if not _NAME.match(name):
                raise ValueError(f"the role name {name!r} is not a plain certificate common name or user name")
        return v

    @field_validator("command_keys")
    @classmethod
    def _raw(cls, v: list[str]) -> list[str]:
        for k in v:
            if not k.startswith("mapg/") or not _KEY_EXPR.match(k):
                raise ValueError(f"the command key {k!r} is not a key under mapg/ like mapg/command")
        return v


class BusSecurity(_Strict):
    """`bus.security`: `profile: open` (no checks: loopback tests, one machine) or `secure` (the site)."""

    profile: Literal["open", "secure"] = Field("open", description="open: only what tls/auth/acl say; secure: "
                                               "mTLS on every endpoint and the role ACL on listening sessions")
    tls: BusTls = Field(default_factory=BusTls)
    auth: BusAuth = Field(default_factory=BusAuth)
    acl: BusAcl = Field(default_factory=BusAcl)
    roles: SecureRoles = Field(default_factory=SecureRoles)

    @model_validator(mode="after")
    def _secure(self) -> BusSecurity:
        if self.profile != "secure":
            return self
        missing = [n for n in ("root_ca_certificate", "certificate", "private_key") if getattr(self.tls, n) is None]
        if missing:
            raise ValueError(f"bus.security.profile 'secure' needs tls.{', tls.'.join(missing)} "
                             "(make them with `mapg bus gen-certs DIR`)")
        if not self.tls.enable_mtls:
            raise ValueError("bus.security.profile 'secure' needs tls.enable_mtls: true (every side shows a certificate)")
        return self
