"""Loading typed settings once, at the edge, with errors that name the field and the value."""

from __future__ import annotations

from typing import Any, TypeVar

from pydantic import ValidationError
from pydantic_settings import BaseSettings

from bivla.errors import ConfigError

S = TypeVar("S", bound=BaseSettings)


def load_settings(cls: type[S], **overrides: Any) -> S:
    """Build ``cls`` from its environment variables, with ``overrides`` (e.g. CLI flags) on top.

    ``None`` overrides are ignored, so unset flags fall through to the environment.

    Raises:
        ConfigError: a value is invalid; the message names the environment variable (or flag)
            and the offending value.
    """
    given = {k: v for k, v in overrides.items() if v is not None}
    try:
        return cls(**given)
    except ValidationError as exc:
        raise ConfigError(_describe(cls, exc)) from None


def _describe(cls: type[BaseSettings], exc: ValidationError) -> str:
    prefix = str(cls.model_config.get("env_prefix", ""))
    problems = []
    for error in exc.errors():
        field = ".".join(str(part) for part in error["loc"])
        name = f"{prefix}{field}".upper() if prefix else field
        problems.append(f"{name}={error.get('input')!r}: {error['msg']}")
    return f"invalid {cls.__name__}: " + "; ".join(problems)
