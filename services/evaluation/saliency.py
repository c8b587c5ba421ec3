"""Occlusion saliency: which regions of its camera images a policy's chunk depends on.

Each square patch of one camera image is painted over with that image's mean colour, one
patch at a time, and the chunk is predicted again (occlusion maps, Zeiler and Fergus 2014). A
patch's **effect** is how far that moves the chunk's joint angles: the mean over the chunk's
k rows of the L2 norm over the 5 angle columns, in normalised units (dataset stds). The
occluded copies go through the runtime ``batch`` at a time. Nothing here imports zenoh or
renders: ``run`` is the policy runtime's normalised forward pass.

Images are the policy's inputs: ``(N_cam, 3, H, W)`` floats in [0, 1]; pixel coordinates are
``(x, y)`` from the top-left corner of that ``W x H`` image.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import numpy as np
from numpy.typing import NDArray

from bivla.joints import N_JOINTS
from services.evaluation.errors import EvaluationError

PATCH: Final = 16
"""Side of an occluding patch, px of the policy's image (160 x 90 by default: a ball is ~8)."""
STRIDE: Final = 8
"""Step between patches, px."""
BATCH: Final = 8
"""Occluded copies per forward pass (a compiled batch size of the OpenVINO runtime)."""

Run = Callable[[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32] | None], NDArray]
"""``(state (B, 15), images (B, N_cam, 3, H, W), text (B, D) | None) -> (B, k, 15)`` normalised."""


@dataclass(frozen=True)
class OcclusionMap:
    """One camera's map: ``effect[i, j]`` of the patch whose top-left corner is
    ``(xs[j], ys[i])`` px, ``patch`` px square."""

    effect: NDArray[np.float64]
    xs: tuple[int, ...]
    ys: tuple[int, ...]
    patch: int

    def at(self, x: float, y: float) -> float:
        """The largest effect of the patches covering pixel ``(x, y)`` (0 off the image)."""
        cols = [j for j, x0 in enumerate(self.xs) if x0 <= x < x0 + self.patch]
        rows = [i for i, y0 in enumerate(self.ys) if y0 <= y < y0 + self.patch]
        if not cols or not rows:
            return 0.0
        return float(self.effect[np.ix_(rows, cols)].max())

    def peak(self) -> tuple[float, float, float]:
        """``(effect, x, y)``: the largest effect and its patch's centre, px."""
        i, j = np.unravel_index(int(np.argmax(self.effect)), self.effect.shape)
        half = self.patch / 2
        return float(self.effect[i, j]), self.xs[j] + half, self.ys[i] + half

    def pixels(self, width: int, height: int) -> NDArray[np.float64]:
        """``(height, width)``: each pixel's mean effect over the patches covering it."""
        total, count = np.zeros((height, width)), np.zeros((height, width))
        for i, y0 in enumerate(self.ys):
            for j, x0 in enumerate(self.xs):
                total[y0 : y0 + self.patch, x0 : x0 + self.patch] += self.effect[i, j]
                count[y0 : y0 + self.patch, x0 : x0 + self.patch] += 1
        return total / np.maximum(count, 1)


def origins(length: int, patch: int, stride: int) -> tuple[int, ...]:
    """Patch starts along an axis of ``length`` px: every ``stride``, the last one flush with
    the edge so every pixel is covered.

    Raises:
        EvaluationError: a patch or stride below 1, or a patch larger than the image.
    """
    if patch < 1 or stride < 1 or patch > length:
        raise EvaluationError(f"patch {patch} / stride {stride}: need 1 <= patch <= {length}")
    starts = list(range(0, length - patch + 1, stride))
    if starts[-1] != length - patch:
        starts.append(length - patch)
    return tuple(starts)


def chunk_change(chunks: NDArray, base: NDArray) -> NDArray[np.float64]:
    """``(B,)``: mean over rows of the L2 norm over the angle columns of ``chunks (B, k, 15)
    - base (1, k, 15)``."""
    delta = np.asarray(chunks, dtype=np.float64)[:, :, :N_JOINTS] - base[:, :, :N_JOINTS]
    return np.linalg.norm(delta, axis=2).mean(axis=1)


def occlusion_map(
    run: Run,
    state: NDArray[np.float32],
    images: NDArray[np.float32],
    text: NDArray[np.float32] | None,
    camera: int,
    patch: int = PATCH,
    stride: int = STRIDE,
    batch: int = BATCH,
) -> OcclusionMap:
    """The map of camera index ``camera`` of ``images (N_cam, 3, H, W)`` for one observation
    (``state (15,)``, ``text (D,)`` or ``None``), normalised as the policy's inputs."""
    _, height, width = images[camera].shape
    xs, ys = origins(width, patch, stride), origins(height, patch, stride)
    base = run(state[None], images[None], None if text is None else text[None])
    fill = images[camera].mean(axis=(1, 2), keepdims=True)
    corners = [(y0, x0) for y0 in ys for x0 in xs]
    effects: list[float] = []
    for start in range(0, len(corners), batch):
        part = corners[start : start + batch]
        copies = np.repeat(images[None], len(part), axis=0)
        for n, (y0, x0) in enumerate(part):
            copies[n, camera, :, y0 : y0 + patch, x0 : x0 + patch] = fill
        states = np.repeat(state[None], len(part), axis=0)
        texts = None if text is None else np.repeat(text[None], len(part), axis=0)
        effects.extend(chunk_change(run(states, copies, texts), base))
    return OcclusionMap(np.array(effects).reshape(len(ys), len(xs)), xs, ys, patch)


def overlay(
    image: NDArray[np.float32], occlusion: OcclusionMap, scale: float, upscale: int = 4
) -> NDArray[np.uint8]:
    """``(H * upscale, W * upscale, 3)`` uint8 BGR: ``image (3, H, W)`` in [0, 1] with the
    map drawn over it (OpenCV's JET colours, 0 -> blue, ``scale`` and above -> red), for
    ``cv2.imwrite``."""
    import cv2

    _, height, width = image.shape
    heat = np.clip(occlusion.pixels(width, height) / max(scale, 1e-12), 0.0, 1.0)
    colours = cv2.applyColorMap((heat * 255).astype(np.uint8), cv2.COLORMAP_JET)
    rgb = (np.transpose(image, (1, 2, 0)) * 255).clip(0, 255).astype(np.uint8)
    blended = cv2.addWeighted(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), 0.55, colours, 0.45, 0)
    size = (width * upscale, height * upscale)
    return cv2.resize(blended, size, interpolation=cv2.INTER_NEAREST)


def ball_effects(
    occlusion: OcclusionMap, balls: dict[str, tuple[float, float] | None]
) -> dict[str, float | None]:
    """Ball name -> the effect at its pixel (``None``: not in this camera's view)."""
    return {
        name: None if where is None else round(occlusion.at(*where), 4)
        for name, where in balls.items()
    }


def summary_line(camera: str, occlusion: OcclusionMap, balls: dict[str, float | None]) -> str:
    """``overhead: peak 0.31 at (52, 40) px; ball 0.12, distractor1 0.30``."""
    effect, x, y = occlusion.peak()
    at_balls = ", ".join(f"{n} {'not in view' if v is None else f'{v:.3f}'}"
                         for n, v in balls.items())  # fmt: skip
    return f"{camera}: peak {effect:.3f} at ({x:.0f}, {y:.0f}) px; {at_balls}"
