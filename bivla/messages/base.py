"""The base of every wire message and the registry the codec decodes by."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Self, TypeVar, dataclass_transform

from bivla.messages.fields import check_fields, fields_of

_T = TypeVar("_T")


@dataclass_transform(frozen_default=True, kw_only_default=True)
def message(cls: type[_T]) -> type[_T]:
    """Decorator for message classes: a frozen, keyword-only dataclass that keeps
    :class:`Message`'s array-aware equality."""
    return dataclass(frozen=True, kw_only=True, eq=False)(cls)


class Message:
    """Base class of wire messages.

    Subclasses are decorated with :func:`message` and set a unique ``TYPE`` tag.
    Every field is validated (and arrays cast to their declared dtype) on construction, so a
    message that exists is a valid message, whether it was built in code or decoded from bytes.
    """

    TYPE: ClassVar[str] = ""
    registry: ClassVar[dict[str, type[Message]]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        tag = cls.__dict__.get("TYPE")
        if not tag:
            return
        if tag in Message.registry:
            raise TypeError(f"message type tag {tag!r} is used by two classes")
        Message.registry[tag] = cls

    def __post_init__(self) -> None:
        check_fields(self)

    def replace(self, **changes: Any) -> Self:
        """A copy with some fields changed (validated like any construction)."""
        values = {f.name: getattr(self, f.name) for f in fields_of(type(self))}
        values.update(changes)
        return type(self)(**values)

    def __eq__(self, other: object) -> bool:
        # Arrays compare element-wise, so the dataclass __eq__ cannot be used.
        if type(other) is not type(self):
            return NotImplemented
        return all(
            _same(getattr(self, f.name), getattr(other, f.name)) for f in fields_of(type(self))
        )

    __hash__ = None  # type: ignore[assignment]


def _same(a: Any, b: Any) -> bool:
    import numpy as np

    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and bool(np.array_equal(a, b))
        )
    return bool(a == b)
