"""Normalisation, image preprocessing, observation -> tensors and outputs -> ActionChunk.

States and actions are normalised per feature with dataset mean/std (saved in the checkpoint as
``stats.json``, LeRobot's layout: ``{"observation.state": {"mean": [15], "std": [15]}, ...}``).
Images are RGB float32 in [0, 1], (3, H, W), resized with OpenCV to the model's size.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from bivla.joints import STATE_DIM
from bivla.messages import ActionChunk, Frame, Observation
from bivla.messages.robot import FrameEncoding
from services.policy.errors import CheckpointError, ObservationError

STATE_KEY, ACTION_KEY = "observation.state", "action"
STD_FLOOR = 1e-6
"""Features whose std is below this (a constant in the data) are scaled by 1 instead."""


@dataclass
class NormStats:
    """Per-feature mean and std, each (15,) float32, of the follower state and leader action."""

    state_mean: np.ndarray
    state_std: np.ndarray
    action_mean: np.ndarray
    action_std: np.ndarray

    def __post_init__(self) -> None:
        for name in ("state_mean", "state_std", "action_mean", "action_std"):
            value = np.asarray(getattr(self, name), dtype=np.float32).reshape(-1)
            if value.shape != (STATE_DIM,) or not np.all(np.isfinite(value)):
                raise CheckpointError(f"stats: {name} must be {STATE_DIM} finite values")
            setattr(self, name, value)
        self.state_std = np.where(self.state_std < STD_FLOOR, 1.0, self.state_std).astype(
            np.float32
        )
        self.action_std = np.where(self.action_std < STD_FLOOR, 1.0, self.action_std).astype(
            np.float32
        )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> NormStats:
        """From ``{"observation.state": {"mean", "std"}, "action": {"mean", "std"}}``."""
        try:
            state, action = data[STATE_KEY], data[ACTION_KEY]
            return cls(state["mean"], state["std"], action["mean"], action["std"])
        except (KeyError, TypeError) as exc:
            raise CheckpointError(f"stats: missing {exc} (need mean/std of state, action)") from exc

    def to_mapping(self) -> dict[str, dict[str, list[float]]]:
        return {
            STATE_KEY: {"mean": self.state_mean.tolist(), "std": self.state_std.tolist()},
            ACTION_KEY: {"mean": self.action_mean.tolist(), "std": self.action_std.tolist()},
        }

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_mapping(), indent=1))

    @classmethod
    def load(cls, path: Path) -> NormStats:
        try:
            return cls.from_mapping(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            raise CheckpointError(f"cannot read stats {path}: {exc}") from exc


def compute_stats(samples: Iterable[Mapping[str, Any]]) -> NormStats:
    """Mean/std of ``observation.state`` and the non-padded ``action`` rows of ``samples``."""
    states, actions = [], []
    for sample in samples:
        states.append(np.asarray(sample[STATE_KEY], dtype=np.float64).reshape(1, -1))
        rows = np.asarray(sample[ACTION_KEY], dtype=np.float64)
        pad = np.asarray(sample.get("action_is_pad", np.zeros(len(rows), bool)), dtype=bool)
        actions.append(rows[~pad])
    if not states:
        raise CheckpointError("stats: no samples to compute them from")
    s, a = np.concatenate(states), np.concatenate(actions)
    return NormStats(s.mean(0), s.std(0), a.mean(0), a.std(0))


def decode_frame(frame: Frame) -> np.ndarray:
    """A camera frame -> RGB uint8 (height, width, 3). Raises ObservationError if undecodable."""
    if frame.encoding is FrameEncoding.RAW:
        return np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width, 3)
    bgr = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ObservationError(f"camera {frame.camera!r}: frame {frame.seq} is not a valid JPEG")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def prepare_image(rgb: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """RGB uint8 (h, w, 3), any size -> float32 (3, H, W) in [0, 1] at ``size`` = (W, H)."""
    if (rgb.shape[1], rgb.shape[0]) != tuple(size):
        rgb = cv2.resize(rgb, tuple(size), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32) / 255.0


def check_language(obs: Observation, encoder: str | None, dim: int) -> np.ndarray | None:
    """The observation's embedding (D,) if the checkpoint uses language, else ``None``.

    Raises:
        ObservationError: no embedding, wrong dimension, or another encoder made it.
    """
    if encoder is None:
        return None
    if obs.embedding is None:
        raise ObservationError(
            f"this policy needs an instruction embedding from encoder {encoder!r} ({dim}-d); "
            "the observation has none"
        )
    if obs.embedding.shape != (dim,):
        raise ObservationError(
            f"embedding has {obs.embedding.shape[0]} values, the checkpoint's encoder "
            f"{encoder!r} makes {dim}"
        )
    if obs.encoder != encoder:
        raise ObservationError(
            f"embedding was made by encoder {obs.encoder!r}, the checkpoint was trained with "
            f"{encoder!r}"
        )
    return np.asarray(obs.embedding, dtype=np.float32)


def to_chunk(
    actions: np.ndarray, obs: Observation, dt: float, model_id: str, encoder: str | None,
    inference_ms: float,
) -> ActionChunk:  # fmt: skip
    """Physical (k, 15) leader values -> the reply message for ``obs``."""
    return ActionChunk(
        seq=obs.seq, time=obs.time, dt=dt, actions=np.asarray(actions, dtype=np.float64),
        model_id=model_id, encoder=encoder, inference_ms=inference_ms,
    )  # fmt: skip
