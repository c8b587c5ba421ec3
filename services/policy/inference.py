"""``Policy.load(dir).predict(observation) -> ActionChunk``: the model behind one call, no Zenoh.

The CVAE latent is z = 0 at inference (as ACT). Outputs are de-normalised to physical units:
leader angle (rad; m), velocity (rad/s; m/s), torque (N*m; N) in ``STATE_NAMES`` order.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import torch

from bivla.messages import ActionChunk, Observation
from services.policy.checkpoint import Checkpoint, load_checkpoint
from services.policy.configuration import PolicyConfig
from services.policy.errors import CheckpointError, ObservationError
from services.policy.modeling.act import BiVLAModel, PolicyBatch
from services.policy.processing import (
    NormStats,
    check_language,
    decode_frame,
    prepare_image,
    to_chunk,
)


class Policy:
    """A loaded policy in eval mode.

    Attributes:
        config: the model config. stats: normalisation stats. model_id: ``name-hash`` of the
        weights. encoder: the text encoder name (``None`` for bi-act). device: torch device.
    """

    def __init__(
        self, model: BiVLAModel, stats: NormStats, model_id: str, device: torch.device
    ) -> None:
        self.model = model.eval()
        self.config: PolicyConfig = model.config
        self.stats = stats
        self.model_id = model_id
        self.device = device
        self._mean = torch.from_numpy(stats.action_mean).to(device)
        self._std = torch.from_numpy(stats.action_std).to(device)

    @property
    def encoder(self) -> str | None:
        return self.config.encoder

    @classmethod
    def load(cls, folder: str | Path, device: str = "cpu", threads: int | None = 1) -> Policy:
        """Load a checkpoint folder (``config.json``, ``model.safetensors``, ``stats.json``)."""
        if threads:
            torch.set_num_threads(max(1, min(threads, os.cpu_count() or 1)))
        return cls.from_checkpoint(load_checkpoint(Path(folder)), Path(folder).name, device)

    @classmethod
    def from_checkpoint(cls, ckpt: Checkpoint, name: str, device: str = "cpu") -> Policy:
        model = BiVLAModel(ckpt.config)
        missing, unexpected = model.load_state_dict(ckpt.weights, strict=False)
        if missing or unexpected:
            raise CheckpointError(
                f"weights do not fit the config: missing {missing[:5]}, unexpected {unexpected[:5]}"
            )
        dev = torch.device(device)
        return cls(model.to(dev), ckpt.stats, f"{name}-{ckpt.model_hash}", dev)

    def batch(self, obs: Observation) -> PolicyBatch:
        """Observation -> batch-1 model inputs (validated; see :meth:`predict`)."""
        text = check_language(obs, self.config.encoder, self.config.text_dim)
        frames = {"overhead": obs.overhead, "gripper": obs.gripper}
        missing = [c for c in self.config.cameras if c not in frames]
        if missing:
            raise ObservationError(f"observation has no camera {missing}")
        images = np.stack(
            [
                prepare_image(decode_frame(frames[c]), self.config.image_size)
                for c in self.config.cameras
            ]
        )
        state = obs.follower.reshape(-1).astype(np.float32)
        state = (state - self.stats.state_mean) / self.stats.state_std
        as_t = lambda a: torch.from_numpy(np.array(a))[None].to(self.device)  # noqa: E731
        return PolicyBatch(as_t(state), as_t(images), None if text is None else as_t(text))

    @torch.inference_mode()
    def predict_normalised(self, batch: PolicyBatch) -> torch.Tensor:
        """Model output for ``batch``: (B, k, 15), normalised."""
        return self.model(batch)[0]

    def predict(self, obs: Observation) -> ActionChunk:
        """The next leader chunk for ``obs``: (k, 15) physical units, ``dt`` = config.dt.

        Raises:
            ObservationError: embedding missing or of the wrong dimension or encoder, or a frame
                that does not decode.
        """
        start = time.perf_counter()
        pred = self.predict_normalised(self.batch(obs))[0] * self._std + self._mean
        actions = pred.double().cpu().numpy()
        ms = (time.perf_counter() - start) * 1000.0
        return to_chunk(actions, obs, self.config.dt, self.model_id, self.encoder, ms)
