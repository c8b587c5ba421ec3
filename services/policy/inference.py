"""``Policy.load(dir).predict(observation) -> ActionChunk``: the model behind one call, no Zenoh.

The CVAE latent is z = 0 at inference (as ACT). Outputs are de-normalised to physical units:
leader angle (rad; m), velocity (rad/s; m/s), torque (N*m; N) in ``STATE_NAMES`` order. The
forward pass runs on a :mod:`runtime <services.policy.runtime.backends>` (OpenVINO on CPU by
default, torch as the reference); :meth:`Policy.predict_many` answers several observations in
one pass.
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
from services.policy.runtime.backends import Runtime, TorchRuntime, open_runtime
from services.policy.runtime.export import ExportKey, config_digest

Inputs = tuple[np.ndarray, np.ndarray, "np.ndarray | None"]
"""A prepared observation: normalised state (15,), images (N_cam, 3, H, W) in [0, 1] and the
embedding (D,) or ``None``."""


class Policy:
    """A loaded policy in eval mode.

    Attributes:
        config: the model config. stats: normalisation stats. model_id: ``name-hash`` of the
        weights. encoder: the text encoder name (``None`` for bi-act). device: torch device.
        runtime: what runs the forward pass (torch unless given). weights_sha256: sha256 of
        the checkpoint's weights file ("" for a model built in memory).
    """

    def __init__(
        self,
        model: BiVLAModel,
        stats: NormStats,
        model_id: str,
        device: torch.device,
        runtime: Runtime | None = None,
    ) -> None:
        self.model = model.eval()
        self.runtime: Runtime = runtime or TorchRuntime(self.model, device)
        self.weights_sha256 = ""
        self.config: PolicyConfig = model.config
        self.stats = stats
        self.model_id = model_id
        self.device = device

    @property
    def encoder(self) -> str | None:
        return self.config.encoder

    @classmethod
    def load(
        cls,
        folder: str | Path,
        device: str = "cpu",
        threads: int | None = 1,
        runtime: str = "auto",
        cache_root: Path | None = None,
    ) -> Policy:
        """Load a checkpoint folder (``config.json``, ``model.safetensors``, ``stats.json``)
        onto the runtime ``runtime`` (``auto``, ``openvino``, ``torch``; see
        :func:`~services.policy.runtime.backends.open_runtime`); ``cache_root``: where exports live.

        Raises:
            CheckpointError: unreadable or inconsistent files. PolicyConfigError: bad runtime.
            ExportError: ``runtime="openvino"`` and no trustworthy export can be made.
        """
        count = max(1, min(threads or 1, os.cpu_count() or 1))
        if threads:
            torch.set_num_threads(count)
        policy = cls.from_checkpoint(load_checkpoint(Path(folder)), Path(folder).name, device)
        key = ExportKey(policy.weights_sha256, config_digest(policy.config))
        policy.runtime = open_runtime(runtime, policy.model, key, policy.device, count, cache_root)
        return policy

    @classmethod
    def from_checkpoint(cls, ckpt: Checkpoint, name: str, device: str = "cpu") -> Policy:
        """A torch-runtime policy of ``ckpt`` (see :meth:`load` for the others)."""
        model = BiVLAModel(ckpt.config)
        missing, unexpected = model.load_state_dict(ckpt.weights, strict=False)
        if missing or unexpected:
            raise CheckpointError(
                f"weights do not fit the config: missing {missing[:5]}, unexpected {unexpected[:5]}"
            )
        dev = torch.device(device)
        policy = cls(model.to(dev), ckpt.stats, f"{name}-{ckpt.model_hash}", dev)
        policy.weights_sha256 = ckpt.weights_sha256
        return policy

    def prepare(self, obs: Observation) -> Inputs:
        """Observation -> model :data:`Inputs`, validated (see :meth:`predict`)."""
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
        return state.astype(np.float32), images, text

    def batch(self, obs: Observation) -> PolicyBatch:
        """Observation -> batch-1 model inputs as tensors on the device."""
        state, images, text = self.prepare(obs)
        as_t = lambda a: torch.from_numpy(np.array(a))[None].to(self.device)  # noqa: E731
        return PolicyBatch(as_t(state), as_t(images), None if text is None else as_t(text))

    def predict_normalised(self, batch: PolicyBatch) -> torch.Tensor:
        """Model output for ``batch`` on the runtime: (B, k, 15), normalised, on the CPU."""
        as_np = lambda t: None if t is None else t.detach().cpu().numpy()  # noqa: E731
        return torch.from_numpy(
            self.runtime.run(as_np(batch.state), as_np(batch.images), as_np(batch.text))
        )

    def predict(self, obs: Observation) -> ActionChunk:
        """The next leader chunk for ``obs``: (k, 15) physical units, ``dt`` = config.dt.

        Raises:
            ObservationError: embedding missing or of the wrong dimension or encoder, or a frame
                that does not decode.
        """
        return self.predict_many([obs])[0]

    def predict_many(self, observations: list[Observation]) -> list[ActionChunk]:
        """One chunk per observation, from one forward pass of batch ``len(observations)``.

        Each chunk's ``inference_ms`` is the whole call's. Raises as :meth:`predict` on the
        first observation that does not fit.
        """
        start = time.perf_counter()
        prepared = [(obs, self.prepare(obs)) for obs in observations]
        return self.predict_prepared(prepared, start)

    def predict_prepared(
        self, prepared: list[tuple[Observation, Inputs]], start: float | None = None
    ) -> list[ActionChunk]:
        """Chunks of observations given by :meth:`prepare`, in one forward pass;
        ``inference_ms`` counts from ``start`` (``time.perf_counter()``; default now)."""
        start = time.perf_counter() if start is None else start
        observations = [obs for obs, _ in prepared]
        states, images, texts = zip(*(inputs for _, inputs in prepared), strict=True)
        text = None if texts[0] is None else np.stack(texts)
        out = self.runtime.run(np.stack(states), np.stack(images), text)
        actions = (out * self.stats.action_std + self.stats.action_mean).astype(np.float64)
        ms = (time.perf_counter() - start) * 1000.0
        return [
            to_chunk(rows, obs, self.config.dt, self.model_id, self.encoder, ms)
            for rows, obs in zip(actions, observations, strict=True)
        ]
