"""Training one configuration of ``bivla reproduce`` with the training API of ``bivla train``
(the same dataset loader, encoders and loop), so the tiny ``--quick`` model, which the
command line cannot describe, goes through the same code."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from services.evaluation.reproduce.plan import ModelPlan, Settings
from services.evaluation.trials.instructions import embed

OFFSETS = 10
"""DABI offsets (all ten: 10x augmentation, as the paper)."""
NOT_RECIPE = frozenset(
    {"steps", "batch_size", "seed", "threads", "device", "save_every", "log_every",
     "num_workers", "feature_cache_mb", "variant", "encoder", "text_dim"}
)  # fmt: skip
"""Fields left out of :func:`recipe`: in the training key already (steps, batch, seed,
variant, encoder), or how a run is executed rather than what it learns."""
ADDED_OFF = {"paint_balls": 0.0}
"""Fields added after records were made, at the value that trains as before they existed:
left out of :func:`recipe` at that value, so a new option that is off retrains nothing."""


def policy_config(model: ModelPlan, settings: Settings, text_dim: int) -> Any:
    """The :class:`~services.policy.configuration.PolicyConfig` of ``model``: the defaults of
    ``bivla train`` (its frozen blocks and decoder depth included) with ``settings.model`` on
    top."""
    from services.policy.configuration import PolicyConfig
    from services.policy.training.config import decoder_layers, frozen_blocks

    recipe = {"frozen_blocks": frozen_blocks(None), "n_decoder_layers": decoder_layers(None)}
    fields = {**recipe, **settings.model}
    fields.update(variant=model.variant, encoder=model.encoder, text_dim=text_dim)
    return PolicyConfig(**fields)  # type: ignore[arg-type]


def train_config(settings: Settings, seed: int = 0) -> Any:
    """The :class:`~services.policy.training.config.TrainConfig` of a reproduction's trainings:
    ``bivla train``'s defaults with the settings' steps, batch and threads, and ``seed``."""
    from services.policy.training.config import TrainConfig, default_lr_decay_steps

    return TrainConfig(
        steps=settings.steps, batch_size=settings.batch_size, seed=seed,
        save_every=max(1, min(500, settings.steps)), threads=settings.threads,
        lr_decay_steps=default_lr_decay_steps(settings.steps),  # as `bivla train` does
    )  # fmt: skip


def recipe(model: ModelPlan, settings: Settings) -> dict[str, Any]:
    """What ``model`` would be trained with, as plain JSON: every field of its model and
    training configurations but :data:`NOT_RECIPE` (and :data:`ADDED_OFF` ones when off).
    Part of a training stage's key, so a record made by an older recipe (another decoder
    depth, learning rate, augmentation...) does not count as done
    (``{"policy": {...}, "training": {...}}``)."""
    template = policy_config(model, settings, 1 if model.variant == "bi-vla" else 0)
    return configs_recipe(template, train_config(settings))


def configs_recipe(policy: Any, training: Any) -> dict[str, Any]:
    """The recipe of a model configuration and a training configuration (see :func:`recipe`)."""
    parts = {"policy": policy, "training": training}
    return {
        name: {
            k: v
            for k, v in dataclasses.asdict(part).items()
            if k not in NOT_RECIPE and not (k in ADDED_OFF and v == ADDED_OFF[k])
        }
        for name, part in parts.items()
    }


def train_command(model: ModelPlan, roots: Sequence[Path], settings: Settings, out: Path) -> str:
    """The ``bivla train`` command line that trains the same model (``--quick``'s tiny model
    has no command-line form: that is said instead)."""
    data = " ".join(f"--dataset {r}" for r in roots)
    encoder = f" --encoder {model.encoder}" if model.encoder else ""
    command = (
        f"bivla train {data} --variant {model.variant}{encoder} --out {out} "
        f"--steps {settings.steps} --batch-size {settings.batch_size} "
        f"--seed {model.seed} --threads {settings.threads}"
    )
    if settings.model:
        command += " [with the tiny model of --quick: training API only]"
    return command


def load_samples(
    model: ModelPlan, roots: Sequence[Path], settings: Settings
) -> tuple[Any, Any, list[str], dict[str, Any] | None]:
    """The DABI samples of ``roots`` (as ``bivla train`` loads them), their stats, their task
    strings and, for Bi-VLA, one embedding per task by the model's encoder."""
    from services.policy.data.dabi import load_dataset

    template = policy_config(model, settings, 1 if model.variant == "bi-vla" else 0)
    dataset, stats, tasks = load_dataset(
        roots, template.chunk_size, tuple(template.image_size), OFFSETS
    )
    embeddings = None
    if model.encoder is not None:
        embeddings = {task: embed(model.encoder, task) for task in tasks}
    return dataset, stats, tasks, embeddings


def train_model(
    model: ModelPlan, roots: Sequence[Path], settings: Settings, out: Path, resume: bool
) -> dict[str, Any]:
    """Train ``model`` on the datasets ``roots`` into ``out`` (``resume``: continue it).

    Returns:
        ``{"step", "loss", "samples", "episodes", "tasks", "command"}``.
    Raises:
        services.recorder.errors.DatasetError, services.policy.errors.PolicyConfigError: bad data
            or settings.
    """
    from services.policy.training.loop import train

    dataset, stats, tasks, embeddings = load_samples(model, roots, settings)
    dim = len(next(iter(embeddings.values()))) if embeddings else 0
    info = {"roots": [str(r) for r in roots], "tasks": tasks, "samples": len(dataset),
            "episodes": len(dataset.episodes)}  # fmt: skip
    config = policy_config(model, settings, dim)
    result = train(config, train_config(settings, model.seed), dataset, stats, embeddings, out,
                   resume=resume, dataset_info=info, progress=False)  # fmt: skip
    last = result.history[-1] if result.history else {}
    return {"step": result.step, "loss": last.get("loss"), "samples": len(dataset),
            "episodes": len(dataset.episodes), "tasks": tasks,
            "command": train_command(model, roots, settings, out)}  # fmt: skip
