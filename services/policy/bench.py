"""``bivla bench policy``: parameter count, CPU latency per chunk, training samples/s.

``inference_batch1`` is the default runtime (``--runtime``, OpenVINO on CPU), ``eager`` the
torch reference, measured in the same run, with their ratio as ``speedup_vs_eager``;
``inference_batch8`` gives the default runtime's time for 8 observations in one call.

Wall times on a shared machine include waiting for a core, so CPU-time figures (process time
of the single-threaded work: what one idle core would give) are reported beside them.
Latency is the whole ``Policy.predict``: two 224x126 JPEG frames decoded and resized, state
normalised, the model run with z = 0, the chunk de-normalised. Training throughput runs the
default config on synthetic DABI samples (no dataset needed). Defaults to 1 torch thread: on
these shared 2-core machines 2 threads were measured ~10x slower under contention.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from services.policy.runtime.names import RUNTIMES
from services.policy.training.config import PRECISIONS, TrainConfig


def register(targets: argparse._SubParsersAction) -> None:
    p = targets.add_parser("policy", help="policy latency, training throughput, parameters")
    p.add_argument("--json", action="store_true", help="print JSON (the only output format)")
    p.add_argument("--checkpoint", type=Path, help="measure this checkpoint (default: random)")
    p.add_argument("--iterations", type=int, default=50, help="timed predict calls")
    p.add_argument("--train-steps", type=int, default=5, help="timed training steps (0: skip)")
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu",
                   help="where the model runs (cuda: torch; training in bf16)")  # fmt: skip
    p.add_argument("--runtime", choices=RUNTIMES, default="auto",
                   help="runtime of inference_batch1 (eager is measured too)")  # fmt: skip
    p.add_argument("--freeze-backbone", action="store_true")
    p.add_argument("--compare-frozen", type=_variants, default=[], metavar="N[:P][:dL],...",
                   help="training samples/s side by side for these frozen_blocks values, "
                   "each with an optional autocast precision P (bf16, f32; default auto) and "
                   "decoder depth L (default bivla train's); the first is the ratios' base, "
                   "e.g. 0:f32:d7,15")  # fmt: skip
    p.add_argument("--frozen-blocks", type=int, default=None, metavar="N",
                   help="frozen_blocks of training_cpu and the profile (default: bivla "
                   "train's, so that training_cpu is the default recipe as it trains)")  # fmt: skip
    p.add_argument("--decoder-layers", type=int, default=None, metavar="N",
                   help="decoder depth of training_cpu and the profile (default: bivla "
                   "train's)")  # fmt: skip
    p.add_argument("--precision", choices=PRECISIONS, default=TrainConfig.precision,
                   help="autocast of training_cpu and the profile (default: bivla "
                   "train's)")  # fmt: skip
    p.add_argument("--profile", action="store_true",
                   help="also time a training step's parts (training_profile)")  # fmt: skip
    p.add_argument("--profile-steps", type=int, default=5, help="timed steps of the profile")
    p.add_argument("--dataset", action="append", type=Path, default=[], metavar="DIR",
                   help="profile on this recorded dataset too (repeat for several)")  # fmt: skip
    p.set_defaults(func=run)


@dataclass(frozen=True)
class TrainingVariant:
    """One training-throughput measurement of ``--compare-frozen``.

    Attributes:
        frozen_blocks: the model's ``frozen_blocks``. precision: ``bivla train --precision``.
        decoder_layers: the model's ``n_decoder_layers``; ``None``: ``bivla train``'s default.
    """

    frozen_blocks: int
    precision: str = "auto"
    decoder_layers: int | None = None

    @property
    def name(self) -> str:
        """``"N"``, with ``":P"`` unless auto and ``":dL"`` when the depth is given."""
        name = str(self.frozen_blocks)
        name += "" if self.precision == "auto" else f":{self.precision}"
        return name + ("" if self.decoder_layers is None else f":d{self.decoder_layers}")


def _variant(item: str) -> TrainingVariant:
    blocks, *options = item.split(":")
    precision, layers = "auto", None
    for option in options:
        if option in PRECISIONS:
            precision = option
        elif option[:1] == "d" and option[1:].isdigit() and int(option[1:]) >= 1:
            layers = int(option[1:])
        else:
            blocks = ""  # refused below
    if not blocks.strip().isdigit():
        raise argparse.ArgumentTypeError(
            f"expected N, N:PRECISION (PRECISION one of {PRECISIONS}) and/or N:dLAYERS (decoder "
            f"depth), like 0:f32:d7,15,15:d1; got {item!r}"
        )
    return TrainingVariant(int(blocks), precision, layers)


def _variants(text: str) -> list[TrainingVariant]:
    """``"0:f32:d7,15,15:bf16"`` -> ``[TrainingVariant(0, "f32", 7), TrainingVariant(15),
    TrainingVariant(15, "bf16")]``."""
    return [_variant(item) for item in text.split(",")]


def count_parameters(model: Any) -> dict[str, int]:
    """Total and trainable parameters, and per top-level part."""
    parts = {n: sum(p.numel() for p in m.parameters()) for n, m in model.named_children()}
    return {
        "total": sum(p.numel() for p in model.parameters()),
        "trainable": sum(p.numel() for p in model.parameters() if p.requires_grad),
        **{f"part.{k}": v for k, v in parts.items() if v},
    }


def _observation(policy: Any) -> Any:
    import cv2

    from bivla.messages import Frame, Observation
    from bivla.messages.robot import FrameEncoding

    rng = np.random.default_rng(0)
    frames = {}
    for cam in ("overhead", "gripper"):
        data = cv2.imencode(".jpg", rng.integers(0, 255, (126, 224, 3), dtype=np.uint8))[1]
        frames[cam] = Frame(time=0.0, seq=0, camera=cam, encoding=FrameEncoding.JPEG,
                            width=224, height=126, data=data.tobytes())  # fmt: skip
    dim = policy.config.text_dim
    emb = rng.normal(size=dim).astype(np.float32) if dim else None
    return Observation(robot="bench", episode="bench", seq=0, time=0.0,
                       follower=np.zeros((3, 5)), embedding=emb, encoder=policy.encoder,
                       overhead=frames["overhead"], gripper=frames["gripper"])  # fmt: skip


def latency(policy: Any, iterations: int) -> dict[str, Any]:
    """Median and p99 of ``predict`` wall time (ms) and of the model alone, on the policy's
    runtime (named in the result)."""
    obs = _observation(policy)
    for _ in range(3):
        policy.predict(obs)
    total, cpu = [], []
    for _ in range(iterations):
        start, start_cpu = time.perf_counter(), time.process_time()
        policy.predict(obs)
        total.append((time.perf_counter() - start) * 1000)
        cpu.append((time.process_time() - start_cpu) * 1000)
    batch = policy.batch(obs)
    bare = []
    for _ in range(iterations):
        start = time.perf_counter()
        policy.predict_normalised(batch)
        bare.append((time.perf_counter() - start) * 1000)
    return {"predict_ms_median": float(np.median(total)),
            "predict_ms_p99": float(np.percentile(total, 99)),
            "predict_cpu_ms_median": float(np.median(cpu)),
            "predict_cpu_ms_p99": float(np.percentile(cpu, 99)),
            "model_ms_median": float(np.median(bare)), "iterations": iterations,
            "runtime": policy.runtime.name}  # fmt: skip


def batched_latency(policy: Any, batch: int, iterations: int) -> dict[str, Any]:
    """Median wall time (ms) of ``predict_many`` over ``batch`` observations, and per one."""
    observations = [_observation(policy)] * batch
    policy.predict_many(observations)
    times = []
    for _ in range(iterations):
        start = time.perf_counter()
        policy.predict_many(observations)
        times.append((time.perf_counter() - start) * 1000)
    median = float(np.median(times))
    return {"batch": batch, "predict_ms_median": median,
            "per_observation_ms": median / batch, "iterations": iterations,
            "runtime": policy.runtime.name}  # fmt: skip


def _random_checkpoint(folder: Path, freeze: bool) -> Path:
    """A checkpoint of the default config with random weights, written into ``folder``."""
    from services.policy.checkpoint import save_checkpoint
    from services.policy.configuration import PolicyConfig
    from services.policy.modeling.act import BiVLAModel
    from services.policy.processing import NormStats

    config = PolicyConfig(freeze_backbone=freeze, pretrained=False)
    stats = NormStats(np.zeros(15), np.ones(15), np.zeros(15), np.ones(15))
    save_checkpoint(folder, BiVLAModel(config), config, stats, step=0)
    return folder


def training_rate(
    config: Any, steps: int, batch_size: int, device: str = "cpu", precision: str = "auto"
) -> dict[str, Any]:
    """Samples/s of ``steps`` timed optimizer steps (after one warm-up) on synthetic data, as
    ``bivla train --precision PRECISION`` runs them: the recipe's state dropout and image
    shifts, so the per-frame feature cache of ``config.frozen_blocks`` is off (it serves
    unshifted images only); ``auto`` is bf16 autocast on CUDA and on a CPU with native bf16,
    else float32."""
    import torch

    from services.policy.data.samples import collate
    from services.policy.data.synthetic import SyntheticDabi
    from services.policy.modeling.act import BiVLAModel
    from services.policy.processing import compute_stats
    from services.policy.training.augmentation import augment
    from services.policy.training.loop import _step, autocast_dtype, feature_cache, make_optimizer

    data = SyntheticDabi(batch_size, config.chunk_size, config.image_size)
    samples = [data[i] for i in range(batch_size)]
    stats = compute_stats(samples)
    emb = {t: np.ones(config.text_dim, np.float32) for t in data.tasks} if config.text_dim else None
    where = torch.device(device)
    model = BiVLAModel(config).to(where).train()
    train = TrainConfig(precision=precision)
    optimizer, cache = make_optimizer(model, train), feature_cache(model, train)
    dtype = autocast_dtype(train.precision, where)

    def step() -> None:
        batch = collate(samples, config, stats, emb, where)
        batch = augment(batch, train)
        if cache is not None:
            batch.features = cache.features(samples, batch.images)
        _step(model, optimizer, batch, 10.0, dtype)

    step()
    start, start_cpu = time.perf_counter(), time.process_time()
    for _ in range(steps):
        step()
    seconds, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    return {"samples_per_s": steps * batch_size / seconds, "step_s": seconds / steps,
            "samples_per_cpu_s": steps * batch_size / cpu, "batch_size": batch_size,
            "steps": steps, "frozen_blocks": config.frozen_blocks,
            "decoder_layers": config.n_decoder_layers, "device": device,
            "autocast": str(dtype).replace("torch.", "") if dtype else "float32",
            "trainable_parameters": count_parameters(model)["trainable"]}  # fmt: skip


def training_comparison(
    config: Any, variants: list[TrainingVariant], steps: int, batch_size: int
) -> dict[str, Any]:
    """:func:`training_rate` of ``config`` for each of ``variants``, run one after another in
    this process, interleaved twice (so a slow spell of a shared machine falls on both); keyed by
    :attr:`TrainingVariant.name`; ``ratio`` is each one's median samples/s over the first's."""
    rates: dict[str, list[float]] = {v.name: [] for v in variants}
    reports: dict[str, dict[str, Any]] = {}
    for _ in range(2):
        for variant in variants:
            model = training_recipe(config, variant.frozen_blocks, variant.decoder_layers)
            report = training_rate(model, steps, batch_size, precision=variant.precision)
            reports[variant.name] = report
            rates[variant.name].append(report["samples_per_s"])
    base = float(np.median(rates[variants[0].name]))
    return {name: {**reports[name], "samples_per_s": float(np.median(rates[name])),
                   "ratio": float(np.median(rates[name])) / base} for name in rates}  # fmt: skip


def run(args: argparse.Namespace) -> int:
    import tempfile

    import torch

    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory(prefix="bivla-bench-") as tmp:
        random = Path(tmp) / "random"
        checkpoint = args.checkpoint or _random_checkpoint(random, args.freeze_backbone)
        report = measure(args, checkpoint)
    print(json.dumps(report, indent=1))
    return 0


def measure(args: argparse.Namespace, checkpoint: Path) -> dict[str, Any]:
    from services.policy.inference import Policy

    policy = Policy.load(checkpoint, args.device, args.threads, args.runtime)
    eager = Policy.load(checkpoint, args.device, args.threads, "torch")
    config = policy.config
    report: dict[str, Any] = {
        "target": "policy", "checkpoint": str(args.checkpoint) if args.checkpoint else None,
        "threads": args.threads, "variant": config.variant, "image_size": list(config.image_size),
        "chunk_size": config.chunk_size, "dim_model": config.dim_model,
        "freeze_backbone": config.freeze_backbone,
        "parameters": count_parameters(policy.model),
        "inference_batch1": latency(policy, args.iterations),
        "eager": latency(eager, args.iterations),
        "inference_batch8": batched_latency(policy, 8, max(3, args.iterations // 5)),
    }  # fmt: skip
    report["speedup_vs_eager"] = (
        report["eager"]["predict_ms_median"] / report["inference_batch1"]["predict_ms_median"]
    )
    recipe = training_recipe(config, args.frozen_blocks, args.decoder_layers)
    if args.train_steps > 0:
        key = "training_cpu" if args.device == "cpu" else f"training_{args.device}"
        report[key] = training_rate(recipe, args.train_steps, args.batch_size, args.device,
                                    args.precision)  # fmt: skip
    if args.compare_frozen:
        report["training_frozen_blocks"] = training_comparison(
            config, args.compare_frozen, max(1, args.train_steps), args.batch_size
        )
    if args.profile:
        report["training_profile"] = training_profile(
            recipe, args.profile_steps, args.batch_size, args.dataset, args.precision
        )
    return report


def training_recipe(config: Any, frozen_blocks: int | None, decoder_layers: int | None) -> Any:
    """``config`` with the ``frozen_blocks`` and ``n_decoder_layers`` that training is measured
    with: ``bivla train``'s defaults where ``None`` (the measured checkpoint's own may differ,
    e.g. the shipped one's)."""
    import dataclasses

    from services.policy.training.config import decoder_layers as recipe_layers
    from services.policy.training.config import frozen_blocks as recipe_blocks

    return dataclasses.replace(config, frozen_blocks=recipe_blocks(frozen_blocks),
                               n_decoder_layers=recipe_layers(decoder_layers))  # fmt: skip


def training_profile(
    config: Any, steps: int, batch_size: int, datasets: list[Path], precision: str = "auto"
) -> dict[str, Any]:
    """:func:`services.policy.training.profile.profile_steps` on synthetic samples and, given
    ``datasets``, on those recorded datasets (random embeddings: a run embeds once), with the
    per-frame feature cache and the autocast of ``bivla train --precision PRECISION``."""
    from services.policy.data.synthetic import SyntheticDabi

    synthetic = SyntheticDabi(64, config.chunk_size, config.image_size)
    profiles: dict[str, Any] = {
        "frozen_blocks": config.frozen_blocks, "decoder_layers": config.n_decoder_layers,
        "precision": precision,
        "synthetic": _profile(config, synthetic, steps, batch_size, precision),
    }  # fmt: skip
    if datasets:
        from services.policy.data.dabi import DabiDataset

        real = DabiDataset(datasets, config.chunk_size, tuple(config.image_size), range(10))
        profiles["dataset"] = {"folders": [str(d) for d in datasets], "samples": len(real),
                               **_profile(config, real, steps, batch_size, precision)}  # fmt: skip
    return profiles


def _random_embeddings(tasks: list[str], dim: int) -> dict[str, np.ndarray]:
    vectors = np.random.default_rng(0).normal(size=(len(tasks), dim)).astype(np.float32)
    vectors /= np.linalg.norm(vectors, axis=1, keepdims=True)
    return dict(zip(tasks, vectors, strict=True))


def _profile(
    config: Any, dataset: Any, steps: int, batch_size: int, precision: str
) -> dict[str, float]:
    import torch

    from services.policy.modeling.act import BiVLAModel
    from services.policy.processing import compute_stats
    from services.policy.training.loop import autocast_dtype, feature_cache, make_optimizer
    from services.policy.training.profile import profile_steps, random_fetch

    fetch = random_fetch(dataset, batch_size)
    stats = compute_stats(fetch(0))
    tasks = getattr(dataset, "tasks", None) or sorted({e.task for e in dataset.episodes})
    emb = _random_embeddings(tasks, config.text_dim) if config.text_dim else None
    model = BiVLAModel(config)
    train = TrainConfig(batch_size=batch_size, precision=precision)
    optimizer, cache = make_optimizer(model, train), feature_cache(model, train)
    dtype = autocast_dtype(precision, torch.device("cpu"))
    return profile_steps(model, optimizer, fetch, stats, emb, train, steps, cache=cache,
                         dtype=dtype)  # fmt: skip
