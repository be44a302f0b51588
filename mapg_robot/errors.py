"""Exception types. Libraries raise these; only the CLI prints them and picks the exit code."""


class MapgError(Exception):
    """Base class: the message is one clear sentence meant for the operator."""


class ConfigError(MapgError):
    """An invalid or unreadable configuration value."""


class LogError(MapgError):
    """A log file that cannot be read, or only partly."""


class TruncatedLogError(LogError):
    """A log whose tail is corrupt or missing; what could be salvaged was salvaged."""

    def __init__(self, message: str, offset: int, recovered: int):
        super().__init__(message)
        self.offset = offset
        self.recovered = recovered


class MessageTypeError(MapgError):
    """A message type that is not known to the typestore."""


class CalibrationError(MapgError):
    """A missing or invalid calibration file or frame."""
