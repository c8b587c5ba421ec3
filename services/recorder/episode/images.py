"""Camera frame payloads <-> RGB arrays (JPEG via OpenCV, or raw)."""

from __future__ import annotations

import cv2
import numpy as np

from bivla.messages import Frame, FrameEncoding
from services.recorder.errors import EpisodeError


def frame_to_rgb(frame: Frame) -> np.ndarray:
    """The image of a :class:`Frame` as ``(height, width, 3)`` uint8 RGB.

    Raises:
        EpisodeError: the JPEG does not decode or has another size than the frame says.
    """
    if frame.encoding is FrameEncoding.RAW:
        return np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width, 3)
    bgr = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None or bgr.shape[:2] != (frame.height, frame.width):
        raise EpisodeError(
            f"frame {frame.seq} of camera {frame.camera!r} is not a "
            f"{frame.width}x{frame.height} JPEG"
        )
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def rgb_to_jpeg(image: np.ndarray, quality: int = 90) -> bytes:
    """Encode a ``(H, W, 3)`` uint8 RGB image as JPEG bytes."""
    ok, data = cv2.imencode(
        ".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality]
    )
    if not ok:
        raise EpisodeError(f"cannot JPEG-encode an image of shape {image.shape}")
    return data.tobytes()


def resize_rgb(image: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    """Resize ``(H, W, 3)`` to ``size = (W, H)`` (area filter); ``None`` keeps it."""
    if size is None or (image.shape[1], image.shape[0]) == tuple(size):
        return image
    return cv2.resize(image, tuple(size), interpolation=cv2.INTER_AREA)
