"""The one wire codec: msgpack maps with a schema version, arrays as raw little-endian bytes.

Wire form of every message::

    {"v": SCHEMA_VERSION, "type": "<Message.TYPE>", "data": {<field>: <value>, ...}}

Arrays travel as ``{"dtype": "<f8", "shape": [3, 5], "data": <bytes>}``, enums as their string
value, nested messages as their ``data`` map. Nothing is ever pickled. Any problem with incoming
bytes raises :class:`~bivla.errors.DecodeError` with a message that says what was wrong.
"""

from __future__ import annotations

from typing import Any, Final, TypeVar, overload

import msgpack

from bivla.errors import DecodeError
from bivla.messages import Message
from bivla.messages.fields import InvalidMessageError, dump_fields, load_fields

SCHEMA_VERSION: Final = 1
MAX_PAYLOAD_BYTES: Final = 64 * 1024 * 1024

M = TypeVar("M", bound=Message)


def encode(message: Message) -> bytes:
    """Serialise a message to bytes."""
    if not message.TYPE:
        raise TypeError(f"{type(message).__name__} has no TYPE tag and cannot be sent")
    return msgpack.packb(
        {"v": SCHEMA_VERSION, "type": message.TYPE, "data": dump_fields(message)},
        use_bin_type=True,
    )


@overload
def decode(payload: bytes | bytearray | memoryview, expected: type[M]) -> M: ...
@overload
def decode(payload: bytes | bytearray | memoryview, expected: None = None) -> Message: ...


def decode(
    payload: bytes | bytearray | memoryview, expected: type[Message] | None = None
) -> Message:
    """Deserialise bytes into a message, of type ``expected`` when given.

    Raises:
        DecodeError: the bytes are not msgpack, are truncated, carry another schema version or
            message type, or a field has the wrong kind, dtype, shape, or a NaN.
    """
    envelope = _unpack(payload)
    tag = envelope["type"]
    cls = Message.registry.get(tag) if isinstance(tag, str) else None
    if cls is None:
        raise DecodeError(f"unknown message type {tag!r}")
    if expected is not None and cls is not expected:
        raise DecodeError(f"expected a {expected.TYPE!r} message, got {tag!r}")
    try:
        return load_fields(cls, envelope["data"], cls.__name__)
    except InvalidMessageError as exc:
        raise DecodeError(f"invalid {tag!r} message: {exc}") from None


def _unpack(payload: bytes | bytearray | memoryview) -> dict[str, Any]:
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise DecodeError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    try:
        envelope = msgpack.unpackb(bytes(payload), raw=False, strict_map_key=True)
    except UnicodeDecodeError as exc:
        raise DecodeError(
            f"a string in the message is not valid UTF-8 ({exc.reason} at byte {exc.start})"
        ) from None
    except msgpack.ExtraData:
        raise DecodeError(f"not a bivla message ({len(payload)} bytes): trailing bytes") from None
    except (ValueError, msgpack.UnpackException) as exc:
        # msgpack reports truncation as ValueError("Unpack failed: incomplete input").
        raise DecodeError(f"not a msgpack message ({len(payload)} bytes): {exc}") from None
    if not isinstance(envelope, dict) or not {"v", "type", "data"} <= set(envelope):
        raise DecodeError("not a bivla message: expected a map with 'v', 'type' and 'data'")
    version = envelope["v"]
    if version != SCHEMA_VERSION:
        raise DecodeError(
            f"schema version {version!r} is not supported (this build speaks {SCHEMA_VERSION})"
        )
    return envelope
