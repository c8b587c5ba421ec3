"""``bivla bench policy --compare-frozen``: its variants and the side-by-side comparison."""

import argparse

import pytest
from policy_helpers import tiny_config

from services.policy.bench import (
    TrainingVariant,
    _variants,
    training_comparison,
    training_profile,
    training_recipe,
)
from services.policy.training.config import RECIPE_DECODER_LAYERS, RECIPE_FROZEN_BLOCKS


def test_variants_parse_blocks_optional_precision_and_decoder_depth() -> None:
    assert _variants("0,15,15:bf16") == [
        TrainingVariant(0),
        TrainingVariant(15),
        TrainingVariant(15, "bf16"),
    ]
    both = [TrainingVariant(3, "f32", 7), TrainingVariant(3, "auto", 1)]
    assert _variants("3:f32:d7,3:d1") == both
    assert [v.name for v in _variants("0:f32:d7,15,15:d1:bf16")] == ["0:f32:d7", "15", "15:bf16:d1"]


@pytest.mark.parametrize(
    ("text", "item"),
    [("a", "a"), ("15:fp16", "15:fp16"), ("-1", "-1"), ("1,,2", ""), ("1:d0", "1:d0"),
     ("0,1:dx", "1:dx")],
)  # fmt: skip
def test_bad_variants_name_the_item(text: str, item: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match=f"got {item!r}"):
        _variants(text)


def test_comparison_runs_each_variant_with_its_precision_and_depth() -> None:
    variants = [TrainingVariant(0, "f32", 1), TrainingVariant(2, "bf16", 2)]
    report = training_comparison(tiny_config(), variants, 1, 2)
    assert list(report) == ["0:f32:d1", "2:bf16:d2"]
    assert report["0:f32:d1"]["autocast"] == "float32"
    assert report["2:bf16:d2"]["autocast"] == "bfloat16"
    assert report["2:bf16:d2"]["frozen_blocks"] == 2
    assert [r["decoder_layers"] for r in report.values()] == [1, 2]
    assert report["0:f32:d1"]["ratio"] == pytest.approx(1.0)


def test_training_is_measured_with_the_train_defaults_unless_told() -> None:
    shipped_like = tiny_config(frozen_blocks=3)
    assert training_recipe(shipped_like, None, None).frozen_blocks == RECIPE_FROZEN_BLOCKS
    assert training_recipe(shipped_like, None, None).n_decoder_layers == RECIPE_DECODER_LAYERS
    assert training_recipe(shipped_like, 2, 3).frozen_blocks == 2
    assert training_recipe(shipped_like, 2, 3).n_decoder_layers == 3
    assert training_recipe(shipped_like, 2, None).dim_model == shipped_like.dim_model


def test_the_profile_runs_the_recipe_with_its_autocast_and_without_the_cache() -> None:
    report = training_profile(tiny_config(frozen_blocks=2), 2, 2, [], "bf16")
    assert report["frozen_blocks"] == 2 and report["precision"] == "bf16"
    steps = report["synthetic"]
    assert "features" not in steps  # the recipe shifts its images, which the cache cannot serve
    parts = ["data", "batch", "forward", "loss", "backward", "optimizer"]
    assert sum(steps[k] for k in parts) == pytest.approx(steps["total"], rel=0.05)
    assert steps["forward.backbone"] > 0 and steps["backward.backbone"] > 0
