"""Frozen lower blocks of the image encoder and the per-frame cache of their output."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from policy_helpers import fake_embeddings, tiny_config

from services.policy.data.synthetic import SyntheticDabi
from services.policy.errors import PolicyConfigError
from services.policy.modeling.act import BiVLAModel, PolicyBatch
from services.policy.processing import compute_stats
from services.policy.training.config import TrainConfig
from services.policy.training.feature_cache import LowerFeatureCache, frame_key
from services.policy.training.loop import LOG_FILE, feature_cache, train


def _batch(model: BiVLAModel, size: int = 3) -> PolicyBatch:
    gen = torch.Generator().manual_seed(0)
    width, height = model.config.image_size
    return PolicyBatch(
        torch.randn(size, 15, generator=gen),
        torch.rand(size, 2, 3, height, width, generator=gen),
        torch.randn(size, model.config.text_dim, generator=gen),
    )


def _samples(keys: list[tuple[int, int, int]]) -> list[dict[str, int]]:
    return [{"dataset_index": d, "episode_index": e, "frame_index": f} for d, e, f in keys]


def test_frozen_blocks_keep_their_weights_and_carry_no_film() -> None:
    full, lower = BiVLAModel(tiny_config()), BiVLAModel(tiny_config(frozen_blocks=5))
    assert len(full.film.channels) == 16 and len(lower.film.channels) == 11
    net = lower.backbone.net
    frozen = [net._conv_stem, net._bn0, *net._blocks[:5]]
    assert not any(p.requires_grad for m in frozen for p in m.parameters())
    assert all(p.requires_grad for b in net._blocks[5:] for p in b.parameters())
    assert all(p.requires_grad for p in full.backbone.parameters())


def test_frozen_blocks_are_bounded_by_name() -> None:
    with pytest.raises(PolicyConfigError, match=r"frozen_blocks must be in 0\.\.15"):
        tiny_config(frozen_blocks=16)


def test_cached_features_give_the_model_the_same_chunk() -> None:
    torch.manual_seed(0)
    model = BiVLAModel(tiny_config(frozen_blocks=5)).eval()
    with torch.no_grad():
        model.film.proj.weight.normal_(0, 0.1)  # FiLM starts as the identity: make it matter
    batch = _batch(model)
    cache = LowerFeatureCache(model.backbone, limit_mb=64)
    samples = _samples([(0, 0, 0), (0, 0, 1), (0, 1, 0)])
    with torch.no_grad():
        direct = model(batch)[0]
        batch.features = cache.features(samples, batch.images)
        cached = model(batch)[0]
        batch.images = torch.zeros_like(batch.images)  # not read when the features are known
        again = model(batch)[0]
    assert torch.allclose(direct, cached, atol=1e-6) and torch.equal(cached, again)


def test_the_cache_computes_each_frame_once_and_keeps_to_its_bound() -> None:
    model = BiVLAModel(tiny_config(frozen_blocks=3))
    images = _batch(model, 4).images
    cache = LowerFeatureCache(model.backbone, limit_mb=64)
    keys = [(0, 0, 0), (0, 0, 1), (1, 0, 0), (0, 0, 0)]
    first = cache.features(_samples(keys), images)
    assert (cache.hits, cache.misses) == (0, 4)  # two rows of one frame, both new
    second = cache.features(_samples(keys), images)
    assert (cache.hits, cache.misses) == (4, 4) and torch.equal(first[:3], second[:3])
    per_frame = first[0].numel() * first[0].element_size()
    assert cache.bytes == 3 * per_frame
    tiny = LowerFeatureCache(model.backbone, limit_mb=0)
    tiny.features(_samples(keys), images)
    tiny.features(_samples(keys), images)
    assert tiny.bytes == 0 and tiny.hits == 0  # nothing stored past the bound: computed again


def test_samples_without_a_frame_are_computed_every_time() -> None:
    assert frame_key({"episode_index": 3}) is None
    assert frame_key({"episode_index": 3, "frame_index": 7}) == (0, 3, 7)
    model = BiVLAModel(tiny_config(frozen_blocks=3))
    cache = LowerFeatureCache(model.backbone, limit_mb=64)
    assert cache.features([{"episode_index": 0}], _batch(model, 1).images) is None


def test_the_cache_is_used_only_for_frozen_blocks_and_plain_images() -> None:
    frozen, full = BiVLAModel(tiny_config(frozen_blocks=3)), BiVLAModel(tiny_config())
    plain = TrainConfig(image_shift=0, paint_balls=0.0)
    assert isinstance(feature_cache(frozen, plain), LowerFeatureCache)
    assert feature_cache(full, plain) is None
    assert feature_cache(frozen, TrainConfig()) is None  # the recipe shifts its images
    assert feature_cache(frozen, TrainConfig(image_shift=0, paint_balls=0.5)) is None
    assert feature_cache(frozen, replace(plain, feature_cache_mb=0)) is None
    with pytest.raises(PolicyConfigError, match="feature_cache_mb=-1"):
        TrainConfig(feature_cache_mb=-1)


@pytest.mark.slow
def test_training_with_frozen_blocks_leaves_them_untouched_and_logs_the_hit_rate(
    tmp_path: Path,
) -> None:
    dataset = SyntheticDabi(size=4, image_size=(32, 18))
    config = tiny_config(frozen_blocks=4)
    stats = compute_stats(dataset[i] for i in range(len(dataset)))
    torch.manual_seed(0)
    before = {
        k: v.clone() for k, v in BiVLAModel(config).backbone.net._blocks[:4].state_dict().items()
    }
    run = TrainConfig(
        steps=6, batch_size=4, lr=1e-3, log_every=1, save_every=6, image_shift=0, paint_balls=0.0
    )
    train(config, run, dataset, stats, fake_embeddings(dataset.tasks), tmp_path, progress=False)
    from services.policy.checkpoint import load_checkpoint

    model = BiVLAModel(config)
    model.load_state_dict(load_checkpoint(tmp_path).weights)
    after = model.backbone.net._blocks[:4].state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    rows = [json.loads(line) for line in (tmp_path / LOG_FILE).read_text().splitlines()]
    assert rows[0]["feature_cache_hit_rate"] == 0.0  # the first step met every frame anew
    assert rows[-1]["feature_cache_hit_rate"] == pytest.approx(5 / 6)
