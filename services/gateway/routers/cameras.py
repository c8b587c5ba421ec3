"""``GET /cameras/{name}.jpg`` (latest frame) and ``GET /cameras/{name}/stream`` (MJPEG)."""

from __future__ import annotations

import asyncio
import enum
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response, StreamingResponse

from bivla.errors import DecodeError
from bivla.keys import CAMERAS
from services.gateway.deps import Context, ContextDep
from services.gateway.errors import BadRemoteReply, ServiceUnavailable
from services.gateway.imaging import jpeg_of
from services.gateway.responses import UNPROCESSABLE

router = APIRouter(prefix="/cameras", tags=["cameras"])
Camera = enum.StrEnum("Camera", {name: name for name in CAMERAS})
BOUNDARY = "frame"
RobotQuery = Annotated[str | None, Query(max_length=64, description="robot id")]


@router.get(
    "/{name}.jpg",
    summary="Latest camera frame",
    response_class=Response,
    responses={
        200: {"content": {"image/jpeg": {}}},
        503: {"description": "no frame yet"},
        **UNPROCESSABLE,
    },
)
async def latest(context: ContextDep, name: Camera, robot: RobotQuery = None) -> Response:
    """The newest JPEG of camera ``name``; 503 until the robot has sent one."""
    robot_id = context.robot(robot)
    stored = context.frames.get(robot_id, name.value)
    if stored is None:
        raise ServiceUnavailable("robot", f"no {name.value} frame from robot {robot_id!r} yet")
    try:
        frame = jpeg_of(stored.payload)
    except (DecodeError, ValueError) as exc:
        raise BadRemoteReply(f"the last {name.value} frame is unusable: {exc}") from None
    headers = {
        "Cache-Control": "no-store",
        "X-Frame-Seq": str(frame.seq),
        "X-Frame-Time": f"{frame.time:.3f}",
    }
    return Response(frame.data, media_type="image/jpeg", headers=headers)


async def _mjpeg(
    request: Request, context: Context, robot: str, camera: str
) -> AsyncIterator[bytes]:
    """New frames as multipart parts, at most ``mjpeg_fps`` a second, until the client or
    the server goes."""
    last, period = None, 1.0 / context.settings.mjpeg_fps
    while not context.stopping.is_set():
        stored = context.frames.get(robot, camera)
        if stored is not None and stored.number != last:
            last = stored.number
            try:
                jpeg = jpeg_of(stored.payload).data
            except (DecodeError, ValueError):
                continue  # a malformed frame: wait for the next one
            head = (
                f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n"
            )
            yield head.encode() + jpeg + b"\r\n"
        elif await request.is_disconnected():
            return
        await asyncio.sleep(period)


@router.get(
    "/{name}/stream",
    summary="Live camera (MJPEG)",
    response_class=StreamingResponse,
    responses={
        200: {"content": {f"multipart/x-mixed-replace; boundary={BOUNDARY}": {}}},
        **UNPROCESSABLE,
    },
)
async def stream(
    request: Request, context: ContextDep, name: Camera, robot: RobotQuery = None
) -> StreamingResponse:
    """Camera ``name`` as ``multipart/x-mixed-replace`` JPEGs (for an ``<img>`` tag), at most
    ``BIVLA_GATEWAY_MJPEG_FPS`` frames per second."""
    robot_id = context.robot(robot)
    return StreamingResponse(
        _mjpeg(request, context, robot_id, name.value),
        media_type=f"multipart/x-mixed-replace; boundary={BOUNDARY}",
        headers={"Cache-Control": "no-store"},
    )
