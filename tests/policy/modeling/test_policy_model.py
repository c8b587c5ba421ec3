"""Model stages: shapes, FiLM identity at init, the pretrained backbone, positions, config."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest
import torch
from policy_helpers import TEXT_DIM, tiny_config

from services.policy.configuration import PolicyConfig
from services.policy.errors import BackboneWeightsError, PolicyConfigError
from services.policy.modeling.act import BiVLAModel, PolicyBatch, act_loss
from services.policy.modeling.backbone import (
    FilmEfficientNet,
    build_efficientnet,
    packaged_lite0_weights,
)
from services.policy.modeling.film import FiLMGenerator
from services.policy.modeling.positional import sine_1d, sine_2d

DAISY = Path(__file__).parent / "data" / "daisy.jpg"
IMAGENET_DAISY = 985


def _batch(config: PolicyConfig, size: int = 3, with_actions: bool = True) -> PolicyBatch:
    w, h = config.image_size
    k = config.chunk_size
    return PolicyBatch(
        state=torch.randn(size, 15),
        images=torch.rand(size, len(config.cameras), 3, h, w),
        text=torch.randn(size, TEXT_DIM) if config.use_language else None,
        actions=torch.randn(size, k, 15) if with_actions else None,
        action_is_pad=torch.zeros(size, k, dtype=torch.bool) if with_actions else None,
    )


def test_every_stage_has_the_documented_shape() -> None:
    config = tiny_config(image_size=(64, 36))
    model = BiVLAModel(config).train()
    batch = _batch(config)
    feats = model.backbone(batch.images.flatten(0, 1), model.film(batch.text.repeat(2, 1)))
    assert feats.shape == (6, 1280, 2, 2)  # 36x64 / 32, rounded up
    films = model.film(batch.text)
    assert [g.shape for g, _ in films] == [(3, c, 1, 1) for c in model.backbone.block_channels]
    assert model.image_tokens(batch.images, batch.text).shape == (3, 2 * 4, 32)
    mu, logvar = model.vae(batch.state, batch.actions, batch.action_is_pad)
    assert mu.shape == logvar.shape == (3, 8)
    pred, dist = model(batch)
    assert pred.shape == (3, 5, 15) and dist is not None
    losses = act_loss(pred, batch, dist, config.kl_weight)
    assert set(losses) == {"loss", "l1", "kl"} and losses["loss"].ndim == 0


def test_inference_uses_z_zero_and_no_vae() -> None:
    model = BiVLAModel(tiny_config()).eval()
    batch = _batch(model.config, with_actions=False)
    pred, dist = model(batch)
    assert pred.shape == (3, 5, 15) and dist is None
    z, _ = model.latent(batch)
    assert torch.count_nonzero(z) == 0


def test_decoder_uses_all_its_layers() -> None:
    model = BiVLAModel(tiny_config(n_decoder_layers=3)).eval()
    batch = _batch(model.config, with_actions=False)
    before = model(batch)[0]
    with torch.no_grad():
        model.decoder.layers[-1].linear2.weight.add_(1.0)
    assert not torch.allclose(before, model(batch)[0])


def test_film_at_init_leaves_backbone_features_unchanged_exactly() -> None:
    weights = packaged_lite0_weights()
    backbone = FilmEfficientNet("efficientnet-lite0", weights).eval()
    reference = build_efficientnet("efficientnet-lite0", weights).eval()
    generator = FiLMGenerator(TEXT_DIM, backbone.block_channels)
    images = torch.rand(2, 3, 36, 64)
    text = torch.randn(2, TEXT_DIM)
    with torch.no_grad():
        plain = reference.extract_features((images - backbone.mean) / backbone.std)
        filmed = backbone(images, generator(text))
        assert torch.equal(filmed, plain)
        generator.proj.bias.add_(0.1)  # the check can fail: a non-zero FiLM changes features
        assert not torch.equal(backbone(images, generator(text)), plain)


def test_packaged_weights_classify_the_bundled_daisy_photo() -> None:
    weights = packaged_lite0_weights()
    backbone = FilmEfficientNet("efficientnet-lite0", weights).eval()
    head = build_efficientnet("efficientnet-lite0", weights)._fc
    rgb = cv2.cvtColor(cv2.imread(str(DAISY)), cv2.COLOR_BGR2RGB)
    image = torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 255.0
    with torch.no_grad():
        probs = head(backbone(image).mean((2, 3))).softmax(-1)[0]
    assert int(probs.argmax()) == IMAGENET_DAISY
    assert float(probs[IMAGENET_DAISY]) > 0.2
    random_backbone = FilmEfficientNet("efficientnet-lite0").eval()
    with torch.no_grad():
        random_probs = head(random_backbone(image).mean((2, 3))).softmax(-1)[0]
    assert float(random_probs[IMAGENET_DAISY]) < 0.05


def test_freezing_the_backbone_keeps_film_trainable() -> None:
    model = BiVLAModel(tiny_config(freeze_backbone=True))
    assert not any(p.requires_grad for p in model.backbone.parameters())
    assert all(p.requires_grad for p in model.film.parameters())


def test_bi_act_has_no_language_path() -> None:
    config = tiny_config(variant="bi-act")
    model = BiVLAModel(config)
    assert config.encoder is None and config.text_dim == 0
    assert not hasattr(model, "film") and not hasattr(model, "lang_proj")
    assert model(_batch(config, with_actions=False))[0].shape == (3, 5, 15)


def test_efficientnet_b0_needs_user_weights(tmp_path: Path) -> None:
    from services.policy.training.loop import backbone_weights

    with pytest.raises(BackboneWeightsError, match="no packaged weights"):
        backbone_weights(tiny_config(backbone="efficientnet-b0", pretrained=True))
    with pytest.raises(BackboneWeightsError, match="does not exist"):
        build_efficientnet("efficientnet-b0", tmp_path / "missing.pth")
    net = build_efficientnet("efficientnet-b0")
    torch.save(net.state_dict(), tmp_path / "b0.pth")
    model = BiVLAModel(tiny_config(backbone="efficientnet-b0"), str(tmp_path / "b0.pth"))
    assert model(_batch(model.config, with_actions=False))[0].shape == (3, 5, 15)


def test_positions_are_distinct_per_cell() -> None:
    table = sine_2d(3, 5, 32)
    assert table.shape == (15, 32)
    assert torch.cdist(table, table).add(torch.eye(15)).min() > 0.1
    assert sine_1d(7, 16).shape == (7, 16)


def test_config_round_trips_and_rejects_bad_values() -> None:
    config = tiny_config(variant="bi-vla")
    assert PolicyConfig.from_dict(config.to_dict()) == config
    with pytest.raises(PolicyConfigError, match="dim_model"):
        tiny_config(dim_model=30, n_heads=4)
    with pytest.raises(PolicyConfigError, match="unknown fields"):
        PolicyConfig.from_dict({**config.to_dict(), "bogus": 1})
