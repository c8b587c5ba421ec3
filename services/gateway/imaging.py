"""Camera frames as JPEG: JPEG frames pass through, raw RGB ones are encoded (OpenCV)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from bivla.codec import decode
from bivla.messages import Frame, FrameEncoding


@dataclass(frozen=True)
class Jpeg:
    """A camera image ready to serve: its frame counter, sim time (s) and JPEG bytes."""

    seq: int
    time: float
    data: bytes


@functools.lru_cache(maxsize=8)
def jpeg_of(payload: bytes) -> Jpeg:
    """Decode a Frame message and return its image as JPEG (cached: the MJPEG streams and
    snapshot requests of several clients share one decode per frame).

    Raises:
        DecodeError: the payload is not a valid Frame.
        ValueError: a raw frame could not be encoded.
    """
    frame = decode(payload, Frame)
    return Jpeg(frame.seq, frame.time, frame_jpeg(frame))


def frame_jpeg(frame: Frame, quality: int = 85) -> bytes:
    """The JPEG bytes of ``frame``.

    Raises:
        ValueError: OpenCV could not encode the raw image.
    """
    if frame.encoding is FrameEncoding.JPEG:
        return frame.data
    import cv2

    rgb = np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width, 3)
    ok, buffer = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"could not encode a {frame.width}x{frame.height} frame as JPEG")
    return buffer.tobytes()
