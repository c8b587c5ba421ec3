"""Checkpoint folders: ``config.json``, ``model.safetensors``, ``stats.json``, training state.

No pickle anywhere: tensors go to safetensors, everything else to JSON. Files are written to a
temporary name and renamed, so a crash mid-save leaves the previous checkpoint readable.

Layout of ``config.json``: ``{"format", "model": PolicyConfig, "dataset": {...},
"training": {...}, "code": [...], "step"}`` (``code``: the commits that trained the weights,
:mod:`services.policy.training.code_history`). ``training_state.safetensors`` holds the
optimizer tensors and the torch RNG state; ``training_state.json`` the optimizer's param groups
and the step.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from services.policy.configuration import PolicyConfig
from services.policy.errors import CheckpointError, PolicyConfigError
from services.policy.processing import NormStats

FORMAT = "bivla-policy/1"
CONFIG, MODEL, STATS = "config.json", "model.safetensors", "stats.json"
STATE_TENSORS, STATE_JSON = "training_state.safetensors", "training_state.json"


@dataclass
class Checkpoint:
    """A loaded checkpoint. ``weights``: the model's state dict (CPU tensors)."""

    config: PolicyConfig
    stats: NormStats
    weights: dict[str, torch.Tensor]
    step: int = 0
    info: dict[str, Any] = field(default_factory=dict)
    model_hash: str = ""
    weights_sha256: str = ""


def _replace(path: Path, write: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def _write_json(path: Path, data: Any) -> None:
    _replace(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1)))


def save_checkpoint(
    folder: Path, model: torch.nn.Module, config: PolicyConfig, stats: NormStats,
    step: int, info: dict[str, Any] | None = None,
) -> None:  # fmt: skip
    """Write model, config and stats of ``model`` at training ``step`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    weights = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    _replace(folder / MODEL, lambda tmp: save_file(weights, str(tmp)))
    _replace(folder / STATS, stats.save)
    info = dict(info or {})
    meta = {"format": FORMAT, "model": config.to_dict(), "step": step, **info}
    _write_json(folder / CONFIG, meta)


def file_hash(path: Path, length: int = 10) -> str:
    """sha256 of a file, hex, cut to ``length`` (10 identifies the weights in ``model_id``)."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:length]


def read_config(folder: Path) -> tuple[PolicyConfig, dict[str, Any]]:
    """The model config and the rest of ``config.json``."""
    path = folder / CONFIG
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"no readable {CONFIG} in {folder}: {exc}") from exc
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    try:
        return PolicyConfig.from_dict(meta.pop("model")), meta
    except (PolicyConfigError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{path}: bad model config: {exc}") from exc


def load_checkpoint(folder: Path) -> Checkpoint:
    """Read a checkpoint folder written by :func:`save_checkpoint`."""
    folder = Path(folder)
    config, meta = read_config(folder)
    try:
        weights = load_file(str(folder / MODEL))
    except (OSError, SafetensorError) as exc:
        raise CheckpointError(f"cannot read {folder / MODEL}: {exc}") from exc
    stats = NormStats.load(folder / STATS)
    step = int(meta.pop("step", 0))
    digest = file_hash(folder / MODEL, 64)
    return Checkpoint(config, stats, weights, step, meta, digest[:10], digest)


def save_training_state(folder: Path, optimizer: torch.optim.Optimizer, step: int) -> None:
    """Optimizer state, torch RNG and ``step``, for ``--resume``."""
    state = optimizer.state_dict()
    tensors: dict[str, torch.Tensor] = {"rng.torch": torch.get_rng_state()}
    scalars: dict[str, Any] = {}
    for pid, values in state["state"].items():
        for name, value in values.items():
            if isinstance(value, torch.Tensor):
                tensors[f"state.{pid}.{name}"] = value.detach().cpu().contiguous()
            else:
                scalars[f"{pid}.{name}"] = value
    _replace(folder / STATE_TENSORS, lambda tmp: save_file(tensors, str(tmp)))
    data = {"step": step, "param_groups": state["param_groups"], "scalars": scalars}
    _write_json(folder / STATE_JSON, data)


def load_training_state(folder: Path, optimizer: torch.optim.Optimizer) -> int:
    """Restore optimizer and RNG from ``folder``; returns the step the state was saved at."""
    try:
        tensors = load_file(str(folder / STATE_TENSORS))
        data = json.loads((folder / STATE_JSON).read_text())
    except (OSError, SafetensorError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"cannot resume from {folder}: {exc}") from exc
    state: dict[int, dict[str, Any]] = {}
    for key, value in tensors.items():
        if key.startswith("state."):
            _, pid, name = key.split(".", 2)
            state.setdefault(int(pid), {})[name] = value
    for key, value in data["scalars"].items():
        pid, name = key.split(".", 1)
        state.setdefault(int(pid), {})[name] = value
    # The saved groups bring back the rates and the decay; how the update is computed (fused,
    # foreach) is this run's, so a state saved by the per-tensor loop resumes in the fused kernel.
    groups = [dict(saved) for saved in data["param_groups"]]
    for saved, ours in zip(groups, optimizer.param_groups, strict=False):
        saved.update({k: ours[k] for k in ("fused", "foreach") if k in ours})
    try:
        optimizer.load_state_dict({"state": state, "param_groups": groups})
    except (ValueError, KeyError) as exc:
        raise CheckpointError(f"{folder}: optimizer state does not fit this model: {exc}") from exc
    torch.set_rng_state(tensors["rng.torch"])
    return int(data["step"])


def export_checkpoint(source: Path, target: Path, half: bool = True) -> Path:
    """Copy a checkpoint for shipping: config, stats and weights, no training state.

    ``half`` stores floating-point weights as float16 (half the size); loading casts them back
    to the model's float32 (``load_state_dict`` copies with conversion), so predictions differ
    only by float16 rounding. Returns the written weights file.
    """
    ckpt = load_checkpoint(source)
    target.mkdir(parents=True, exist_ok=True)
    weights = {
        name: (tensor.half() if half and tensor.is_floating_point() else tensor).contiguous()
        for name, tensor in ckpt.weights.items()
    }
    _replace(target / MODEL, lambda tmp: save_file(weights, str(tmp)))
    _replace(target / STATS, ckpt.stats.save)
    meta = {
        "format": FORMAT,
        "model": ckpt.config.to_dict(),
        "step": ckpt.step,
        **ckpt.info,
        "exported_from": str(source),
        "weights_dtype": "float16" if half else "float32",
    }
    _write_json(target / CONFIG, meta)
    return target / MODEL
