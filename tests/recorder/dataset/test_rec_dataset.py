"""The LeRobotDataset v3.0 writer and the validator: what we write is valid, broken is not."""

from __future__ import annotations

import errno
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import rec_synthetic as synthetic
from rec_helpers import CONDITIONS, TICKS, aligned, start_tick, write_dataset

from bivla.joints import STATE_NAMES
from services.recorder.dataset import layout
from services.recorder.dataset.reader import Dataset, vectors
from services.recorder.dataset.validate import validate
from services.recorder.dataset.video import decode_video
from services.recorder.dataset.writer import DatasetWriter
from services.recorder.errors import EpisodeError, StorageError


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("ds") / "dataset")


@pytest.fixture()
def copy(written: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(written, tmp_path / "copy"))


def test_the_layout_and_metadata_are_v3(written: Path) -> None:
    info = json.loads((written / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 100
    assert info["total_episodes"] == 3 and info["total_frames"] == 3 * TICKS // 10
    assert info["features"]["observation.state"]["names"] == list(STATE_NAMES)
    assert info["features"]["observation.images.gripper"]["info"]["video.codec"] == "h264"
    for path in (
        "meta/stats.json",
        "meta/tasks.parquet",
        "meta/episodes/chunk-000/file-000.parquet",
        "data/chunk-000/file-000.parquet",
        "videos/observation.images.overhead/chunk-000/file-000.mp4",
        "joints_1khz/chunk-000/episode_000002.parquet",
    ):
        assert (written / path).is_file(), path
    ds = Dataset(written)
    assert ds.tasks() == ["put ball upward", "put ball downward"]
    assert [e["condition"] for e in ds.episodes] == list(CONDITIONS)
    assert [e["dataset_from_index"] for e in ds.episodes] == [0, 60, 120]
    assert {e["outcome"] for e in ds.episodes} == {"success"}


def test_rows_read_back_equal_what_was_written(written: Path) -> None:
    ds = Dataset(written)
    episode = ds.episodes[1]
    table = ds.data(episode)
    ticks = start_tick(1) + 10 * np.arange(table.num_rows)
    expected = np.stack([synthetic.state(t, 1).reshape(-1) for t in ticks]).astype(np.float32)
    assert np.array_equal(vectors(table.column("observation.state")), expected)
    assert np.allclose(table.column("timestamp").to_numpy(), np.arange(60) / 100)
    assert table.column("task_index").to_pylist() == [1] * 60
    record = ds.joints_1khz(episode)
    assert np.array_equal(record.joints.seq, start_tick(1) + np.arange(TICKS))
    assert np.array_equal(record.joints.leader[5], synthetic.state(start_tick(1) + 5, 0).ravel())
    video = decode_video(ds.video_path(episode, "observation.images.overhead"))
    assert video.shape == (60, synthetic.HEIGHT, synthetic.WIDTH, 3)
    levels = video[:, :, :, 1].mean(axis=(1, 2))
    want = [synthetic.level(start_tick(1) // 10 + i) for i in range(60)]
    assert np.abs(levels - want).max() < 3.0


def test_stats_pool_the_episodes(written: Path) -> None:
    stats = Dataset(written).stats()
    ds = Dataset(written)
    state = np.concatenate([vectors(ds.data(e).column("observation.state")) for e in ds.episodes])
    assert np.allclose(stats["observation.state"]["mean"], state.mean(0), atol=1e-5)
    assert np.allclose(stats["observation.state"]["std"], state.std(0), atol=1e-5)
    action = np.concatenate([vectors(ds.data(e).column("action")) for e in ds.episodes])
    assert np.allclose(stats["action"]["min"], action.min(0))
    assert np.array(stats["observation.images.overhead"]["mean"]).shape == (3, 1, 1)
    assert stats["observation.state"]["count"] == [180]


def test_the_validator_accepts_what_we_write(written: Path) -> None:
    report = validate(written)
    assert report.ok, report.problems
    assert (report.episodes, report.frames) == (3, 180)


def _rewrite_episodes(root: Path, change) -> None:
    path = root / layout.EPISODES_PATH
    rows = pq.read_table(path).to_pylist()
    change(rows)
    pq.write_table(pa.Table.from_pylist(rows), path)


@pytest.mark.parametrize(
    ("breakage", "message"),
    [
        (
            lambda r: (r / "videos/observation.images.gripper/chunk-000/file-001.mp4").unlink(),
            "episode 1: cannot read video",
        ),
        (lambda r: (r / "data/chunk-000/file-002.parquet").unlink(), "missing"),
        (lambda r: (r / "meta/stats.json").unlink(), "stats.json"),
        (lambda r: (r / "meta/info.json").unlink(), "not a dataset"),
        (lambda r: _rewrite_episodes(r, lambda rows: rows[0].update(length=59)), "59"),
        (lambda r: _rewrite_episodes(r, lambda rows: rows.pop()), "total_episodes=3"),
        (
            lambda r: (r / "videos/observation.images.overhead/chunk-000/file-000.mp4").write_bytes(
                b"\x00" * 100
            ),
            "cannot read video",
        ),
    ],
    ids=[
        "missing-video",
        "missing-data",
        "missing-stats",
        "missing-info",
        "wrong-count",
        "episode-gone",
        "corrupt-video",
    ],
)
def test_the_validator_rejects_broken_variants(copy: Path, breakage, message: str) -> None:
    breakage(copy)
    report = validate(copy)
    assert not report.ok
    assert any(message in p for p in report.problems), report.problems


def test_a_video_with_a_missing_frame_is_a_count_mismatch(copy: Path, written: Path) -> None:
    from services.recorder.dataset.video import encode_video

    path = copy / "videos/observation.images.overhead/chunk-000/file-000.mp4"
    frames = decode_video(path)
    encode_video(path, frames[:-1], 100)
    report = validate(copy)
    assert any("59 frames" in p for p in report.problems), report.problems


def test_reopening_removes_uncommitted_files_and_appends(copy: Path) -> None:
    orphan = copy / "data/chunk-000/file-003.parquet"
    shutil.copy(copy / "data/chunk-000/file-000.parquet", orphan)
    (copy / "videos/observation.images.overhead/chunk-000/file-003.mp4.tmp").write_bytes(b"x")
    writer = DatasetWriter(copy)
    assert not orphan.exists()
    assert writer.append(aligned(3, "down")) == 3
    assert validate(copy).ok
    assert Dataset(copy).episodes[3]["episode_id"] == "ep3"


def test_an_episode_of_another_image_size_is_refused(copy: Path) -> None:
    ep = aligned(3)
    ep.images = {c: np.zeros((len(v), 32, 32, 3), np.uint8) for c, v in ep.images.items()}
    with pytest.raises(EpisodeError, match="32x32"):
        DatasetWriter(copy).append(ep)


def test_an_unwritable_root_is_a_clear_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(StorageError, match="cannot write"):
        DatasetWriter(blocker / "dataset")


def test_disk_full_leaves_the_dataset_unchanged(copy: Path, monkeypatch) -> None:
    import services.recorder.storage as storage

    def full(table, where) -> None:
        Path(where).write_bytes(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    writer = DatasetWriter(copy)
    monkeypatch.setattr(storage.pq, "write_table", full)
    with pytest.raises(StorageError, match="disk full"):
        writer.append(aligned(3))
    monkeypatch.undo()
    assert not list(copy.rglob("*.tmp"))
    assert validate(copy).ok and len(Dataset(copy).episodes) == 3


def test_info_names_the_codec_the_videos_were_written_with(tmp_path: Path) -> None:
    from rec_helpers import aligned

    from services.recorder.dataset.video import probe_video

    writer = DatasetWriter(tmp_path / "ds", codec="mpeg4")
    writer.append(aligned(0, CONDITIONS[0], TICKS))
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    video = tmp_path / "ds/videos/observation.images.overhead/chunk-000/file-000.mp4"
    assert info["features"]["observation.images.overhead"]["info"]["video.codec"] == "mpeg4"
    assert probe_video(video)["codec"] == "mpeg4"


def test_videos_are_encoded_on_one_thread_so_the_same_frames_give_the_same_bytes(
    tmp_path: Path,
) -> None:
    # x264's threads made a demonstration's bytes (and the data hash) differ now and then;
    # x264 writes its settings into the stream, so they are read back from the file
    from services.recorder.dataset.video import encode_video

    frames = np.random.default_rng(0).integers(0, 255, (12, 126, 224, 3), dtype=np.uint8)
    first, second = tmp_path / "a.mp4", tmp_path / "b.mp4"
    encode_video(first, frames, 100)
    encode_video(second, frames, 100)
    assert b" threads=1 " in first.read_bytes()
    assert first.read_bytes() == second.read_bytes()
