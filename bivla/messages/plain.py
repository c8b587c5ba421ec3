"""Messages as plain JSON-able data, for ``bivla echo`` and logs."""

from __future__ import annotations

import enum
from typing import Any

import numpy as np

from bivla.messages.base import Message
from bivla.messages.fields import fields_of


def to_plain(message: Message, max_values: int | None = None) -> dict[str, Any]:
    """A JSON-able dict of a message's fields.

    Arrays become ``{"dtype", "shape", "values"}`` (values rounded to 6 significant digits and
    cut to ``max_values`` numbers when given); bytes become ``{"bytes": length}``.
    """
    return {f.name: _plain(getattr(message, f.name), max_values) for f in fields_of(type(message))}


def _plain(value: Any, max_values: int | None) -> Any:
    if isinstance(value, Message):
        return to_plain(value, max_values)
    if isinstance(value, np.ndarray):
        flat = value.reshape(-1)
        shown = flat if max_values is None else flat[:max_values]
        values = [float(f"{v:.6g}") if value.dtype.kind == "f" else int(v) for v in shown]
        result: dict[str, Any] = {"dtype": value.dtype.name, "shape": list(value.shape)}
        result["values"] = values if len(shown) == len(flat) else [*values, "..."]
        return result
    if isinstance(value, bytes):
        return {"bytes": len(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dict):
        return {k: _plain(v, max_values) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v, max_values) for v in value]
    return value
