"""DABI: ten 100 Hz sequences per 1 kHz episode, served as (observation, action chunk)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rec_synthetic as synthetic
import torch
from rec_helpers import TICKS, start_tick, write_dataset

from services.policy.data.dabi import DabiDataset, normalization_stats, sequence_rows
from services.recorder.dataset.reader import Dataset, vectors
from services.recorder.errors import DatasetError

K = 8


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("dabi") / "dataset")


@pytest.fixture(scope="module")
def dabi(root: Path) -> DabiDataset:
    return DabiDataset([root], chunk_size=K, image_size=(32, 24), action_start=0)


def _by_offset(dabi: DabiDataset) -> dict[int, set[tuple[int, int]]]:
    rows: dict[int, set[tuple[int, int]]] = {}
    for i in range(len(dabi)):
        episode, row, _ = dabi.sample_rows(i)
        rows.setdefault(int(dabi._index[i][1]), set()).add((episode, row))
    return rows


def test_ten_offsets_of_the_right_length_share_no_sample(dabi: DabiDataset) -> None:
    assert len(dabi) == 3 * 10 * (TICKS // 10)
    rows = _by_offset(dabi)
    assert sorted(rows) == list(range(10))
    assert all(len(r) == 3 * TICKS // 10 for r in rows.values())
    union = set().union(*rows.values())
    assert len(union) == sum(len(r) for r in rows.values()) == 3 * TICKS
    assert len(sequence_rows(605, 4)) == 61 and sequence_rows(605, 4)[-1] == 604


def test_a_sample_is_the_follower_now_and_the_leader_chunk_of_its_offset(dabi) -> None:
    i = next(i for i in range(len(dabi)) if tuple(dabi._index[i]) == (1, 3, 5))
    sample = dabi[i]
    tick = start_tick(1) + 3 + 10 * 5
    assert sample["offset"] == 3 and sample["episode_index"] == 1
    assert sample["task"] == "put ball downward"
    assert sample["observation.state"].dtype == torch.float32
    expected = torch.from_numpy(synthetic.state(tick, 1).reshape(-1).astype(np.float32))
    assert torch.equal(sample["observation.state"], expected)
    leader = [synthetic.state(tick + 10 * s, 0).reshape(-1) for s in range(K)]
    assert torch.equal(sample["action"], torch.from_numpy(np.stack(leader).astype(np.float32)))
    assert sample["action"].shape == (K, 15) and not sample["action_is_pad"].any()


def test_the_chunk_is_padded_at_the_end_by_repeating_the_last_step(dabi) -> None:
    i = next(i for i in range(len(dabi)) if tuple(dabi._index[i]) == (0, 9, 57))
    sample = dabi[i]
    assert sample["action_is_pad"].tolist() == [False] * 3 + [True] * 5
    assert torch.equal(sample["action"][3:], sample["action"][2].expand(5, 15))


def test_images_are_the_frame_of_the_1khz_row(dabi: DabiDataset) -> None:
    for i in range(0, len(dabi), 97):
        episode, row, _ = dabi.sample_rows(i)
        sample = dabi[i]
        image = sample["observation.images.overhead"]
        assert image.shape == (3, 24, 32) and image.min() >= 0.0 and image.max() <= 1.0
        frame_number = (start_tick(episode) + row) // 10
        level = float(image[1].mean()) * 255
        assert abs(level - synthetic.level(frame_number)) < 3.0, (i, row)
        assert float(sample["observation.images.gripper"][0].mean()) > 0.49


def test_offset_zero_is_the_100hz_dataset(root: Path, dabi: DabiDataset) -> None:
    ds = Dataset(root)
    state = vectors(ds.data(ds.episodes[2]).column("observation.state"))
    served = [
        dabi[i]["observation.state"].numpy()
        for i in range(len(dabi))
        if tuple(dabi._index[i][:2]) == (2, 0)
    ]
    assert np.array_equal(np.stack(served), state)


def test_normalisation_stats_cover_every_1khz_row(dabi: DabiDataset) -> None:
    stats = normalization_stats(dabi)
    follower = np.concatenate([e.follower for e in dabi.episodes])
    assert np.allclose(stats["observation.state"]["mean"], follower.mean(0), atol=1e-5)
    assert np.allclose(
        stats["action"]["max"], np.concatenate([e.leader for e in dabi.episodes]).max(0)
    )
    assert stats["observation.images.overhead"]["mean"].shape == (3, 1, 1)
    assert int(stats["action"]["count"][0]) == 3 * TICKS


def test_filters_and_limits(root: Path) -> None:
    one = DabiDataset([root], chunk_size=2, offsets=[4])  # default: chunks start 10 ms ahead
    assert len(one) == 3 * TICKS // 10 and one[0]["offset"] == 4
    assert one[0]["observation.images.overhead"].shape == (3, synthetic.HEIGHT, synthetic.WIDTH)
    tick = start_tick(0) + 4
    assert torch.equal(
        one[0]["action"][0],
        torch.from_numpy(synthetic.state(tick + 10, 0).reshape(-1).astype(np.float32)),
    )
    with pytest.raises(DatasetError, match="no episodes"):
        DabiDataset([root], chunk_size=2, outcomes={"dropped"})
    with pytest.raises(ValueError, match="offset"):
        DabiDataset([root], chunk_size=2, offsets=[10])
