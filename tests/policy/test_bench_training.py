"""``bivla bench policy --compare-frozen``: its variants and the side-by-side comparison."""

import argparse

import pytest
from policy_helpers import tiny_config

from services.policy.bench import _variants, training_comparison, training_profile, training_recipe
from services.policy.training.config import RECIPE_FROZEN_BLOCKS


def test_variants_parse_blocks_and_optional_precision() -> None:
    assert _variants("0,15,15:bf16") == [(0, "auto"), (15, "auto"), (15, "bf16")]
    assert _variants("3:f32") == [(3, "f32")]


@pytest.mark.parametrize("text", ["a", "15:fp16", "-1", "1,,2"])
def test_bad_variants_name_the_item(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="N:PRECISION"):
        _variants(text)


def test_comparison_runs_each_variant_with_its_precision() -> None:
    report = training_comparison(tiny_config(), [(0, "f32"), (2, "bf16")], 1, 2)
    assert list(report) == ["0:f32", "2:bf16"]
    assert report["0:f32"]["autocast"] == "float32" and report["2:bf16"]["autocast"] == "bfloat16"
    assert report["2:bf16"]["frozen_blocks"] == 2
    assert report["0:f32"]["ratio"] == pytest.approx(1.0)


def test_training_is_measured_with_the_train_defaults_unless_told() -> None:
    shipped_like = tiny_config(frozen_blocks=3)
    assert training_recipe(shipped_like, None).frozen_blocks == RECIPE_FROZEN_BLOCKS
    assert training_recipe(shipped_like, 2).frozen_blocks == 2
    assert training_recipe(shipped_like, 2).dim_model == shipped_like.dim_model


def test_the_profile_runs_the_recipe_with_its_cache_and_autocast() -> None:
    report = training_profile(tiny_config(frozen_blocks=2), 2, 2, [], "bf16")
    assert report["frozen_blocks"] == 2 and report["precision"] == "bf16"
    steps = report["synthetic"]
    assert steps["features"] > 0  # the cache's lookup is a part of its own
    parts = ["data", "batch", "features", "forward", "loss", "backward", "optimizer"]
    assert sum(steps[k] for k in parts) == pytest.approx(steps["total"], rel=0.05)
    assert steps["forward.backbone"] > 0 and steps["backward.backbone"] > 0
    plain = training_profile(tiny_config(), 2, 2, [], "auto")["synthetic"]
    assert "features" not in plain
