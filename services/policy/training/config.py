"""Optimisation settings of a training run: :class:`TrainConfig` (saved in ``config.json``
under ``training``) and its learning-rate schedule.

Settings only: ``bivla train`` builds one from its flags before any data is read, so a bad flag
fails at once, naming the field and the value. The loop that uses them is :mod:`.loop`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from services.policy.errors import PolicyConfigError
from services.policy.training.augmentation import (
    MAX_IMAGE_SHIFT,
    MAX_STATE_DROPOUT,
    MAX_STATE_NOISE,
)

RECIPE_FROZEN_BLOCKS = 15
"""``bivla train``'s ``frozen_blocks`` for a new model: all but the last backbone block keep
their pretrained weights (no FiLM there) and their output is computed once per frame. On 2
training seeds x 2 tasks x 100 trials it placed more than the paper's FiLM in every block (0),
at 3x the samples/s (docs/experiments/2026-12-18-frozen15-default.md)."""


RECIPE_DECODER_LAYERS = 7
"""``bivla train``'s ``n_decoder_layers`` for a new model (:class:`PolicyConfig`'s default).
One layer (LeRobot's ACT default) halves a training step but placed 26 points less on 2 training
seeds x 2 tasks x 100 trials (docs/experiments/2026-12-18-decoder-depth.md)."""


def frozen_blocks(given: int | None) -> int:
    """A new model's ``frozen_blocks``: ``given``, else :data:`RECIPE_FROZEN_BLOCKS`."""
    return RECIPE_FROZEN_BLOCKS if given is None else given


def decoder_layers(given: int | None) -> int:
    """A new model's ``n_decoder_layers``: ``given``, else :data:`RECIPE_DECODER_LAYERS`."""
    return RECIPE_DECODER_LAYERS if given is None else given


RECIPE_STEPS = 8000
"""``bivla train``'s ``--steps`` (the rates decayed over the last quarter): on the 12
demonstrations of both tasks it placed more than 5200 steps on 2 training seeds x 2 tasks x 100
trials, 68.2 % against 61.5 % (docs/experiments/2026-12-18-steps8000.md); 3000 steps, the
default before, was never evaluated."""


RECIPE_IMAGE_SHIFT = 4
RECIPE_STATE_DROPOUT = 0.25
"""``bivla train``'s ``--image-shift`` (px) and ``--state-dropout``, together: trained per task
on the paper's budget (3 Up + 3 Down) on 2 seeds, they placed 198 of 200 on Two-Target against
149 without, 190 against 127 on Two-Source and 71 against 23 on Three-ball (selection seeds
500-549; docs/experiments/2026-12-18-shift-dropout.md). Each alone traded one task for the
other (docs/experiments/2026-12-17-training-augmentations.md). The price: the frozen trunk's
feature cache is off (the images change every step)."""

RECIPE_PAINT_BALLS = 0.5
"""``bivla train``'s ``--paint-balls``: the probability of a ball-like disc painted into a
training image. Trained per task (3 Up + 3 Down) on 2 seeds and evaluated on the selection
seeds 500-549, the Two-Source models placed 163 of 200 on Three-ball against 71 without it and
185 against 190 on Two-Source; the Two-Target models 200 against 198
(docs/experiments/2026-12-25-paint-balls.md). Three-ball's distractors are such balls, so a
Three-ball figure of this recipe is a claim about it."""


PRECISIONS = ("auto", "bf16", "f32")
"""Training's forward-pass precisions (:attr:`TrainConfig.precision`)."""
DECAY_SHARE = 0.25
"""``bivla train`` decays the learning rates over this share of the steps unless told: about
the share of the shipped base weights' recipe (4000 constant + 1200 decayed steps), whose
decay is what made them place (docs/experiments/2026-12-17-shipped-checkpoint-history.md)."""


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
            little off them rather than follow its own drift. Off by default: it did not help
            (docs/experiments/2026-12-17-training-augmentations.md).
        state_dropout: probability with which a training sample's whole normalised follower
            state is replaced by 0 (the dataset mean; the targets stay clean; 0: off). Meant
            against the policy following its own joint-state drift (copycat) instead of
            correcting it from the images: on those samples the images and the instruction are
            all it has. Default :data:`RECIPE_STATE_DROPOUT`, with ``image_shift`` (alone it
            traded Two-Target for Two-Source).
        image_shift: random translation of every training image by up to this many pixels
            in x and y (edge pixels repeated; each sample and camera its own shift; 0: off):
            the random-shift augmentation of DrQ, so the policy reads where the ball and the
            gripper are from the picture rather than from the exact pixels of the demos.
            Default :data:`RECIPE_IMAGE_SHIFT`, with ``state_dropout`` (alone it traded
            Two-Source for Two-Target).
        paint_balls: probability with which each training image gets a ball-like disc
            painted at a random place (:func:`~.augmentation.paint_balls`; 0: off): balls the
            policy must not act on. Default :data:`RECIPE_PAINT_BALLS`.
        ema_decay: keep an exponential moving average of the weights with this decay and save
            it as the checkpoint ``out/ema`` beside the trained weights (0: off; 0.999 spans
            about the last 1000 steps). See :mod:`services.policy.training.averaging`.
        keep_every: also keep the weights (and their average) of every this many steps as a
            checkpoint of their own, ``out/steps/NNNNNN`` (and ``.../ema``), so checkpoints along
            one run can be evaluated and compared afterwards (0: off). Weights only: a run
            resumes from ``out``, not from these.
        feature_cache_mb: memory bound, MiB, of the per-frame cache of the backbone's frozen
            lower trunk (model ``frozen_blocks`` > 0; see :mod:`.feature_cache`;
            0: off). Not used with ``image_shift`` or ``paint_balls`` (the images change every
            step), so by default only with ``image_shift=0`` and ``paint_balls=0``.
        precision: the forward pass's autocast: ``auto`` (bfloat16 on CUDA and on a CPU that
            computes it natively, AMX or AVX-512 BF16; float32 on other CPUs), ``bf16`` or
            ``f32``. The loss and the optimizer are float32 always.
    """

    steps: int = RECIPE_STEPS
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
    state_dropout: float = RECIPE_STATE_DROPOUT
    image_shift: int = RECIPE_IMAGE_SHIFT
    paint_balls: float = RECIPE_PAINT_BALLS
    ema_decay: float = 0.0
    keep_every: int = 0
    feature_cache_mb: int = 4096
    precision: str = "auto"

    def __post_init__(self) -> None:
        if not 0 <= self.image_shift <= MAX_IMAGE_SHIFT:
            raise PolicyConfigError(
                f"image_shift={self.image_shift}: must be in [0, {MAX_IMAGE_SHIFT}] px"
            )
        if not 0.0 <= self.state_noise <= MAX_STATE_NOISE:
            raise PolicyConfigError(
                f"state_noise={self.state_noise}: must be in [0, {MAX_STATE_NOISE}] (dataset stds)"
            )
        if not 0.0 <= self.paint_balls <= 1.0:
            raise PolicyConfigError(f"paint_balls={self.paint_balls}: must be in [0, 1]")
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
        if not re.fullmatch(r"auto|cpu|cuda(:\d+)?", self.device):
            raise PolicyConfigError(f"device={self.device!r}: must be auto, cpu, cuda or cuda:N")
        if self.precision not in PRECISIONS:
            raise PolicyConfigError(
                f"precision={self.precision!r}: must be one of {', '.join(PRECISIONS)}"
            )
        if self.feature_cache_mb < 0:
            raise PolicyConfigError(
                f"feature_cache_mb={self.feature_cache_mb}: must be >= 0 MiB (0: off)"
            )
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
