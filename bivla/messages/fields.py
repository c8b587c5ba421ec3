"""Typed fields of wire messages: what each annotation accepts and how it travels.

A message field is declared with an ordinary annotation. The supported kinds are ``bool``,
``int``, ``float`` (always finite), ``str``, ``bytes``, a ``StrEnum``, a nested
:class:`~bivla.messages.base.Message`, ``list[str]``, ``dict[str, str | int | float | bool]``,
``X | None`` of any of these, and numpy arrays declared as
``Annotated[np.ndarray, ArraySpec(dtype, shape, bounds)]``. Each kind is compiled once per class
into a :class:`Field` that checks a Python value and converts it to and from its msgpack form.

Every kind has a size bound, checked on construction (so on decode too): a ``str`` at most
:data:`MAX_TEXT` characters, ``bytes`` at most :data:`MAX_BYTES`, a list or dict at most
:data:`MAX_ITEMS` entries, an array's free dimensions at most its ``bounds`` (and its values at
most ``max_abs`` in magnitude when given).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Annotated, Any, Final, Union

import numpy as np

from bivla.errors import BivlaError


class InvalidMessageError(BivlaError, ValueError):
    """A message field holds a value of the wrong kind, dtype, shape, size or range."""


MAX_TEXT: Final = 65_536
"""Most characters of any ``str`` field (ids, texts, reasons)."""
MAX_BYTES: Final = 4096 * 4096 * 3
"""Most bytes of any ``bytes`` field (a raw 4096 x 4096 RGB frame)."""
MAX_ITEMS: Final = 65_536
"""Most items of a ``list[str]`` and entries of a ``dict`` field."""


@dataclass(frozen=True)
class ArraySpec:
    """Declares a numpy array field.

    Attributes:
        dtype: numpy dtype name (``"float64"``, ``"float32"``, ``"uint8"``); values are cast to it
            only when that cast is lossless for their kind (ints -> floats is fine, floats ->
            ints is not).
        shape: expected shape; ``None`` for a dimension of any length up to its bound.
        bounds: the largest length of each ``None`` dimension, in order (one per ``None``).
        finite: reject NaN and infinities (float dtypes only).
        max_abs: reject values larger than this in magnitude (``None``: no limit).
    """

    dtype: str
    shape: tuple[int | None, ...]
    bounds: tuple[int, ...] = ()
    finite: bool = True
    max_abs: float | None = None

    def __post_init__(self) -> None:
        if len(self.bounds) != self.shape.count(None):
            raise TypeError(f"ArraySpec{self.shape}: one bound per free dimension, {self.bounds}")

    def describe(self) -> str:
        dims = ", ".join("N" if d is None else str(d) for d in self.shape)
        return f"{self.dtype}[{dims}]"


Scalar = str | int | float | bool


@dataclass(frozen=True)
class Field:
    """One compiled message field.

    ``check`` validates and normalises a Python value (run on every construction, so decoding
    validates too); ``dump`` turns it into msgpack-native data; ``load`` turns msgpack-native data
    back into something ``check`` accepts. ``describe`` names the kind for docs and errors.
    """

    name: str
    check: Callable[[Any, str], Any]
    dump: Callable[[Any], Any]
    load: Callable[[Any, str], Any]
    describe: str
    required: bool


def _fail(path: str, expected: str, value: Any) -> typing.NoReturn:
    shown = repr(value)
    if len(shown) > 60:
        shown = shown[:57] + "..."
    raise InvalidMessageError(f"{path}: expected {expected}, got {type(value).__name__} {shown}")


def _check_bool(value: Any, path: str) -> bool:
    if not isinstance(value, bool | np.bool_):
        _fail(path, "bool", value)
    return bool(value)


_INT_MIN, _INT_MAX = -(2**63), 2**64 - 1  # what msgpack can carry


def _check_int(value: Any, path: str) -> int:
    if type(value) is int and _INT_MIN <= value <= _INT_MAX:  # the common case, fast
        return value
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        _fail(path, "int", value)
    if not _INT_MIN <= value <= _INT_MAX:
        raise InvalidMessageError(f"{path}: integer {value} does not fit in 64 bits")
    return int(value)


def _check_float(value: Any, path: str) -> float:
    if type(value) is float and math.isfinite(value):  # the common case, fast
        return value
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        _fail(path, "float", value)
    result = float(value)
    if not math.isfinite(result):
        raise InvalidMessageError(f"{path}: expected a finite float, got {result}")
    return result


def _check_str(value: Any, path: str) -> str:
    if not isinstance(value, str):
        _fail(path, "str", value)
    if len(value) > MAX_TEXT:
        raise InvalidMessageError(f"{path}: {len(value)} characters, at most {MAX_TEXT}")
    return value


def _check_bytes(value: Any, path: str) -> bytes:
    if not isinstance(value, bytes | bytearray | memoryview):
        _fail(path, "bytes", value)
    if len(value) > MAX_BYTES:
        raise InvalidMessageError(f"{path}: {len(value)} bytes, at most {MAX_BYTES}")
    return bytes(value)


def fit_text(text: str, limit: int = MAX_TEXT) -> str:
    """``text`` cut to at most ``limit`` characters (ending in ``...`` when cut), so a text from
    elsewhere (a peer's error, an exception) always fits a ``str`` field."""
    return text if len(text) <= limit else text[: max(0, limit - 3)] + "..."


def _check_items(value: Any, path: str) -> None:
    if len(value) > MAX_ITEMS:
        raise InvalidMessageError(f"{path}: {len(value)} entries, at most {MAX_ITEMS}")


def _identity(value: Any) -> Any:
    return value


def _pass(raw: Any, path: str) -> Any:
    """Wire -> Python for kinds msgpack already gives as Python values; checked on construction."""
    return raw


def _primitive(kind: type) -> Field:
    checks: dict[type, Callable[[Any, str], Any]] = {
        bool: _check_bool,
        int: _check_int,
        float: _check_float,
        str: _check_str,
        bytes: _check_bytes,
    }
    return Field("", checks[kind], _identity, _pass, kind.__name__, True)


def _enum_field(kind: type[enum.StrEnum]) -> Field:
    allowed = ", ".join(m.value for m in kind)

    def check(value: Any, path: str) -> enum.StrEnum:
        if type(value) is kind:
            return value
        try:
            return kind(value)
        except ValueError:
            raise InvalidMessageError(f"{path}: expected one of {allowed}, got {value!r}") from None

    return Field("", check, lambda v: v.value, _pass, f"{kind.__name__}({allowed})", True)


def _array_field(spec: ArraySpec) -> Field:
    dtype = np.dtype(spec.dtype)

    exact_shape = spec.shape if None not in spec.shape else None
    check_finite = spec.finite and dtype.kind == "f"

    def check(value: Any, path: str) -> np.ndarray:
        array = value if type(value) is np.ndarray else np.asarray(value)
        if array.dtype != dtype:
            if not np.can_cast(array.dtype, dtype, casting="same_kind"):
                raise InvalidMessageError(
                    f"{path}: expected dtype {dtype.name}, got {array.dtype.name}"
                )
            array = array.astype(dtype)
        if array.shape != exact_shape:
            _check_shape(array, spec, path)
        if check_finite and not np.isfinite(array).all():
            raise InvalidMessageError(f"{path}: NaN or infinite values are not allowed")
        if spec.max_abs is not None and array.size and np.abs(array).max() > spec.max_abs:
            raise InvalidMessageError(
                f"{path}: values must be at most {spec.max_abs:g} in magnitude, "
                f"got {float(np.abs(array).max()):g}"
            )
        return array

    def dump(array: np.ndarray) -> dict[str, Any]:
        little = array.astype(dtype.newbyteorder("<"), copy=False)
        return {"dtype": little.dtype.str, "shape": list(array.shape), "data": little.tobytes()}

    def load(raw: Any, path: str) -> np.ndarray:
        # On the wire the dtype must be exactly the declared one (any byte order): a sender
        # that means something else should not be silently cast.
        array = _array_from_wire(raw, path)
        if array.dtype.newbyteorder("=") != dtype.newbyteorder("="):
            raise InvalidMessageError(
                f"{path}: expected dtype {dtype.name}, got {array.dtype.name}"
            )
        return array

    return Field("", check, dump, load, spec.describe(), True)


def _check_shape(array: np.ndarray, spec: ArraySpec, path: str) -> None:
    shape_ok = array.ndim == len(spec.shape) and all(
        want is None or want == got for want, got in zip(spec.shape, array.shape, strict=False)
    )
    if not shape_ok:
        raise InvalidMessageError(
            f"{path}: expected shape {spec.describe()}, got {tuple(array.shape)}"
        )
    free = [got for want, got in zip(spec.shape, array.shape, strict=True) if want is None]
    for got, bound in zip(free, spec.bounds, strict=True):
        if got > bound:
            raise InvalidMessageError(
                f"{path}: shape {tuple(array.shape)} exceeds the bounds {spec.bounds} of its "
                f"free dimensions ({spec.describe()})"
            )


_ARRAY_KEYS = frozenset({"dtype", "shape", "data"})


def _array_from_wire(raw: Any, path: str) -> np.ndarray:
    if not isinstance(raw, dict) or raw.keys() != _ARRAY_KEYS:
        raise InvalidMessageError(f"{path}: expected an array map with dtype, shape and data")
    try:
        dtype = np.dtype(raw["dtype"])
        shape = tuple(map(int, raw["shape"]))
    except (TypeError, ValueError) as exc:
        raise InvalidMessageError(f"{path}: bad array header: {exc}") from None
    if dtype.hasobject or dtype.kind not in "biuf":
        raise InvalidMessageError(f"{path}: unsupported array dtype {dtype.str}")
    data = raw["data"]
    expected = dtype.itemsize * math.prod(shape)
    if not isinstance(data, bytes) or len(data) != expected or min(shape, default=0) < 0:
        got = len(data) if isinstance(data, bytes) else type(data).__name__
        raise InvalidMessageError(
            f"{path}: array data has {got} bytes, shape {shape} of {dtype.str} needs {expected}"
        )
    return np.frombuffer(data, dtype=dtype).reshape(shape)


def _optional(inner: Field) -> Field:
    def check(value: Any, path: str) -> Any:
        return None if value is None else inner.check(value, path)

    def dump(value: Any) -> Any:
        return None if value is None else inner.dump(value)

    def load(raw: Any, path: str) -> Any:
        return None if raw is None else inner.load(raw, path)

    return Field("", check, dump, load, f"{inner.describe} | None", False)


def _list_of_str() -> Field:
    def check(value: Any, path: str) -> list[str]:
        if not isinstance(value, list | tuple):
            _fail(path, "list[str]", value)
        _check_items(value, path)
        return [_check_str(item, f"{path}[{i}]") for i, item in enumerate(value)]

    return Field("", check, list, _pass, "list[str]", True)


def _scalar_dict() -> Field:
    def check(value: Any, path: str) -> dict[str, Scalar]:
        if not isinstance(value, dict):
            _fail(path, "dict[str, scalar]", value)
        _check_items(value, path)
        result: dict[str, Scalar] = {}
        for key, item in value.items():
            _check_str(key, f"{path} key")
            if isinstance(item, float) and not math.isfinite(item):
                raise InvalidMessageError(f"{path}[{key!r}]: expected a finite float, got {item}")
            if not isinstance(item, str | int | float | bool):
                _fail(f"{path}[{key!r}]", "str, int, float or bool", item)
            if isinstance(item, str):
                _check_str(item, f"{path}[{key!r}]")
            if isinstance(item, int) and not isinstance(item, bool):
                _check_int(item, f"{path}[{key!r}]")
            result[key] = item
        return result

    return Field("", check, dict, _pass, "dict[str, scalar]", True)


def _nested(kind: type) -> Field:
    def check(value: Any, path: str) -> Any:
        if not isinstance(value, kind):
            _fail(path, kind.__name__, value)
        return value

    def dump(value: Any) -> dict[str, Any]:
        return dump_fields(value)

    def load(raw: Any, path: str) -> Any:
        return load_fields(kind, raw, path)

    return Field("", check, dump, load, kind.__name__, True)


def compile_annotation(annotation: Any) -> Field:
    """Turn one field annotation into a :class:`Field` (see the module docstring for kinds)."""
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Annotated:
        spec = next((a for a in args[1:] if isinstance(a, ArraySpec)), None)
        if args[0] is np.ndarray and spec is not None:
            return _array_field(spec)
    elif origin in (Union, types.UnionType) and type(None) in args and len(args) == 2:
        return _optional(compile_annotation(next(a for a in args if a is not type(None))))
    elif origin is list and args == (str,):
        return _list_of_str()
    elif origin is dict and args and args[0] is str:
        return _scalar_dict()
    elif isinstance(annotation, type) and issubclass(annotation, enum.StrEnum):
        return _enum_field(annotation)
    elif annotation in (bool, int, float, str, bytes):
        return _primitive(annotation)
    elif dataclasses.is_dataclass(annotation):
        return _nested(annotation)
    raise TypeError(f"unsupported message field annotation: {annotation!r}")


_FIELDS: dict[type, tuple[Field, ...]] = {}


def fields_of(cls: type) -> tuple[Field, ...]:
    """The compiled fields of a message dataclass, in declaration order (cached)."""
    cached = _FIELDS.get(cls)
    if cached is None:
        hints = typing.get_type_hints(cls, include_extras=True)
        compiled = []
        for f in dataclasses.fields(cls):
            field = compile_annotation(hints[f.name])
            has_default = (
                f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
            )
            compiled.append(dataclasses.replace(field, name=f.name, required=not has_default))
        cached = _FIELDS[cls] = tuple(compiled)
    return cached


_CHECKS: dict[type, tuple[tuple[str, Callable[[Any, str], Any], str], ...]] = {}


def check_fields(message: Any) -> None:
    """Validate and normalise every field of a (frozen) message dataclass in place."""
    cls = type(message)
    checks = _CHECKS.get(cls)
    if checks is None:  # (name, check, path) per field, the paths built once per class
        checks = _CHECKS[cls] = tuple(
            (f.name, f.check, f"{cls.__name__}.{f.name}") for f in fields_of(cls)
        )
    values = message.__dict__  # a frozen dataclass's fields, written without its __setattr__
    for name, check, path in checks:
        values[name] = check(values[name], path)


def dump_fields(message: Any) -> dict[str, Any]:
    """The msgpack-native map of a message's fields."""
    return {f.name: f.dump(getattr(message, f.name)) for f in fields_of(type(message))}


_NAMES: dict[type, frozenset[str]] = {}


def load_fields(cls: type, raw: Any, path: str) -> Any:
    """Build ``cls`` from its msgpack-native map; raises :class:`InvalidMessageError`."""
    if not isinstance(raw, dict):
        raise InvalidMessageError(f"{path}: expected a map of fields, got {type(raw).__name__}")
    known = fields_of(cls)
    names = _NAMES.get(cls)
    if names is None:
        names = _NAMES[cls] = frozenset(f.name for f in known)
    if not raw.keys() <= names:
        unknown = set(raw) - names
        raise InvalidMessageError(f"{path}: unknown field(s) {sorted(map(str, unknown))}")
    values: dict[str, Any] = {}
    for field in known:
        if field.name in raw:
            values[field.name] = field.load(raw[field.name], f"{path}.{field.name}")
        elif field.required:
            raise InvalidMessageError(f"{path}: missing field {field.name!r}")
    return cls(**values)
