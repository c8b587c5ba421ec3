"""Exception types shared by every service.

Every error the project raises on purpose derives from :class:`BivlaError`, so the CLI can print
it as one line a user can act on instead of a traceback.
"""


class BivlaError(Exception):
    """Base class of every deliberate bivla error."""


class ConfigError(BivlaError):
    """A setting is missing or invalid; the message names the field and the value."""


class DecodeError(BivlaError):
    """Bytes could not be decoded into a message (truncated, wrong version, bad field, ...)."""


class BusError(BivlaError):
    """The Zenoh network could not be opened or used (router down, bad endpoint, ...)."""


class RequestError(BivlaError):
    """Raised by a request handler to refuse a request; the service answers with ``code`` and
    the message (an :class:`~bivla.messages.ErrorReply`, or a refusal in a reply)."""

    def __init__(self, message: str, code: str = "bad_request") -> None:
        super().__init__(message)
        self.code = code


class RemoteError(BivlaError):
    """A queryable answered with an error reply; ``code`` and the message say why."""

    def __init__(self, key: str, code: str, message: str) -> None:
        super().__init__(f"{key}: {code}: {message}")
        self.key = key
        self.code = code
        self.message = message


class NoReplyError(BivlaError):
    """A query got no reply in time (nobody serves the key, or the service is too slow)."""


class PlantFault(BivlaError):
    """The arms under control failed (a bus, a motor, a limit) and were stopped; the control
    loop latches ``fault`` with this message. Raised by an arm pair's ``read_angles`` or
    ``write_currents`` (the simulator never does)."""
