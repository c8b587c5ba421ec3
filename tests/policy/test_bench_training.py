"""``bivla bench policy --compare-frozen``: its variants and the side-by-side comparison."""

import argparse

import pytest
from policy_helpers import tiny_config

from services.policy.bench import _variants, training_comparison


def test_variants_parse_blocks_and_optional_precision() -> None:
    assert _variants("0,15,15:bf16") == [(0, "auto"), (15, "auto"), (15, "bf16")]
    assert _variants("3:f32") == [(3, "f32")]


@pytest.mark.parametrize("text", ["a", "15:fp16", "-1", "1,,2"])
def test_bad_variants_name_the_item(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match="N:PRECISION"):
        _variants(text)


def test_comparison_runs_each_variant_with_its_precision() -> None:
    report = training_comparison(tiny_config(), [(0, "auto"), (2, "bf16")], 1, 2)
    assert list(report) == ["0", "2:bf16"]
    assert report["0"]["autocast"] == "float32" and report["2:bf16"]["autocast"] == "bfloat16"
    assert report["2:bf16"]["frozen_blocks"] == 2
    assert report["0"]["ratio"] == pytest.approx(1.0)
