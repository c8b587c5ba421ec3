"""``bivla dataset plot``: joint angles over time, one line per episode, coloured by condition
(red Up, blue Down, as in the paper's figures). Drawn with OpenCV (no matplotlib needed)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from bivla.joints import JOINT_NAMES
from services.recorder.dataset import layout
from services.recorder.dataset.reader import Dataset, vectors
from services.recorder.errors import DatasetError
from services.recorder.storage import atomic_write

COLOURS = {"up": (40, 40, 220), "down": (220, 90, 30)}
"""BGR colour of each condition; any other condition is grey."""
OTHER = (120, 120, 120)
PANEL_H, WIDTH, LEFT, RIGHT, TOP = 170, 1100, 90, 20, 40
FONT = cv2.FONT_HERSHEY_SIMPLEX


def episode_curves(ds: Dataset) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """``(condition, t (F,), angles (F, 5))`` per episode, from ``observation.state``."""
    curves = []
    for episode in ds.episodes:
        table = ds.data(episode)
        state = vectors(table.column(layout.STATE_KEY))
        curves.append(
            (
                str(episode.get("condition", "")),
                table.column("timestamp").to_numpy(),
                state[:, : len(JOINT_NAMES)],
            )
        )
    return curves


def _panel(canvas: np.ndarray, row: int, name: str, curves, t_max: float) -> None:
    top = TOP + row * PANEL_H
    bottom, right = top + PANEL_H - 30, WIDTH - RIGHT
    cv2.rectangle(canvas, (LEFT, top), (right, bottom), (0, 0, 0), 1)
    values = np.concatenate([c[2][:, row] for c in curves])
    low, high = float(values.min()), float(values.max())
    if high - low < 1e-9:
        low, high = low - 0.5, high + 0.5
    unit = "m" if name == "gripper" else "rad"
    cv2.putText(canvas, f"{name} [{unit}]", (LEFT + 6, top + 16), FONT, 0.45, (0, 0, 0), 1)
    for value, y in ((high, top), (low, bottom)):
        cv2.putText(canvas, f"{value:.3g}", (8, y + 5), FONT, 0.4, (0, 0, 0), 1)
    for condition, t, angles in curves:
        x = LEFT + (t / t_max) * (right - LEFT)
        y = bottom - (angles[:, row] - low) / (high - low) * (bottom - top)
        points = np.stack([x, y], axis=1).round().astype(np.int32)
        cv2.polylines(canvas, [points], False, COLOURS.get(condition, OTHER), 1, cv2.LINE_AA)


def render(ds: Dataset) -> np.ndarray:
    """The figure as a ``(H, W, 3)`` BGR image."""
    curves = episode_curves(ds)
    if not curves:
        raise DatasetError(f"{ds.root} has no episodes to plot")
    height = TOP + PANEL_H * len(JOINT_NAMES) + 20
    canvas = np.full((height, WIDTH, 3), 255, np.uint8)
    t_max = max(float(c[1][-1]) for c in curves) or 1.0
    for row, name in enumerate(JOINT_NAMES):
        _panel(canvas, row, name, curves, t_max)
    title = f"{ds.root.name}: follower joint angles, {len(curves)} episodes (red Up, blue Down)"
    cv2.putText(canvas, title, (LEFT, 24), FONT, 0.55, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(
        canvas,
        f"time [s] (0 .. {t_max:.2f})",
        (WIDTH // 2 - 60, height - 8),
        FONT,
        0.45,
        (0, 0, 0),
        1,
    )
    return canvas


def plot_dataset(root: Path, out: Path) -> Path:
    """Render the dataset at ``root`` to the PNG ``out``.

    Raises:
        DatasetError: not a dataset or no episodes. StorageError: ``out`` cannot be written.
    """
    image = render(Dataset(root))
    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise DatasetError("PNG encoding failed")
    atomic_write(Path(out), lambda tmp: tmp.write_bytes(data.tobytes()))
    return Path(out)
