"""Encode and decode the dataset's MP4 videos with PyAV (h264 by default)."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from services.recorder.errors import DatasetError, EpisodeError


def encode_video(
    path: Path, frames: np.ndarray, fps: int, codec: str = "libx264", crf: int = 18
) -> None:
    """Write ``frames`` ``(F, H, W, 3)`` uint8 RGB to an MP4 at ``fps`` (pts = frame index).

    One encoder thread: with x264's own threads the same frames now and then encoded to other
    bytes (4 and 6 re-encodes of one 721-frame video each gave two different outputs), so the
    same demonstrations got another data hash; at these image sizes one thread was also
    faster.

    Raises:
        EpisodeError: no frames, or a width/height that is odd (yuv420p needs even sizes).
        OSError: the file cannot be written (the caller turns it into a StorageError).
    """
    if frames.ndim != 4 or frames.shape[0] == 0 or frames.shape[3] != 3:
        raise EpisodeError(f"cannot encode frames of shape {frames.shape}")
    height, width = frames.shape[1:3]
    if width % 2 or height % 2:
        raise EpisodeError(f"video size {width}x{height} must be even for yuv420p")
    with av.open(str(path), mode="w", format="mp4") as container:
        stream = container.add_stream(codec, rate=fps)
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        stream.time_base = Fraction(1, fps)
        stream.options = {"crf": str(crf), "preset": "veryfast", "g": "10", "threads": "1"}
        for index, image in enumerate(frames):
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
            frame.pts = index
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))


def codec_name(encoder: str) -> str:
    """The codec a PyAV encoder writes (``libx264`` -> ``h264``), as ``info.json`` names it.

    Raises:
        DatasetError: no such encoder in this PyAV build.
    """
    try:
        codec = av.codec.Codec(encoder, "w")
    except (ValueError, av.error.FFmpegError) as exc:
        raise DatasetError(f"PyAV has no video encoder {encoder!r}: {exc}") from exc
    return getattr(codec, "canonical_name", None) or codec.name


def decode_video(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """All frames of a video as ``(F, H, W, 3)`` uint8 RGB, resized to ``size = (W, H)``.

    Raises:
        DatasetError: the file is missing or not a decodable video.
    """
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            width, height = size if size is not None else (None, None)
            frames = [
                frame.to_ndarray(format="rgb24", width=width, height=height)
                for frame in container.decode(stream)
            ]
    except (av.FFmpegError, OSError, IndexError) as exc:
        raise DatasetError(f"cannot decode video {path}: {exc}") from None
    if not frames:
        raise DatasetError(f"video {path} has no frames")
    return np.stack(frames)


def probe_video(path: Path) -> dict[str, object]:
    """Codec, size, frame rate and the number of decodable frames of a video.

    Raises:
        DatasetError: the file is missing or not a decodable video.
    """
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            count = sum(1 for _ in container.demux(stream) if _.size > 0)
            return {
                "codec": stream.codec_context.name,
                "width": stream.codec_context.width,
                "height": stream.codec_context.height,
                "fps": float(stream.average_rate or 0),
                "frames": count,
            }
    except (av.FFmpegError, OSError, IndexError) as exc:
        raise DatasetError(f"cannot read video {path}: {exc}") from None
