"""Training settings: validation that names the field, and the learning-rate schedule."""

from __future__ import annotations

import itertools

import pytest

from services.policy.errors import PolicyConfigError
from services.policy.training.config import TrainConfig, default_lr_decay_steps


def test_lr_decay_is_a_half_cosine_over_the_last_steps() -> None:
    config = TrainConfig(steps=10, lr_decay_steps=4, lr_min_ratio=0.1)
    scales = [config.lr_scale(step) for step in range(10)]
    assert scales[:6] == [1.0] * 6  # constant until the last 4 steps
    assert scales[9] == pytest.approx(0.1)  # the last step runs at the floor
    assert scales[7] == pytest.approx(0.1 + 0.9 * 0.5)  # half way down the cosine
    assert all(a > b for a, b in itertools.pairwise(scales[5:]))
    assert TrainConfig(steps=10).lr_scale(9) == 1.0  # off by default
    with pytest.raises(PolicyConfigError, match="lr_decay_steps=11"):
        TrainConfig(steps=10, lr_decay_steps=11)


def test_augmentation_out_of_range_is_refused_naming_the_field() -> None:
    with pytest.raises(PolicyConfigError, match=r"state_noise=-0\.1"):
        TrainConfig(state_noise=-0.1)
    with pytest.raises(PolicyConfigError, match=r"state_dropout=1\.0"):
        TrainConfig(state_dropout=1.0)
    with pytest.raises(PolicyConfigError, match="image_shift=17"):
        TrainConfig(image_shift=17)
    with pytest.raises(PolicyConfigError, match=r"paint_balls=1\.5"):
        TrainConfig(paint_balls=1.5)


@pytest.mark.parametrize(
    ("field", "value"),
    [("keep_every", -1), ("ema_decay", 1.0), ("lr_min_ratio", 1.5)],
)
def test_other_out_of_range_settings_are_refused_naming_the_field(field: str, value: float) -> None:
    with pytest.raises(PolicyConfigError, match=f"{field}={value}"):
        TrainConfig(**{field: value})


def test_the_default_decay_covers_the_last_quarter_of_the_steps() -> None:
    assert default_lr_decay_steps(5200) == 1300
    TrainConfig(steps=5200, lr_decay_steps=default_lr_decay_steps(5200))  # within range


@pytest.mark.parametrize("device", ["gpu", "cuda0", "cpu:1 ", "mps"])
def test_a_device_that_does_not_exist_is_refused_naming_it(device: str) -> None:
    with pytest.raises(PolicyConfigError, match=f"device={device!r}"):
        TrainConfig(device=device)
    for good in ("auto", "cpu", "cuda", "cuda:1"):
        assert TrainConfig(device=good).device == good
