"""`console` section: the operator consoles (web page and terminal).

The bus names the consoles use are not repeated here: they come from the sections of the nodes
that serve them (`mapping_node`: map, pose, scene graph; `grounding_node`: command, results,
goals, stop; `planner_node`: path, trajectory; `control_node`: follower state).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from pydantic import BaseModel, ConfigDict, Field, model_validator

_LOOPBACK = ("127.0.0.1", "localhost", "::1")


class ConsoleConfig(BaseModel):
    """Operator console settings: where the web page listens, who may use it, and timeouts.

    Off-localhost access needs `token`; the page is opened as `https://host:port/?token=...`
    (the token then lives in a cookie). `tls_cert` + `tls_key` (PEM files) switch on HTTPS,
    which browsers also need for the microphone on any host other than localhost.
    """

    model_config = ConfigDict(extra="forbid")

    host: str = Field("127.0.0.1", description="Interface the web console binds (anything but loopback needs a token)")
    port: int = Field(8080, ge=0, le=65535, description="TCP port of the web console (0 = any free port)")
    token: Optional[str] = Field(None, min_length=8,
                                 description="Shared secret for the page and websocket (?token=, cookie or "
                                             "Authorization: Bearer); required off localhost")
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
    status_pattern: str = Field("mapg/*/status/**",
                                description="Key pattern of the nodes' diagnostic_msgs/DiagnosticArray status topics")

    @model_validator(mode="after")
    def _access(self) -> "ConsoleConfig":
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError("console.tls_cert and console.tls_key must be given together")
        return self

    @property
    def loopback_only(self) -> bool:
        """True when the web console binds a loopback interface only."""
        return self.host in _LOOPBACK
