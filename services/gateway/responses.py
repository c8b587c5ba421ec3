"""The error replies endpoints document in the OpenAPI schema."""

from __future__ import annotations

import json
import math
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict


class ErrorOut(BaseModel):
    detail: str
    service: str | None = None


class FieldErrorOut(BaseModel):
    """One field that failed validation (FastAPI's form; ``input`` and ``ctx`` may follow)."""

    model_config = ConfigDict(extra="allow")
    loc: list[str | int]
    msg: str
    type: str


class UnprocessableOut(BaseModel):
    """A 422: a refused value says why in words (``detail`` text, e.g. an unknown robot or a
    scene the robot refused); a request that failed validation lists its fields."""

    detail: str | list[FieldErrorOut]


UNPROCESSABLE: dict[int | str, dict[str, Any]] = {
    422: {"model": UnprocessableOut, "description": "a bad value (named) or invalid fields"},
}
"""For every endpoint that takes a robot id or a body (FastAPI's own 422 documents only the
list form)."""

ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorOut, "description": "missing or wrong bearer token"},
    403: {"model": ErrorOut, "description": "no token set and another web page's origin"},
    409: {"model": ErrorOut, "description": "the robot is busy or in fault"},
    413: {"model": ErrorOut, "description": "request body too large"},
    415: {"model": ErrorOut, "description": "the body is not application/json"},
    503: {"model": ErrorOut, "description": "a needed service is not reachable (named)"},
    **UNPROCESSABLE,
}


class AsciiJSONResponse(JSONResponse):
    """JSON with every non-ASCII character escaped: a lone surrogate echoed back in a 422
    (``"\\ud800"`` is valid JSON but not valid UTF-8) can never break the reply."""

    def render(self, content: Any) -> bytes:
        return json.dumps(
            content, ensure_ascii=True, allow_nan=False, separators=(",", ":")
        ).encode("ascii")


_NON_FINITE = {"nan": "NaN", "inf": "Infinity", "-inf": "-Infinity"}


def json_safe(value: Any) -> Any:
    """``value`` (JSON-able data) with each NaN or infinity, which JSON cannot carry, replaced
    by its JavaScript name as a string (``"NaN"``, ``"Infinity"``, ``"-Infinity"``)."""
    if isinstance(value, float) and not math.isfinite(value):
        return _NON_FINITE[repr(value)]
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    return value


async def validation_error(request: Request, exc: Exception) -> AsciiJSONResponse:
    """422 with FastAPI's usual body (``loc`` names the field), rendered safely: the input it
    echoes may hold a lone surrogate or a NaN (Python's JSON parser accepts ``NaN``)."""
    if not isinstance(exc, RequestValidationError):
        raise exc
    detail = json_safe(jsonable_encoder(exc.errors()))
    return AsciiJSONResponse({"detail": detail}, status_code=422)
