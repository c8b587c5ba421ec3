"""The training-step profile: every part timed, the parts adding up to the step."""

from __future__ import annotations

import pytest
import torch
from policy_helpers import fake_embeddings, tiny_config

from services.policy.data.synthetic import SyntheticDabi
from services.policy.modeling.act import BiVLAModel
from services.policy.processing import compute_stats
from services.policy.training.config import TrainConfig
from services.policy.training.loop import feature_cache, make_optimizer
from services.policy.training.profile import profile_steps, random_fetch


@pytest.mark.parametrize("variant", ["bi-vla", "bi-act"])
def test_every_part_of_a_step_is_timed_and_they_add_up(variant: str) -> None:
    torch.manual_seed(0)
    config = tiny_config(variant=variant)
    data = SyntheticDabi(8, config.chunk_size, config.image_size)
    fetch = random_fetch(data, 2)
    embeddings = fake_embeddings(data.tasks) if config.use_language else None
    model, train = BiVLAModel(config), TrainConfig(batch_size=2)
    report = profile_steps(
        model, make_optimizer(model, train), fetch, compute_stats(fetch(0)), embeddings, train, 2
    )
    parts = ["backbone", "transformer_decoder", "transformer_encoder", "cvae_encoder"]
    for part in parts:  # both passes of every part, the backbone's backward included
        assert report[f"forward.{part}"] > 0 and report[f"backward.{part}"] > 0, part
    assert ("forward.film" in report) == (variant == "bi-vla")
    steps = ["data", "batch", "forward", "loss", "backward", "optimizer"]
    assert sum(report[k] for k in steps) == pytest.approx(report["total"], rel=0.05)
    inner = sum(v for k, v in report.items() if k.startswith("backward."))
    assert inner == pytest.approx(report["backward"], rel=0.05)
    assert report["samples_per_s"] > 0


def test_with_unshifted_images_the_cache_lookup_is_a_timed_part_of_the_step() -> None:
    # the recipe's augmentations turn the cache off: the path of `--image-shift 0 --paint-balls 0`
    torch.manual_seed(0)
    config = tiny_config(frozen_blocks=2)
    data = SyntheticDabi(8, config.chunk_size, config.image_size)
    samples = [data[0], data[1]]  # the same two every step: the untimed first one stores them
    model, train = BiVLAModel(config), TrainConfig(batch_size=2, image_shift=0, paint_balls=0.0)
    cache = feature_cache(model, train)
    assert cache is not None
    # 2 timed steps: the median of two is their mean, so the parts' medians add up
    report = profile_steps(
        model, make_optimizer(model, train), lambda step: samples, compute_stats(samples),
        fake_embeddings(data.tasks), train, 2, cache=cache,
    )  # fmt: skip
    assert report["features"] > 0
    steps = ["data", "batch", "features", "forward", "loss", "backward", "optimizer"]
    assert sum(report[k] for k in steps) == pytest.approx(report["total"], rel=0.05)
    assert (cache.misses, cache.hits) == (2, 4)  # stored in the untimed step, then every one hit
