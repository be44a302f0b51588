"""Exception types. Libraries raise these; only the CLI prints them and picks the exit code."""


class MapgError(Exception):
    """Base class: the message is one clear sentence meant for the operator."""


class ConfigError(MapgError):
    """An invalid or unreadable configuration value."""


class LogError(MapgError):
    """A log file that cannot be read, or only partly."""


class TruncatedLogError(LogError):
    """A log whose tail is corrupt or missing; what could be salvaged was salvaged."""

    def __init__(self, message: str, offset: int, recovered: int, warnings: list[str] | None = None,
                 lost: dict[str, int] | None = None):
        super().__init__(message)
        self.offset = offset
        self.recovered = recovered
        self.warnings = list(warnings or [])  # per topic: "no /tf_static: ...", "/odom: 12 of 900 messages lost"
        self.lost = dict(lost or {})  # topic -> messages lost, where the log's summary says how many it had


class MessageTypeError(MapgError):
    """A message type that is not known to the typestore."""


class CalibrationError(MapgError):
    """A missing or invalid calibration file or frame."""
