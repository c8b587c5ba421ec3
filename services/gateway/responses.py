"""The error replies endpoints document in the OpenAPI schema."""

from __future__ import annotations

import json
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel


class ErrorOut(BaseModel):
    detail: str
    service: str | None = None


ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorOut, "description": "missing or wrong bearer token"},
    409: {"model": ErrorOut, "description": "the robot is busy or in fault"},
    413: {"model": ErrorOut, "description": "request body too large"},
    503: {"model": ErrorOut, "description": "a needed service is not reachable (named)"},
}


class AsciiJSONResponse(JSONResponse):
    """JSON with every non-ASCII character escaped: a lone surrogate echoed back in a 422
    (``"\\ud800"`` is valid JSON but not valid UTF-8) can never break the reply."""

    def render(self, content: Any) -> bytes:
        return json.dumps(
            content, ensure_ascii=True, allow_nan=False, separators=(",", ":")
        ).encode("ascii")


async def validation_error(request: Request, exc: Exception) -> AsciiJSONResponse:
    """422 with FastAPI's usual body, rendered safely."""
    if not isinstance(exc, RequestValidationError):
        raise exc
    return AsciiJSONResponse({"detail": jsonable_encoder(exc.errors())}, status_code=422)
