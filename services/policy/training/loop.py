"""The training loop: AdamW on L1 + KL, progress bar, JSONL log, periodic checkpoints, resume.

``train(...)`` is Zenoh- and CLI-independent; ``bivla train`` (:mod:`.cli`) wires it to the
DABI dataset and the language encoders.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bivla.code_version import code_commit
from bivla.folder_lock import holding
from services.policy.checkpoint import (
    Checkpoint,
    load_checkpoint,
    load_training_state,
    read_config,
    save_checkpoint,
    save_training_state,
)
from services.policy.configuration import PolicyConfig
from services.policy.data.samples import SampleDataset, StepSampler, as_list, collate
from services.policy.errors import BackboneWeightsError, PolicyConfigError
from services.policy.modeling.act import BiVLAModel, act_loss
from services.policy.modeling.backbone import packaged_lite0_weights
from services.policy.processing import NormStats
from services.policy.training.augmentation import augment
from services.policy.training.averaging import EMA_FOLDER, WeightAverage, start_average
from services.policy.training.code_history import CODE_KEY, code_history, recorded_history
from services.policy.training.config import TrainConfig
from services.policy.training.feature_cache import LowerFeatureCache
from services.policy.training.interrupt import StepInterrupt

log = logging.getLogger(__name__)
LOG_FILE = "train_log.jsonl"
KEPT_FOLDER = "steps"
"""Sub-folder of a run's output that holds the checkpoints kept with ``keep_every``."""


@dataclass
class TrainResult:
    """``step``: the last step done; ``history``: the logged rows (step, loss, l1, kl, ...)."""

    step: int
    history: list[dict[str, float]] = field(default_factory=list)
    out: Path | None = None


def pick_device(name: str) -> torch.device:
    """``auto`` -> cuda when available, else cpu."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise PolicyConfigError("device 'cuda' requested but torch sees no CUDA device")
    return torch.device(name)


def backbone_weights(config: PolicyConfig) -> str | None:
    """The state dict file a new model's backbone starts from (``None``: random init)."""
    if not config.pretrained:
        return None
    if config.backbone_weights:
        return config.backbone_weights
    if config.backbone == "efficientnet-lite0":
        return str(packaged_lite0_weights())
    raise BackboneWeightsError(
        f"{config.backbone}: no packaged weights; pass a state dict file as backbone_weights "
        "or set pretrained=False"
    )


def make_optimizer(model: BiVLAModel, train: TrainConfig) -> torch.optim.Optimizer:
    """AdamW with a smaller learning rate for the backbone's convolutions, in torch's fused
    kernel: the same update as the per-tensor loop, 3.2x faster on the idle CPU for the frozen-15
    model's 10 M trainable parameters (docs/experiments/2026-12-18-fused-adamw.md)."""
    backbone = [p for p in model.backbone.parameters() if p.requires_grad]
    ids = {id(p) for p in model.backbone.parameters()}
    rest = [p for p in model.parameters() if p.requires_grad and id(p) not in ids]
    groups = [{"params": rest, "lr": train.lr}]
    if backbone:
        groups.append({"params": backbone, "lr": train.lr_backbone})
    return torch.optim.AdamW(groups, lr=train.lr, weight_decay=train.weight_decay, fused=True)


def set_learning_rates(optimizer: torch.optim.Optimizer, train: TrainConfig, step: int) -> float:
    """Set the groups of :func:`make_optimizer` (transformer, then backbone) to their base
    rate times :meth:`TrainConfig.lr_scale` of ``step``; returns the scale. The bases come from
    ``train``, not the optimizer, so a resumed run takes the rates it was given."""
    scale = train.lr_scale(step)
    for group, base in zip(optimizer.param_groups, (train.lr, train.lr_backbone), strict=False):
        group["lr"] = base * scale
    return scale


_Start = tuple[PolicyConfig, NormStats, BiVLAModel, torch.optim.Optimizer, int]


def _start(
    config: PolicyConfig, stats: NormStats, train: TrainConfig, out: Path, resume: bool,
    device: torch.device,
) -> _Start:  # fmt: skip
    """Build a fresh model or restore one (with optimizer, RNG, step and the normalisation it
    was trained with) from ``out``."""
    if resume and (out / "config.json").exists():
        ckpt = load_checkpoint(out)
        model = BiVLAModel(ckpt.config).to(device)
        model.load_state_dict(ckpt.weights)
        optimizer = make_optimizer(model, train)
        step = load_training_state(out, optimizer)
        log.info("resuming %s at step %d", out, step)
        return ckpt.config, ckpt.stats, model, optimizer, step
    torch.manual_seed(train.seed)
    model = BiVLAModel(config, backbone_weights(config)).to(device)
    return config, stats, model, make_optimizer(model, train), 0


def _fine_tune(source: Checkpoint, train: TrainConfig, device: torch.device) -> _Start:
    """A model with ``source``'s config and weights (float16 ones cast to float32), a fresh
    optimizer and step 0: a new run that starts where another one ended."""
    torch.manual_seed(train.seed)
    model = BiVLAModel(source.config).to(device)
    model.load_state_dict(source.weights)
    return source.config, source.stats, model, make_optimizer(model, train), 0


def _describe(source: Checkpoint | None) -> dict[str, Any] | None:
    """What ``config.json`` records of a fine-tune's source under ``init_from``."""
    return None if source is None else {"model_hash": source.model_hash, "step": source.step}


def _source_of(out: Path) -> dict[str, Any] | None:
    """The ``init_from`` record of the run in ``out`` (kept when that run is resumed)."""
    if not (out / "config.json").exists():
        return None
    return read_config(out)[1].get("init_from")


def autocast_dtype(precision: str, device: torch.device) -> torch.dtype | None:
    """The autocast dtype of a run: ``auto`` is bfloat16 on CUDA and on a CPU with native
    bf16 (with the frozen-15 recipe 1.35x the samples/s of float32 here, the same training L1
    on one seed: docs/experiments/2026-12-18-bf16-training.md), float32 (none) elsewhere, where
    bf16 is emulated and slower."""
    native = device.type == "cuda" or (device.type == "cpu" and cpu_has_native_bf16())
    if precision == "bf16" or (precision == "auto" and native):
        return torch.bfloat16
    return None


def cpu_has_native_bf16() -> bool:
    """Whether this CPU computes bfloat16 matrix products natively (AMX or AVX-512 BF16)."""
    probes = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")  # torch.cpu, private
    return any(bool(getattr(torch.cpu, name, lambda: False)()) for name in probes)


def _step(
    model: BiVLAModel,
    optimizer: torch.optim.Optimizer,
    batch: Any,
    clip: float,
    dtype: torch.dtype | None = None,
) -> dict:
    """One optimizer step on ``batch``; the forward pass under autocast to ``dtype`` (the
    loss in float32), or in float32 when ``None``."""
    device = batch.state.device.type
    with torch.autocast(device, dtype=dtype or torch.bfloat16, enabled=dtype is not None):
        pred, dist = model(batch)
    dist = None if dist is None else (dist[0].float(), dist[1].float())
    losses = act_loss(pred.float(), batch, dist, model.config.kl_weight)
    optimizer.zero_grad(set_to_none=True)
    losses["loss"].backward()
    if clip > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
    optimizer.step()
    return {k: float(v.detach()) for k, v in losses.items()}


def feature_cache(model: BiVLAModel, train: TrainConfig) -> LowerFeatureCache | None:
    """The per-frame cache of the frozen lower trunk, when the model has one and the images are
    not augmented (see :mod:`services.policy.training.feature_cache`)."""
    if model.config.frozen_blocks == 0 or train.feature_cache_mb == 0:
        return None
    if train.image_shift or train.paint_balls:
        log.info("feature cache off: image_shift or paint_balls change the images every step")
        return None
    return LowerFeatureCache(model.backbone, train.feature_cache_mb)


def _check_embeddings(config: PolicyConfig, embeddings: Mapping[str, np.ndarray] | None) -> None:
    """Every task embedding has the model's text dimension (bi-vla)."""
    if not config.use_language:
        return
    bad = {
        t: np.shape(v) for t, v in (embeddings or {}).items() if np.shape(v) != (config.text_dim,)
    }
    if bad or not embeddings:
        raise PolicyConfigError(
            f"model expects {config.text_dim}-d embeddings from {config.encoder!r}; "
            f"got {bad or 'none'}"
        )


def _plot(out: Path, title: str) -> None:
    from services.policy.training.plot import plot_loss

    if (out / LOG_FILE).stat().st_size:
        plot_loss(out / LOG_FILE, out / "loss.png", title)


def _trim_log(path: Path, step: int) -> None:
    """Drop logged rows past ``step`` (a run that stopped after its last checkpoint) and any
    line a crash cut short: the resumed run logs those steps again, one row per step."""
    if not path.exists():
        return
    lines = path.read_text().splitlines()
    kept = [line for line in lines if _logged_step(line) <= step]
    if len(kept) != len(lines):
        path.write_text("".join(line + "\n" for line in kept))


def _logged_step(line: str) -> float:
    """The step of one log row; ``inf`` (dropped) for a line that is not a JSON object."""
    try:
        row = json.loads(line)
    except json.JSONDecodeError:
        return math.inf
    return float(row.get("step", math.inf)) if isinstance(row, dict) else math.inf


def _loader(dataset: SampleDataset, train: TrainConfig, start: int) -> torch.utils.data.DataLoader:
    sampler = StepSampler(len(dataset), train.batch_size, train.seed, start, train.steps)
    return torch.utils.data.DataLoader(
        dataset, batch_sampler=sampler, collate_fn=as_list, num_workers=train.num_workers,
        generator=torch.Generator().manual_seed(train.seed + start),  # not the global RNG
    )  # fmt: skip


def train(
    config: PolicyConfig, train_config: TrainConfig, dataset: SampleDataset, stats: NormStats,
    embeddings: Mapping[str, np.ndarray] | None, out: Path, *, resume: bool = False,
    dataset_info: dict[str, Any] | None = None, progress: bool = True,
    init_from: Checkpoint | None = None,
) -> TrainResult:  # fmt: skip
    """Train (or resume) a policy into the checkpoint folder ``out``.

    Args:
        config: model config (ignored when resuming or with ``init_from``: the checkpoint's
            is used).
        dataset: DABI samples; ``stats``: their normalisation stats (ignored when resuming or
            with ``init_from``: the checkpoint's are used, its weights expect them).
        embeddings: task string -> (D,) float32 embedding (bi-vla), ``None`` for bi-act.
        dataset_info: what to record about the data in ``config.json``.
        init_from: fine-tune: start from this checkpoint's weights with a fresh optimizer at
            step 0 (not with ``resume``, which continues ``out``'s own run).
    Returns:
        the last step and the logged loss history (also in ``out/train_log.jsonl``).
    """
    out = Path(out)
    if resume and init_from is not None:
        raise PolicyConfigError("resume and init_from exclude each other: resume continues out")
    with holding(out, "bivla train"):  # two runs into one folder would save over each other
        return _train_held(config, train_config, dataset, stats, embeddings, out, resume,
                           dataset_info, progress, init_from)  # fmt: skip


def _train_held(
    config: PolicyConfig, train_config: TrainConfig, dataset: SampleDataset, stats: NormStats,
    embeddings: Mapping[str, np.ndarray] | None, out: Path, resume: bool,
    dataset_info: dict[str, Any] | None, progress: bool, init_from: Checkpoint | None,
) -> TrainResult:  # fmt: skip
    """:func:`train`, with ``out`` held by this process."""
    torch.set_num_threads(max(1, min(train_config.threads, os.cpu_count() or 1)))
    device = pick_device(train_config.device)
    out.mkdir(parents=True, exist_ok=True)
    if not resume and (out / "config.json").exists():
        raise PolicyConfigError(f"{out} already holds a checkpoint: pass resume or another out")
    source = _source_of(out) if resume else _describe(init_from)
    if init_from is None:
        config, stats, model, optimizer, step = _start(
            config, stats, train_config, out, resume, device
        )
    else:
        config, stats, model, optimizer, step = _fine_tune(init_from, train_config, device)
    _check_embeddings(config, embeddings)
    run = _Run(model, optimizer, config, stats, train_config, out)
    run.average = start_average(model, train_config.ema_decay, out, step)
    run.features = feature_cache(model, train_config)
    run.dtype = autocast_dtype(train_config.precision, device)
    run.info = {"dataset": dataset_info or {}, "training": asdict(train_config)}
    previous = recorded_history(out) if resume else []
    run.info[CODE_KEY] = code_history(previous, step, code_commit())
    if source is not None:
        run.info["init_from"] = source
    model.train()
    _trim_log(out / LOG_FILE, step)
    with (out / LOG_FILE).open("a") as logf:
        step = run.loop(_loader(dataset, train_config, step), embeddings, step, logf, progress)
    return TrainResult(step, run.history, out)


@dataclass
class _Run:
    model: BiVLAModel
    optimizer: torch.optim.Optimizer
    config: PolicyConfig
    stats: NormStats
    train: TrainConfig
    out: Path
    info: dict[str, Any] = field(default_factory=dict)
    history: list[dict[str, float]] = field(default_factory=list)
    average: WeightAverage | None = None
    features: LowerFeatureCache | None = None
    dtype: torch.dtype | None = None  # autocast of the forward pass (None: float32)
    step: int = 0  # the last step done
    saved_step: int = 0  # the step the checkpoint in ``out`` holds

    def loop(self, loader: Any, embeddings: Any, step: int, logf: Any, progress: bool) -> int:
        """Run the remaining steps; log every ``log_every``, save every ``save_every``."""
        from tqdm import tqdm

        bar = tqdm(total=self.train.steps, initial=step, disable=not progress, unit="step")
        self.saved_step = step
        interrupt = StepInterrupt()
        try:
            with interrupt:
                return self._steps(loader, embeddings, step, logf, bar, interrupt)
        except KeyboardInterrupt:
            if self.step > self.saved_step and not interrupt.mid_step:
                self.save(self.step)  # keep what was trained: --resume continues here
            log.warning("interrupted at step %d; %s holds step %d", self.step, self.out,
                        self.saved_step)  # fmt: skip
            raise
        finally:
            bar.close()

    def _report(self, step: int, loss: float, samples_per_s: float) -> None:
        """One progress line: step, loss, samples/s and the minutes left at that rate."""
        left_s = (self.train.steps - step) * self.train.batch_size / max(samples_per_s, 1e-9)
        log.info("step %d/%d: loss %.4f, %.1f samples/s, ~%.0f min left", step,
                 self.train.steps, loss, samples_per_s, left_s / 60)  # fmt: skip

    def save(self, step: int) -> None:
        """The resumable checkpoint in ``out``: weights, their average, optimizer state."""
        self._write_weights(self.out, step)
        save_training_state(self.out, self.optimizer, step)
        self.saved_step = step
        _plot(self.out, f"{self.config.variant} step {step}")

    def keep(self, step: int) -> None:
        """Write the weights (and their average) of ``step`` to ``out/steps/NNNNNN``."""
        self._write_weights(self.out / KEPT_FOLDER / f"{step:06d}", step)

    def _write_weights(self, folder: Path, step: int) -> None:
        save_checkpoint(folder, self.model, self.config, self.stats, step, self.info)
        if self.average is not None:
            save_checkpoint(folder / EMA_FOLDER, self.average.model, self.config, self.stats,
                            step, self.info)  # fmt: skip

    def _steps(
        self, loader: Any, embeddings: Any, step: int, logf: Any, bar: Any, interrupt: StepInterrupt
    ) -> int:
        device = next(self.model.parameters()).device
        tick, done = time.perf_counter(), 0
        self.step = step
        for samples in loader:
            batch = collate(samples, self.config, self.stats, embeddings, device)
            batch = augment(batch, self.train)
            if self.features is not None:
                batch.features = self.features.features(samples, batch.images)
            lr_scale = set_learning_rates(self.optimizer, self.train, step)
            losses = _step(self.model, self.optimizer, batch, self.train.grad_clip, self.dtype)
            if self.average is not None:
                self.average.update(self.model)
            step, done = step + 1, done + len(samples)
            self.step = step
            rate = done / max(time.perf_counter() - tick, 1e-9)
            bar.update(1)
            bar.set_postfix(loss=f"{losses['loss']:.4f}", samples_s=f"{rate:.1f}")
            last = step == self.train.steps
            if step % self.train.log_every == 0 or last:
                row = {"step": step, **losses, "lr": self.train.lr * lr_scale,
                       "samples_per_s": rate, "time": time.time()}  # fmt: skip
                if self.features is not None:
                    row["feature_cache_hit_rate"] = self.features.hit_rate()
                self.history.append(row)
                logf.write(json.dumps(row) + "\n")
                logf.flush()
            if step % self.train.save_every == 0 or last:
                self.save(step)
                if bar.disable:  # no bar (a log file, a child job): one line per save instead
                    self._report(step, losses["loss"], rate)
            if self.train.keep_every and step % self.train.keep_every == 0:
                self.keep(step)
            interrupt.check()
        return step
