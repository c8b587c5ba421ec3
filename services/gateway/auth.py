"""Bearer-token check for mutating endpoints (only when a token is configured)."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, HTTPException, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from services.gateway.deps import ContextDep

bearer = HTTPBearer(
    auto_error=False,
    description="BIVLA_GATEWAY_TOKEN; needed by mutating endpoints when configured",
)


def token_matches(given: str, expected: str) -> bool:
    """Constant-time comparison of two tokens (bytes, so any text compares safely)."""
    return hmac.compare_digest(given.encode("utf-8"), expected.encode("utf-8"))


def require_token(
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)],
    context: ContextDep,
) -> None:
    """Raises 401 unless no token is configured or the request carries the right one."""
    token = context.settings.token
    if token is None:
        return
    if credentials is None or not token_matches(credentials.credentials, token.get_secret_value()):
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            detail="missing or wrong bearer token",
            headers={"WWW-Authenticate": "Bearer"},
        )
