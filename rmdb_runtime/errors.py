"""Exceptions shared across the runtime; each message names the file, key or line at fault."""


class RmdbError(Exception):
    """Base class for errors the runtime reports to users."""


class DescriptionError(RmdbError):
    """The robot description (or a pose file) is malformed."""


class ConfigError(RmdbError):
    """The configuration is malformed; the message names the file and key."""


class DriverError(RmdbError):
    """A hardware driver failed to open, write or read."""


class GestureError(RmdbError):
    """A gesture is unknown or was given bad parameters."""


class HoldError(GestureError):
    """Motion refused: the executor holds after an operator stop (or a driver fault) until
    an operator resumes it; rules cannot lift such a hold."""


class DriverFaultError(GestureError):
    """Motion refused: the driver is faulted and the executor holds until it reconnects."""


class MocapError(RmdbError):
    """A motion-capture file is malformed; the message names the file and, where known, the line."""

    def __init__(self, path, message: str, line: int | None = None):
        where = f"{path}:{line}" if line is not None else f"{path}"
        super().__init__(f"{where}: {message}")
        self.path = str(path)
        self.line = line
