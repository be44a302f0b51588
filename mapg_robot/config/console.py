"""`console` section: the operator consoles (web page and terminal).

The bus names the consoles use are not repeated here: they come from the sections of the nodes
that serve them (`mapping_node`: map, pose, scene graph; `grounding_node`: command, results,
goals, stop; `planner_node`: path, trajectory; `control_node`: follower state).
"""

from __future__ import annotations

import ipaddress
import re
from pathlib import Path
from typing import Optional
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

_LOOPBACK = ("127.0.0.1", "localhost", "::1")
_NAME = re.compile(r"^(?=.{1,253}$)[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?(\.[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?)*$")


class ConsoleConfig(BaseModel):
    """Operator console settings: where the web page listens, who may use it, and timeouts.

    Off-localhost access needs `token` or `password_hash` (either works when both are set). With a
    token the page is opened as `https://host:port/?token=...` (the token then lives in a cookie);
    with a password the page asks for it on /login and keeps a session cookie. Only the salted
    scrypt hash of the password is stored (`mapg console --hash-password` prints it). `tls_cert` +
    `tls_key` (PEM files) switch on HTTPS, which browsers also need for the microphone on any host
    other than localhost (and which keeps the password and the cookies off the wire).
    """

    model_config = ConfigDict(extra="forbid")

    host: str = Field("127.0.0.1", description="Interface the web console binds (anything but loopback needs a token)")
    port: int = Field(8080, ge=0, le=65535, description="TCP port of the web console (0 = any free port)")
    token: Optional[str] = Field(None, min_length=8,
                                 description="Shared secret for the page and websocket (?token=, cookie or "
                                             "Authorization: Bearer); required off localhost")
    password_hash: Optional[str] = Field(None, description="scrypt hash of the console password (from `mapg console "
                                         "--hash-password`); the page then asks for the password on /login")
    session_ttl_s: float = Field(43200.0, gt=0, le=7 * 86400,
                                 description="A login lasts this long (s); the session cookie expires with it")
    login_max_failures: int = Field(5, ge=1, le=100,
                                    description="Wrong passwords from one address before it is locked out")
    login_lockout_s: float = Field(60.0, gt=0, le=3600, description="How long a lockout lasts (s)")
    login_fail_delay_s: float = Field(1.0, ge=0, le=10, description="Every wrong password waits this long (s) "
                                      "before its answer")
    login_account_max_failures: int = Field(20, ge=1, le=1000,
                                            description="Wrong passwords from all addresses together before the "
                                                        "password login is locked out for everyone")
    allowed_hosts: list[str] = Field(default_factory=list,
                                     description="Host names the console answers to besides localhost, 127.0.0.1, "
                                                 "[::1] and `host` (name or name:port, e.g. robot.lan or "
                                                 "localhost:9000 for an SSH tunnel); other Host headers get 421")
    tls_cert: Optional[Path] = Field(None, description="PEM certificate chain; with tls_key the console serves HTTPS")
    tls_key: Optional[Path] = Field(None, description="PEM private key of tls_cert")
    stop_on_disconnect: bool = Field(True, description="Publish stop when a browser disconnects while the robot moves")
    command_timeout_s: float = Field(12.0, gt=0, le=120,
                                     description="Wait this long for the grounding node's reply (s); should exceed "
                                                 "grounding_node.query_timeout_s")
    min_speech_confidence: float = Field(0.6, ge=0, le=1,
                                         description="Recognitions below this ask the operator to confirm first")
    max_utterance_s: float = Field(15.0, gt=0, le=120, description="Push-to-talk audio beyond this is cut off (s)")
    pose_hz: float = Field(10.0, gt=0, le=60, description="Robot pose updates sent to each browser (Hz)")
    teleop_linear_mps: float = Field(0.25, gt=0, le=2, description="Teleop speed at full key / joystick (m/s); "
                                     "the control node clamps to control_node.teleop_max_linear_mps again")
    teleop_angular_rps: float = Field(0.6, gt=0, le=5, description="Teleop turn rate at full key / joystick (rad/s)")
    teleop_hz: float = Field(10.0, ge=2, le=50, description="Teleop intents repeated this often while held (Hz); "
                             "must beat control_node.teleop_deadman_s")
    teleop_key_hold_s: float = Field(0.6, gt=0, le=2, description="Terminal teleop: a key press drives this long "
                                     "(terminals report no key release; auto-repeat extends it)")
    link_ping_s: float = Field(0.25, gt=0, le=10, description="Ping the grounding node this often (s): is the robot "
                               "side reachable, and the clock offset to it for the commands' age (console/link.py)")
    link_fresh_s: float = Field(0.6, gt=0, le=30, description="A ping answered within this long (s) means reachable; "
                                "older, a command first pings once more (up to link_wait_s) and is not sent "
                                "without an answer")
    link_wait_s: float = Field(1.0, gt=0, le=30, description="How long a command waits for that ping's answer (s)")
    status_pattern: str = Field("mapg/*/status/**",
                                description="Key pattern of the nodes' diagnostic_msgs/DiagnosticArray status topics")

    @field_validator("password_hash")
    @classmethod
    def _hash(cls, v: Optional[str]) -> Optional[str]:
        if v is not None:
            from mapg_robot.console.password import parse_hash

            parse_hash(v)  # ValueError: one sentence, reported with the key
        return v

    @field_validator("allowed_hosts")
    @classmethod
    def _hosts(cls, v: list[str]) -> list[str]:
        return [host_entry(h) for h in v]

    @model_validator(mode="after")
    def _access(self) -> "ConsoleConfig":
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError("console.tls_cert and console.tls_key must be given together")
        return self

    @property
    def protected(self) -> bool:
        """True when the console asks for a token or a password."""
        return self.token is not None or self.password_hash is not None

    @property
    def loopback_only(self) -> bool:
        """True when the web console binds a loopback interface only."""
        return self.host in _LOOPBACK


def host_entry(entry: str) -> str:
    """`entry` (of allowed_hosts, or a Host header) normalised: lower case, IPv6 in brackets; else ValueError."""
    text = str(entry).strip().lower().rstrip(".")
    try:
        parts = urlsplit("//" + text)
        name, port = parts.hostname or "", parts.port
        ok = bool(name) and parts.netloc == text and not (parts.path or parts.query or parts.fragment)
    except ValueError:
        name, port, ok = "", None, False
    try:
        ip = ipaddress.ip_address(name)
        ok = ok and (ip.version == 4 or text.startswith("["))
        name = f"[{name}]" if ip.version == 6 else name
    except ValueError:
        ok = ok and _NAME.match(name) is not None
    if not ok or "@" in text:
        raise ValueError(f"{entry!r} is not a host name, IP address or host:port (e.g. robot.lan, 10.0.0.5:8080, "
                         "[fd00::5])")
    return name if port is None else f"{name}:{port}"
