"""Training-time augmentation: state noise, state dropout and image shifts change only what they
should."""

from __future__ import annotations

import pytest
import torch

from services.policy.modeling.act import PolicyBatch
from services.policy.training.augmentation import drop_state, perturb_state, shift_images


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
