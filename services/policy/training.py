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

from services.policy.augmentation import (
    MAX_IMAGE_SHIFT,
    MAX_STATE_DROPOUT,
    MAX_STATE_NOISE,
    drop_state,
    perturb_state,
    shift_images,
)
from services.policy.averaging import EMA_FOLDER, WeightAverage, start_average
from services.policy.checkpoint import (
    Checkpoint,
    load_checkpoint,
    load_training_state,
    read_config,
    save_checkpoint,
    save_training_state,
)
from services.policy.configuration import PolicyConfig
from services.policy.data import SampleDataset, StepSampler, as_list, collate
from services.policy.errors import BackboneWeightsError, PolicyConfigError
from services.policy.interrupt import StepInterrupt
from services.policy.modeling.act import BiVLAModel, act_loss
from services.policy.modeling.backbone import packaged_lite0_weights
from services.policy.processing import NormStats

log = logging.getLogger(__name__)
LOG_FILE = "train_log.jsonl"
KEPT_FOLDER = "steps"
"""Sub-folder of a run's output that holds the checkpoints kept with ``keep_every``."""


DECAY_SHARE = 0.25
"""``bivla train`` decays the learning rates over this share of the steps unless told: the
shipped checkpoint's recipe (4000 constant + 1200 decayed steps). Measured: the same run at
4000 steps without decay picked no ball in 20 Two-Target Up trials; after the decay it placed
12 of 20 (model card of ``checkpoints/bi-vla-default``)."""


def default_lr_decay_steps(steps: int) -> int:
    """The decay length ``bivla train`` uses for a run of ``steps`` steps."""
    return int(steps * DECAY_SHARE)


@dataclass
class TrainConfig:
    """Optimisation settings (saved in ``config.json`` under ``training``).

    Attributes:
        steps: total optimizer steps (a resumed run continues up to this).
        batch_size: samples per step. lr: transformer/head/FiLM learning rate.
        lr_backbone: EfficientNet learning rate (ACT: 1e-5). weight_decay: AdamW decay.
        grad_clip: max gradient norm (0: off). seed: model init, sampling, dropout.
        save_every, log_every: in steps. num_workers: DataLoader workers (0: main process).
        device: ``auto`` (cuda when available, else cpu), ``cpu`` or ``cuda``.
        threads: torch CPU threads.
        lr_decay_steps: over the last this many steps (of ``steps``) every learning rate falls
            along a half cosine to ``lr_min_ratio`` times its value (0: constant). Computed from
            the absolute step, so a resumed run with a larger ``steps`` decays its new tail.
        state_noise: standard deviation of Gaussian noise added to every sample's normalised
            follower state (units of the dataset's per-channel std; 0: off). The targets stay
            clean: meant to teach the policy to steer back to the demonstrations from a state a
            little off them rather than follow its own drift. On the shipped run's data it did
            not help (measured in services/policy/README.md).
        state_dropout: probability with which a training sample's whole normalised follower
            state is replaced by 0 (the dataset mean; the targets stay clean; 0: off). Meant
            against the policy following its own joint-state drift (copycat) instead of
            correcting it from the images: on those samples the images and the instruction are
            all it has. On the seeds 0-2 data 0.5 raised Two-Source and broke Two-Target
            (measured in services/policy/README.md).
        image_shift: random translation of every training image by up to this many pixels
            in x and y (edge pixels repeated; each sample and camera its own shift; 0: off):
            the random-shift augmentation of DrQ, so the policy reads where the ball and the
            gripper are from the picture rather than from the exact pixels of the demos. On the
            shipped run's data 4 px raised Two-Target and lowered Two-Source (measured in
            services/policy/README.md).
        ema_decay: keep an exponential moving average of the weights with this decay and save
            it as the checkpoint ``out/ema`` beside the trained weights (0: off; 0.999 spans
            about the last 1000 steps). See :mod:`services.policy.averaging`.
        keep_every: also keep the weights (and their average) of every this many steps as a
            checkpoint of their own, ``out/steps/NNNNNN`` (and ``.../ema``), so checkpoints along
            one run can be evaluated and compared afterwards (0: off). Weights only: a run
            resumes from ``out``, not from these.
    """

    steps: int = 3000
    batch_size: int = 8
    lr: float = 1e-4
    lr_backbone: float = 1e-5
    weight_decay: float = 1e-4
    grad_clip: float = 10.0
    seed: int = 0
    save_every: int = 500
    log_every: int = 10
    num_workers: int = 0
    device: str = "auto"
    threads: int = 1
    lr_decay_steps: int = 0
    lr_min_ratio: float = 0.05
    state_noise: float = 0.0
    state_dropout: float = 0.0
    image_shift: int = 0
    ema_decay: float = 0.0
    keep_every: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.image_shift <= MAX_IMAGE_SHIFT:
            raise PolicyConfigError(
                f"image_shift={self.image_shift}: must be in [0, {MAX_IMAGE_SHIFT}] px"
            )
        if not 0.0 <= self.state_noise <= MAX_STATE_NOISE:
            raise PolicyConfigError(
                f"state_noise={self.state_noise}: must be in [0, {MAX_STATE_NOISE}] (dataset stds)"
            )
        if not 0.0 <= self.state_dropout <= MAX_STATE_DROPOUT:
            raise PolicyConfigError(
                f"state_dropout={self.state_dropout}: must be in [0, {MAX_STATE_DROPOUT}]"
            )
        if not 0 <= self.lr_decay_steps <= self.steps:
            raise PolicyConfigError(
                f"lr_decay_steps={self.lr_decay_steps}: must be in [0, steps={self.steps}]"
            )
        if not (self.ema_decay == 0.0 or 0.0 < self.ema_decay < 1.0):
            raise PolicyConfigError(f"ema_decay={self.ema_decay}: must be 0 (off) or in (0, 1)")
        if self.keep_every < 0:
            raise PolicyConfigError(f"keep_every={self.keep_every}: must be >= 0 (0: off)")
        if not 0.0 <= self.lr_min_ratio <= 1.0:
            raise PolicyConfigError(f"lr_min_ratio={self.lr_min_ratio}: must be in [0, 1]")

    def lr_scale(self, step: int) -> float:
        """Multiplier of every base learning rate for optimizer step ``step`` (0-based)."""
        start = self.steps - self.lr_decay_steps
        if self.lr_decay_steps == 0 or step < start:
            return 1.0
        progress = min(1.0, (step - start + 1) / self.lr_decay_steps)
        cosine = 0.5 * (1.0 + math.cos(math.pi * progress))
        return self.lr_min_ratio + (1.0 - self.lr_min_ratio) * cosine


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
    """AdamW with a smaller learning rate for the backbone's convolutions."""
    backbone = [p for p in model.backbone.parameters() if p.requires_grad]
    ids = {id(p) for p in model.backbone.parameters()}
    rest = [p for p in model.parameters() if p.requires_grad and id(p) not in ids]
    groups = [{"params": rest, "lr": train.lr}]
    if backbone:
        groups.append({"params": backbone, "lr": train.lr_backbone})
    return torch.optim.AdamW(groups, lr=train.lr, weight_decay=train.weight_decay)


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


def _step(model: BiVLAModel, optimizer: torch.optim.Optimizer, batch: Any, clip: float) -> dict:
    pred, dist = model(batch)
    losses = act_loss(pred, batch, dist, model.config.kl_weight)
    optimizer.zero_grad(set_to_none=True)
    losses["loss"].backward()
    if clip > 0:
        torch.nn.utils.clip_grad_norm_(model.parameters(), clip)
    optimizer.step()
    return {k: float(v.detach()) for k, v in losses.items()}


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
    from services.policy.plot import plot_loss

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
    torch.set_num_threads(max(1, min(train_config.threads, os.cpu_count() or 1)))
    device = pick_device(train_config.device)
    out = Path(out)
    if resume and init_from is not None:
        raise PolicyConfigError("resume and init_from exclude each other: resume continues out")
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
    run.info = {"dataset": dataset_info or {}, "training": asdict(train_config)}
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
            batch = perturb_state(batch, self.train.state_noise)
            batch = drop_state(batch, self.train.state_dropout)
            batch = shift_images(batch, self.train.image_shift)
            lr_scale = set_learning_rates(self.optimizer, self.train, step)
            losses = _step(self.model, self.optimizer, batch, self.train.grad_clip)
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
                self.history.append(row)
                logf.write(json.dumps(row) + "\n")
                logf.flush()
            if step % self.train.save_every == 0 or last:
                self.save(step)
            if self.train.keep_every and step % self.train.keep_every == 0:
                self.keep(step)
            interrupt.check()
        return step
