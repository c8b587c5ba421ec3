"""Evaluation media: an mp4 of a trial (both cameras side by side, captioned) and a PNG of the
trials' joint trajectories (follower solid, leader thin; red Up, blue Down, as the paper's
figures). Drawn with OpenCV, encoded with PyAV, as the rest of the project (no matplotlib)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Final

import cv2
import numpy as np

from bivla.joints import JOINT_NAMES
from bivla.messages import Frame, FrameEncoding
from services.recorder.dataset.video import encode_video

FPS: Final = 25
"""Video frame rate: the trial recorder keeps every 4th 100 Hz frame, so playback is real time."""
CAPTION_H: Final = 22
COLOURS: Final = {"up": (40, 40, 220), "down": (220, 90, 30)}
"""BGR colour of each condition; any other condition is grey."""
OTHER: Final = (120, 120, 120)
PANEL_H, WIDTH, LEFT, RIGHT, TOP = 170, 1100, 90, 20, 40
FONT: Final = cv2.FONT_HERSHEY_SIMPLEX


def frame_rgb(frame: Frame) -> np.ndarray:
    """The ``(H, W, 3)`` uint8 RGB image of a JPEG or raw :class:`Frame`."""
    buffer = np.frombuffer(frame.data, np.uint8)
    if frame.encoding is FrameEncoding.RAW:
        return buffer.reshape(frame.height, frame.width, 3)
    image = cv2.imdecode(buffer, cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"frame {frame.seq} of {frame.camera} does not decode")
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def compose(frames: Sequence[Frame], caption: str) -> np.ndarray:
    """Both cameras' frames of one capture side by side under a caption bar, RGB, even size."""
    images = [frame_rgb(f) for f in sorted(frames, key=lambda f: f.camera != "overhead")]
    height = max(i.shape[0] for i in images)
    images = [cv2.resize(i, (round(i.shape[1] * height / i.shape[0]), height)) for i in images]
    body = np.concatenate(images, axis=1)
    bar = np.full((CAPTION_H, body.shape[1], 3), 255, np.uint8)
    text = f"{caption}  t={frames[0].time:.2f}s"
    cv2.putText(bar, text, (4, CAPTION_H - 7), FONT, 0.38, (0, 0, 0), 1, cv2.LINE_AA)
    image = np.concatenate([bar, body], axis=0)
    return image[: image.shape[0] // 2 * 2, : image.shape[1] // 2 * 2]


def write_trial_video(path: Path, frames: Sequence[Frame], caption: str) -> Path:
    """Write the captures in ``frames`` (grouped by ``seq``) as an h264 mp4 at :data:`FPS`.

    Raises:
        ValueError: no complete capture (both cameras) among ``frames``.
    """
    by_seq: dict[int, list[Frame]] = {}
    for frame in frames:
        by_seq.setdefault(frame.seq, []).append(frame)
    captures = [group for _, group in sorted(by_seq.items()) if len(group) >= 2]
    if not captures:
        raise ValueError("no complete camera capture to write a video of")
    images = np.stack([compose(group, caption) for group in captures])
    path.parent.mkdir(parents=True, exist_ok=True)
    encode_video(path, images, FPS)
    return path


Curve = tuple[str, np.ndarray, np.ndarray, np.ndarray]
"""``(condition, t (T,), follower (T, 5), leader (T, 5))``."""


def _panel(canvas: np.ndarray, row: int, curves: Sequence[Curve], t_max: float) -> None:
    top = TOP + row * PANEL_H
    bottom, right = top + PANEL_H - 30, WIDTH - RIGHT
    cv2.rectangle(canvas, (LEFT, top), (right, bottom), (0, 0, 0), 1)
    values = np.concatenate([np.concatenate([c[2][:, row], c[3][:, row]]) for c in curves])
    low, high = float(values.min()), float(values.max())
    if high - low < 1e-9:
        low, high = low - 0.5, high + 0.5
    name = JOINT_NAMES[row]
    unit = "m" if name == "gripper" else "rad"
    for value, y in ((high, top), (low, bottom)):
        cv2.putText(canvas, f"{value:.3g}", (8, y + 5), FONT, 0.4, (0, 0, 0), 1)
    for condition, t, follower, leader in curves:
        x = LEFT + (t / t_max) * (right - LEFT)
        colour = COLOURS.get(condition, OTHER)
        for angles, width in ((leader, 1), (follower, 2)):
            y = bottom - (angles[:, row] - low) / (high - low) * (bottom - top)
            points = np.stack([x, y], axis=1).round().astype(np.int32)
            shade = colour if width == 2 else tuple(int(c + (255 - c) * 0.5) for c in colour)
            cv2.polylines(canvas, [points], False, shade, width, cv2.LINE_AA)
    label = f"{name} [{unit}]"
    (w, h), _ = cv2.getTextSize(label, FONT, 0.45, 1)
    cv2.rectangle(canvas, (LEFT + 2, top + 2), (LEFT + 10 + w, top + 8 + h), (255, 255, 255), -1)
    cv2.putText(canvas, label, (LEFT + 6, top + 4 + h), FONT, 0.45, (0, 0, 0), 1, cv2.LINE_AA)


def render_joints(curves: Sequence[Curve], title: str) -> np.ndarray:
    """The joint-trajectory figure of ``curves`` as a ``(H, W, 3)`` BGR image.

    Raises:
        ValueError: no curve with samples.
    """
    curves = [c for c in curves if len(c[1]) >= 2]
    if not curves:
        raise ValueError("no trial has joint samples to plot")
    height = TOP + PANEL_H * len(JOINT_NAMES) + 20
    canvas = np.full((height, WIDTH, 3), 255, np.uint8)
    t_max = max(float(c[1][-1]) for c in curves) or 1.0
    for row in range(len(JOINT_NAMES)):
        _panel(canvas, row, curves, t_max)
    cv2.putText(canvas, title, (LEFT, 24), FONT, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    footer = f"time [s] (0 .. {t_max:.2f}); follower thick, leader (policy) thin"
    cv2.putText(canvas, footer, (WIDTH // 2 - 200, height - 8), FONT, 0.45, (0, 0, 0), 1)
    return canvas


def write_joint_plot(path: Path, curves: Sequence[Curve], title: str) -> Path:
    """Render ``curves`` to the PNG ``path``.

    Raises:
        ValueError: nothing to plot. OSError: ``path`` cannot be written.
    """
    ok, data = cv2.imencode(".png", render_joints(curves, title))
    if not ok:
        raise ValueError("PNG encoding failed")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.tobytes())
    return path
