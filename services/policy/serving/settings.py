"""Settings of the policy server (environment prefix ``BIVLA_POLICY_``)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.policy.runtime.names import RuntimeName


class PolicySettings(BaseSettings):
    """How the policy server runs.

    Attributes:
        checkpoint: checkpoint folder (``config.json``, ``model.safetensors``, ``stats.json``).
        device: ``auto`` (CUDA when present, else CPU), ``cpu`` or ``cuda``.
        threads: CPU threads of the runtime (the robot needs a core of its own on small
            machines).
        runtime: ``auto`` (OpenVINO on CPU, torch on CUDA; torch with a warning when the
            export fails), ``openvino`` (or fail) or ``torch`` (the reference).
        cache: folder of the OpenVINO exports (default ``$XDG_CACHE_HOME/bivla/policy`` or
            ``~/.cache/bivla/policy``).
        instance: replica id in ``bivla/alive/policy/<instance>`` (default: random).
    """

    model_config = SettingsConfigDict(env_prefix="BIVLA_POLICY_", extra="forbid")

    checkpoint: Path
    device: Literal["auto", "cpu", "cuda"] = "auto"
    threads: int = Field(1, ge=1, le=64)
    runtime: RuntimeName = "auto"
    cache: Path | None = None
    instance: str | None = None

    def torch_device(self) -> str:
        if self.device != "auto":
            return self.device
        import torch

        return "cuda" if torch.cuda.is_available() else "cpu"
