"""Our dataset against LeRobot v3.0's contract, as lerobot's own source defines it.

Where each expectation comes from (huggingface/lerobot, ``src/lerobot/``):

* ``datasets/compute_stats.py``: ``DEFAULT_QUANTILES = [0.01, 0.10, 0.50, 0.90, 0.99]``, keys
  ``q{int(q * 100):02d}``; ``get_feature_stats`` gives ``min max mean std count`` and those
  quantiles for every feature whose dtype is not ``string``/``language`` (the default features
  ``timestamp``, ``frame_index``, ``episode_index``, ``index``, ``task_index`` included, shape
  ``(1,)``); images per channel ``(3, 1, 1)`` in ``[0, 1]``; ``count`` shape ``(1,)``;
  ``aggregate_feature_stats`` takes the min of the episodes' ``q01..q50`` and the max of
  ``q90``, ``q99``.
* ``configs/video.py`` ``is_depth_map``: ``feature["info"]["is_depth_map"]`` (canonical) or the
  legacy ``feature["info"]["video.is_depth_map"]``.
* ``datasets/utils.py`` ``create_lerobot_dataset_card``: front matter ``tags`` starting with
  ``LeRobot``, ``task_categories: [robotics]``, ``configs: [{config_name: default, data_files:
  data/*/*.parquet}]``; the card is the dataset's ``README.md``.
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from huggingface_hub import DatasetCard
from rec_helpers import aligned, write_dataset

from services.recorder.dataset import layout
from services.recorder.dataset.reader import Dataset, vectors
from services.recorder.dataset.validate import validate
from services.recorder.dataset.writer import DatasetWriter

QUANTILE_KEYS = ("q01", "q10", "q50", "q90", "q99")
STAT_KEYS = {"min", "max", "mean", "std", "count", *QUANTILE_KEYS}
DEFAULT_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("contract") / "dataset")


def _shape(feature: str) -> tuple[int, ...]:
    if feature in layout.IMAGE_KEYS:
        return (3, 1, 1)
    return (1,) if feature in DEFAULT_FEATURES else (15,)


def test_every_numeric_feature_has_lerobots_stats_with_quantiles(written: Path) -> None:
    ds = Dataset(written)
    stats = ds.stats()
    numeric = [k for k, f in ds.info["features"].items() if f["dtype"] not in ("string",)]
    assert set(stats) == set(numeric) >= {*DEFAULT_FEATURES, "observation.state"}
    for feature, values in stats.items():
        assert set(values) == STAT_KEYS, feature
        assert np.shape(values["count"]) == (1,)
        for name in STAT_KEYS - {"count"}:
            assert np.shape(values[name]) == _shape(feature), (feature, name)
        ordered = [np.asarray(values[q]) for q in ("min", *QUANTILE_KEYS, "max")]
        assert all((a <= b + 1e-12).all() for a, b in pairwise(ordered))
    for e in ds.episodes:  # per-episode stats carry the same keys
        for feature in numeric:
            assert all(e[f"stats/{feature}/{name}"] is not None for name in STAT_KEYS)


def test_quantiles_are_the_episodes_and_the_dataset_takes_their_envelope(written: Path) -> None:
    ds = Dataset(written)
    stats = ds.stats()["observation.state"]
    per_episode = []
    for e in ds.episodes:
        state = vectors(ds.data(e).column("observation.state")).astype(np.float64)
        got = np.array(e["stats/observation.state/q90"])
        np.testing.assert_allclose(got, np.quantile(state, 0.9, axis=0), atol=1e-6)
        per_episode.append({q: np.array(e[f"stats/observation.state/{q}"]) for q in QUANTILE_KEYS})
    np.testing.assert_array_equal(stats["q01"], np.min([p["q01"] for p in per_episode], axis=0))
    np.testing.assert_array_equal(stats["q50"], np.min([p["q50"] for p in per_episode], axis=0))
    np.testing.assert_array_equal(stats["q99"], np.max([p["q99"] for p in per_episode], axis=0))


def test_default_features_stats_match_the_data_columns(written: Path) -> None:
    ds = Dataset(written)
    stats = ds.stats()
    table = pq.read_table(ds.data_path(ds.episodes[-1]))
    assert stats["index"]["min"] == [0.0] and stats["index"]["max"] == [ds.info["total_frames"] - 1]
    assert stats["episode_index"]["max"] == [len(ds.episodes) - 1]
    assert stats["frame_index"]["max"] == [max(e["length"] for e in ds.episodes) - 1]
    assert stats["task_index"]["max"] == [ds.info["total_tasks"] - 1]
    assert stats["timestamp"]["max"][0] == pytest.approx(table.column("timestamp").to_numpy().max())
    assert stats["timestamp"]["count"] == [ds.info["total_frames"]]


def test_videos_say_they_are_not_depth_maps_in_both_keys(written: Path) -> None:
    features = Dataset(written).info["features"]
    for key in layout.IMAGE_KEYS:
        info = features[key]["info"]
        assert info["is_depth_map"] is False and info["video.is_depth_map"] is False


def test_the_card_is_a_hub_dataset_card_with_lerobots_front_matter(written: Path) -> None:
    card = DatasetCard.load(written / "README.md")
    assert card.data.tags[0] == "LeRobot"
    assert card.data.task_categories == ["robotics"]
    assert card.data.configs == [{"config_name": "default", "data_files": "data/*/*.parquet"}]
    assert card.data.license == "apache-2.0"
    assert "3 episodes, 180 frames at 100 fps" in card.text
    assert "'put ball downward'" in card.text and "Outcomes:** success 3" in card.text
    assert '"codebase_version": "v3.0"' in card.text  # meta/info.json, as lerobot shows it


def test_a_dataset_from_before_quantiles_still_opens_and_appends(tmp_path: Path) -> None:
    root = write_dataset(tmp_path / "old", conditions=("up",))
    path = root / layout.EPISODES_PATH
    table = pq.read_table(path)
    old = [n for n in table.column_names if n.split("/")[-1] in QUANTILE_KEYS]
    pq.write_table(table.drop_columns(old), path)  # what an earlier recorder wrote
    (root / "README.md").unlink()
    writer = DatasetWriter(root)  # repair re-derives stats.json and the card
    assert "q50" not in Dataset(root).stats()["observation.state"]
    assert (root / "README.md").is_file()
    writer.append(aligned(1, "down"))  # a new episode has them
    stats = Dataset(root).stats()["observation.state"]
    assert "mean" in stats and "q50" not in stats  # no envelope over an episode without them
    assert len(Dataset(root).episodes) == 2
    assert any("lacks ['q01'" in p for p in validate(root).problems)  # says what is missing
