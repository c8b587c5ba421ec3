"""Training-time augmentation: state noise, state dropout, image shifts and painted balls change
only what they should."""

from __future__ import annotations

import pytest
import torch

from services.policy.modeling.act import PolicyBatch
from services.policy.training.augmentation import (
    PAINT_RADIUS,
    augment,
    drop_state,
    paint_balls,
    perturb_state,
    shift_images,
)
from services.policy.training.config import TrainConfig


def test_state_noise_perturbs_only_the_state_by_sigma() -> None:
    state, images = torch.zeros(4000, 15), torch.rand(4000, 2, 3, 4, 4)
    actions = torch.rand(4000, 3, 15)
    batch = PolicyBatch(state, images, None, actions, torch.zeros(4000, 3, dtype=torch.bool))
    assert perturb_state(batch, 0.0) is batch
    torch.manual_seed(0)
    noisy = perturb_state(batch, 0.2)
    assert float(noisy.state.std()) == pytest.approx(0.2, rel=0.02)
    assert float(noisy.state.mean()) == pytest.approx(0.0, abs=0.005)
    assert noisy.images is images and noisy.actions is actions  # targets stay clean
    assert float(state.abs().max()) == 0.0  # the input batch is not modified


def test_state_dropout_zeroes_whole_states_at_the_rate_and_nothing_else() -> None:
    state, images = torch.rand(4000, 15) + 1.0, torch.rand(4000, 2, 3, 4, 4)
    actions = torch.rand(4000, 3, 15)
    batch = PolicyBatch(state, images, None, actions, torch.zeros(4000, 3, dtype=torch.bool))
    assert drop_state(batch, 0.0) is batch
    torch.manual_seed(0)
    dropped = drop_state(batch, 0.3)
    zeroed = (dropped.state == 0).all(dim=1)
    kept = (dropped.state == state).all(dim=1)
    assert bool((zeroed | kept).all()), "a state was partly dropped"
    assert float(zeroed.float().mean()) == pytest.approx(0.3, abs=0.03)
    assert dropped.images is images and dropped.actions is actions  # targets stay clean
    assert float(state.min()) >= 1.0  # the input batch is not modified


def test_image_shift_translates_each_image_by_at_most_the_pixels() -> None:
    h, w = 6, 8
    # every pixel distinct: row * 100 + column, in each channel
    ramp = (torch.arange(h)[:, None] * 100 + torch.arange(w)[None, :]).float()
    images = ramp.expand(3, 2, 3, h, w).clone()  # (B=3, N_cam=2, 3, H, W)
    batch = PolicyBatch(torch.zeros(3, 15), images, None, torch.zeros(3, 2, 15), None)
    assert shift_images(batch, 0) is batch
    torch.manual_seed(1)
    shifted = shift_images(batch, 2)
    assert shifted.images.shape == images.shape and shifted.state is batch.state
    offsets = set()
    for picture in shifted.images.reshape(6, 3, h, w):
        # the centre pixel (3, 4) now shows the original at (3 + dy, 4 + dx)
        value = int(picture[0, 3, 4])
        dy, dx = value // 100 - 3, value % 100 - 4
        assert -2 <= dy <= 2 and -2 <= dx <= 2
        clamp_rows = (torch.arange(h) + dy).clamp(0, h - 1)
        clamp_cols = (torch.arange(w) + dx).clamp(0, w - 1)
        expected = ramp[clamp_rows][:, clamp_cols]  # edges repeated
        assert torch.equal(picture[1], expected)
        offsets.add((dy, dx))
    assert len(offsets) > 1, "every image got the same shift"
    assert torch.equal(batch.images, images)  # the input batch is not modified


def _grey(b: int, h: int = 90, w: int = 160) -> PolicyBatch:
    images = torch.full((b, 2, 3, h, w), 0.5)
    return PolicyBatch(torch.zeros(b, 15), images, None, torch.zeros(b, 2, 15), None)


def test_painted_balls_are_reddish_discs_of_the_radius_range_at_the_rate() -> None:
    batch = _grey(200)
    assert paint_balls(batch, 0.0) is batch
    torch.manual_seed(2)
    painted = paint_balls(batch, 0.5).images.reshape(400, 3, 90, 160)
    changed = (painted - 0.5).abs().amax(dim=1) > 1e-6  # (400, H, W)
    areas = changed.sum(dim=(1, 2)).float()
    hit = areas > 0
    assert float(hit.float().mean()) == pytest.approx(0.5, abs=0.08)
    low, high = PAINT_RADIUS
    inside = areas[hit]  # a disc's area, anti-aliased rim included; cut where it leaves the image
    assert float(inside.max()) <= 3.1416 * (high + 1) ** 2
    assert float(inside.median()) >= 3.1416 * (low - 1) ** 2
    for picture, mask in zip(painted[hit][:20], changed[hit][:20], strict=True):
        rows, cols = mask.nonzero(as_tuple=True)
        assert int(rows.max() - rows.min()) <= 2 * high + 2  # one compact disc, not scattered
        assert int(cols.max() - cols.min()) <= 2 * high + 2
        core = picture[:, mask].mean(dim=1)
        assert float(core[0]) > float(core[1]) and float(core[0]) > float(core[2])  # red
    assert float(painted.min()) >= 0.0 and float(painted.max()) <= 1.0
    assert torch.equal(batch.images, torch.full_like(batch.images, 0.5))  # input untouched


def test_augment_applies_each_setting_and_nothing_when_all_are_off() -> None:
    batch = _grey(8)
    off = TrainConfig(state_dropout=0.0, image_shift=0, paint_balls=0.0)
    assert augment(batch, off) is batch
    torch.manual_seed(3)
    painted = augment(batch, TrainConfig(state_dropout=0.0, image_shift=0, paint_balls=1.0))
    assert not torch.equal(painted.images, batch.images) and painted.state is batch.state
