"""``bivla train``: train Bi-VLA / Bi-ACT on DABI datasets into a checkpoint folder.

Heavy imports (torch, the recorder's dataset, the language encoders) happen inside the command.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from services.policy.configuration import VARIANTS, PolicyConfig
from services.policy.errors import PolicyConfigError
from services.policy.training.config import (
    PRECISIONS,
    RECIPE_DECODER_LAYERS,
    RECIPE_FROZEN_BLOCKS,
    RECIPE_IMAGE_SHIFT,
    RECIPE_PAINT_BALLS,
    RECIPE_STATE_DROPOUT,
    RECIPE_STEPS,
    decoder_layers,
    frozen_blocks,
)

log = logging.getLogger(__name__)
ENCODER_NAMES = ("minilm", "siglip", "distilbert")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected WxH (e.g. 160x90), got {text!r}") from exc
    return w, h


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train a Bi-VLA / Bi-ACT policy on DABI datasets",
                       description=__doc__)  # fmt: skip
    p.add_argument("--dataset", action="append", type=Path, required=True, metavar="DIR",
                   help="dataset folder (repeat for several)")  # fmt: skip
    p.add_argument("--variant", choices=VARIANTS, default="bi-vla")
    p.add_argument("--encoder", default="minilm", help=f"text encoder: {', '.join(ENCODER_NAMES)}")
    p.add_argument("--out", type=Path, required=True, help="checkpoint folder")
    p.add_argument("--resume", action="store_true", help="continue the checkpoint in --out")
    p.add_argument("--init-from", type=Path, default=None, metavar="CKPT",
                   help="fine-tune: start from the weights (and model settings, normalisation) "
                   "of this checkpoint, e.g. checkpoints/bi-vla-default, with a fresh optimizer "
                   "at step 0")  # fmt: skip
    p.add_argument("--steps", type=int, default=RECIPE_STEPS,
                   help=f"total optimizer steps (default {RECIPE_STEPS}, see "
                   "docs/experiments/2026-12-18-steps8000.md)")  # fmt: skip
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--lr", type=float, default=1e-4)
    p.add_argument("--lr-decay-steps", type=int, default=None, metavar="N",
                   help="cosine-decay the learning rates over the last N steps (default: a "
                   "quarter of --steps; 0: constant)")  # fmt: skip
    p.add_argument("--state-noise", type=float, default=0.0, metavar="SIGMA",
                   help="Gaussian noise on the normalised follower state of every training "
                   "sample, in dataset stds (0: off)")  # fmt: skip
    p.add_argument("--state-dropout", type=float, default=RECIPE_STATE_DROPOUT, metavar="P",
                   help="replace the normalised follower state of a training sample by 0 with "
                   "probability P, so the policy learns to read the images (0: off; default "
                   "%(default)s)")  # fmt: skip
    p.add_argument("--image-shift", type=int, default=RECIPE_IMAGE_SHIFT, metavar="PX",
                   help="random-shift augmentation: translate every training image by up to "
                   "PX pixels in x and y (0: off, which lets the frozen trunk's feature cache "
                   "work; default %(default)s)")  # fmt: skip
    p.add_argument("--paint-balls", type=float, default=RECIPE_PAINT_BALLS, metavar="P",
                   help="paint a ball-like disc (the scene's ball colour) at a random place into "
                   "each training image with probability P: balls the policy must learn not to "
                   "act on (0: off; default %(default)s)")  # fmt: skip
    p.add_argument("--ema", type=float, default=0.0, metavar="DECAY",
                   help="also keep an exponential moving average of the weights (e.g. 0.999) "
                   "and save it as the checkpoint OUT/ema (0: off)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto", help="auto (cuda if present, else cpu), cpu, cuda")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (1: see bench notes)")
    p.add_argument("--save-every", type=int, default=500)
    p.add_argument("--keep-every", type=int, default=0, metavar="N",
                   help="also keep the weights of every N steps as checkpoints "
                   "OUT/steps/NNNNNN (their average in .../ema with --ema) to compare along "
                   "a run (0: off)")  # fmt: skip
    p.add_argument("--chunk-size", type=int, default=PolicyConfig.chunk_size)
    p.add_argument("--image-size", type=_size, default=PolicyConfig.image_size, metavar="WxH")
    p.add_argument("--freeze-backbone", action="store_true", help="train FiLM, not the CNN")
    p.add_argument("--frozen-blocks", type=int, default=None, metavar="N",
                   help="the stem and the first N of the 16 backbone blocks keep their "
                   "pretrained weights and no FiLM, their output computed once per frame "
                   f"(default: {RECIPE_FROZEN_BLOCKS} for a new model, the checkpoint's with "
                   "--init-from; 0: FiLM in every block, the paper)")  # fmt: skip
    p.add_argument("--decoder-layers", type=int, default=None, metavar="N",
                   help="transformer decoder depth (default: "
                   f"{RECIPE_DECODER_LAYERS} for a new model, the checkpoint's with --init-from; "
                   "the original ACT code built 7 and used only the first)")  # fmt: skip
    p.add_argument("--feature-cache-mb", type=int, default=4096, metavar="MIB",
                   help="memory bound of that per-frame cache (0: off)")  # fmt: skip
    p.add_argument("--precision", choices=PRECISIONS, default="auto",
                   help="forward-pass autocast (auto: bf16 on CUDA and on CPUs with native "
                   "bf16, AMX or AVX-512 BF16; else f32)")  # fmt: skip
    p.add_argument("--backbone", default="efficientnet-lite0")
    p.add_argument("--backbone-weights", default=None, help="state dict file (efficientnet-b0)")
    p.add_argument("--offsets", type=int, default=10, help="DABI offsets to use (1..10)")
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar: a log line per saved checkpoint instead",
    )
    p.set_defaults(func=run)


def encode_tasks(name: str, tasks: list[str]) -> tuple[dict[str, Any], int]:
    """One embedding per distinct task with the language service's encoder ``name``."""
    from services.language.encoders import create_encoder

    encoder = create_encoder(name)
    vectors = encoder.encode(tasks)
    return dict(zip(tasks, vectors, strict=True)), int(encoder.dim)


def train_config_from(args: argparse.Namespace) -> Any:
    """The :class:`~services.policy.training.config.TrainConfig` of ``bivla train``'s flags."""
    from services.policy.training.config import TrainConfig, default_lr_decay_steps

    decay = args.lr_decay_steps
    return TrainConfig(
        steps=args.steps, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
        save_every=args.save_every, device=args.device, threads=args.threads,
        lr_decay_steps=default_lr_decay_steps(args.steps) if decay is None else decay,
        state_noise=args.state_noise, state_dropout=args.state_dropout,
        image_shift=args.image_shift, paint_balls=args.paint_balls, ema_decay=args.ema,
        keep_every=args.keep_every,
        feature_cache_mb=args.feature_cache_mb, precision=args.precision,
    )  # fmt: skip


def load_init(args: argparse.Namespace) -> Any:
    """The ``--init-from`` checkpoint (``None`` without the flag). Its model settings are the
    run's: a flag that says otherwise is refused rather than silently ignored."""
    if args.init_from is None:
        return None
    if args.resume:
        raise PolicyConfigError("--init-from starts a new run; --resume continues --out: pick one")
    from services.policy.checkpoint import load_checkpoint

    source = load_checkpoint(args.init_from)
    given = {"variant": args.variant, "chunk_size": args.chunk_size,
             "image_size": tuple(args.image_size), "backbone": args.backbone,
             "freeze_backbone": args.freeze_backbone}  # fmt: skip
    if args.frozen_blocks is not None:
        given["frozen_blocks"] = args.frozen_blocks
    if args.decoder_layers is not None:
        given["n_decoder_layers"] = args.decoder_layers
    if source.config.use_language:
        given["encoder"] = args.encoder
    for name, value in given.items():
        theirs = getattr(source.config, name)
        if value != theirs:
            flag = "--" + name.removeprefix("n_").replace("_", "-")
            raise PolicyConfigError(
                f"{flag} {value!r} differs from the --init-from checkpoint's {theirs!r} "
                f"({args.init_from}); pass {flag} {theirs!r} or leave --init-from out"
            )
    return source


def run(args: argparse.Namespace) -> int:
    from services.policy.data.dabi import load_dataset
    from services.policy.training import loop
    from services.policy.training.loop import train

    if args.encoder not in ENCODER_NAMES and args.variant == "bi-vla":
        raise PolicyConfigError(f"--encoder must be one of {ENCODER_NAMES}, got {args.encoder!r}")
    train_config = train_config_from(args)  # bad flags fail before the data is read
    if args.no_progress and not loop.log.isEnabledFor(logging.INFO):
        loop.log.setLevel(logging.INFO)  # its per-save lines replace the bar at any --log-level
    source = load_init(args)
    dataset, stats, tasks = load_dataset(
        args.dataset, args.chunk_size, tuple(args.image_size), args.offsets
    )
    embeddings, dim = (None, 0)
    if args.variant == "bi-vla":
        embeddings, dim = encode_tasks(args.encoder, tasks)
    config = PolicyConfig(
        variant=args.variant, encoder=args.encoder, text_dim=dim, image_size=args.image_size,
        chunk_size=args.chunk_size, backbone=args.backbone, backbone_weights=args.backbone_weights,
        freeze_backbone=args.freeze_backbone, frozen_blocks=frozen_blocks(args.frozen_blocks),
        n_decoder_layers=decoder_layers(args.decoder_layers),
    )  # fmt: skip
    info = {"roots": [str(d) for d in args.dataset], "tasks": tasks, "samples": len(dataset),
            "episodes": len(dataset.episodes)}  # fmt: skip
    result = train(config, train_config, dataset, stats, embeddings, args.out, resume=args.resume,
                   dataset_info=info, progress=not args.no_progress,
                   init_from=source)  # fmt: skip
    last = result.history[-1] if result.history else {}
    print(f"trained to step {result.step}: loss {last.get('loss', float('nan')):.4f}, "
          f"checkpoint {args.out}")  # fmt: skip
    return 0
