"""Loss curve of a training run (``train_log.jsonl``) as a PNG, drawn with OpenCV."""

from __future__ import annotations

import json
import math
from pathlib import Path

import cv2
import numpy as np

from services.policy.errors import PolicyError

W, H, LEFT, RIGHT, TOP, BOTTOM = 900, 420, 80, 20, 40, 50
SERIES = {"loss": (40, 40, 200), "l1": (200, 110, 30), "kl": (60, 160, 60)}
WIDTHS = {"loss": 4, "l1": 1, "kl": 2}
"""BGR colour of each logged series."""


def read_log(path: Path) -> list[dict[str, float]]:
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except (OSError, json.JSONDecodeError) as exc:
        raise PolicyError(f"cannot read training log {path}: {exc}") from exc


def _axes(canvas: np.ndarray, steps: tuple[float, float], lo: float, hi: float) -> None:
    cv2.rectangle(canvas, (LEFT, TOP), (W - RIGHT, H - BOTTOM), (0, 0, 0), 1)
    font = cv2.FONT_HERSHEY_SIMPLEX
    for exp in range(math.floor(lo), math.ceil(hi) + 1):
        y = _y(exp, lo, hi)
        if TOP <= y <= H - BOTTOM:
            cv2.line(canvas, (LEFT, y), (W - RIGHT, y), (225, 225, 225), 1)
            cv2.putText(canvas, f"1e{exp}", (10, y + 5), font, 0.45, (0, 0, 0), 1)
    for frac in np.linspace(0, 1, 6):
        x = int(LEFT + frac * (W - LEFT - RIGHT))
        label = f"{steps[0] + frac * (steps[1] - steps[0]):.0f}"
        cv2.putText(canvas, label, (x - 15, H - BOTTOM + 20), font, 0.45, (0, 0, 0), 1)
    cv2.putText(canvas, "step", (W // 2 - 20, H - 10), font, 0.5, (0, 0, 0), 1)


def _y(log_value: float, lo: float, hi: float) -> int:
    return int(H - BOTTOM - (log_value - lo) / max(hi - lo, 1e-9) * (H - TOP - BOTTOM))


def plot_loss(log_path: Path, png_path: Path, title: str = "") -> Path:
    """Draw loss (thick), l1 (thin, on top) and kl, log scale, by step; returns ``png_path``."""
    rows = read_log(Path(log_path))
    if not rows:
        raise PolicyError(f"training log {log_path} is empty")
    steps = np.array([r["step"] for r in rows], dtype=float)
    values = {k: np.log10(np.maximum([r[k] for r in rows], 1e-6)) for k in SERIES}
    lo = min(v.min() for v in values.values())
    hi = max(v.max() for v in values.values())
    canvas = np.full((H, W, 3), 255, np.uint8)
    span = (steps.min(), max(steps.max(), steps.min() + 1))
    _axes(canvas, span, lo, hi)
    for i, (name, colour) in enumerate(SERIES.items()):
        xs = LEFT + (steps - span[0]) / (span[1] - span[0]) * (W - LEFT - RIGHT)
        pts = np.stack([xs, [_y(v, lo, hi) for v in values[name]]], 1).astype(np.int32)
        cv2.polylines(canvas, [pts], False, colour, WIDTHS[name], cv2.LINE_AA)
        cv2.putText(canvas, name, (W - RIGHT - 160 + 55 * i, TOP - 12), cv2.FONT_HERSHEY_SIMPLEX,
                    0.55, colour, 2)  # fmt: skip
    cv2.putText(canvas, title, (LEFT, TOP - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 1)
    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(png_path), canvas):
        raise PolicyError(f"cannot write {png_path}")
    return png_path
