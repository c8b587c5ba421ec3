"""Write one episode's own files: 100 Hz data parquet, 1 kHz joints parquet, one MP4 per camera."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from bivla.joints import STATE_DIM
from services.recorder.dataset import layout
from services.recorder.dataset.video import encode_video
from services.recorder.episode.align import AlignedEpisode
from services.recorder.storage import atomic_write, write_parquet


def _vectors(values: np.ndarray, dtype: pa.DataType) -> pa.Array:
    """``(N, D)`` -> a fixed-size list column of N lists of D values (what Hugging Face
    ``datasets`` writes for a ``Sequence(length=D)`` feature)."""
    flat = pa.array(np.ascontiguousarray(values).reshape(-1), type=dtype)
    return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])


def data_table(ep: AlignedEpisode, episode_index: int, first_index: int, task_index: int):
    """The 100 Hz rows of an episode (``timestamp = frame_index / fps``)."""
    n = ep.length
    frame_index = np.arange(n, dtype=np.int64)
    return pa.table(
        {
            layout.STATE_KEY: _vectors(ep.state.astype(np.float32), pa.float32()),
            layout.ACTION_KEY: _vectors(ep.action.astype(np.float32), pa.float32()),
            "timestamp": pa.array((frame_index / layout.FPS).astype(np.float32)),
            "frame_index": pa.array(frame_index),
            "episode_index": pa.array(np.full(n, episode_index, np.int64)),
            "index": pa.array(first_index + frame_index),
            "task_index": pa.array(np.full(n, task_index, np.int64)),
        }
    )


def joints_table(ep: AlignedEpisode) -> pa.Table:
    """The 1 kHz record: ``time`` (s), ``seq``, ``frame_index`` (row it pairs with),
    ``leader`` and ``follower`` (15 float64 each, ``STATE_NAMES`` order)."""
    joints = ep.joints
    return pa.table(
        {
            "time": pa.array(joints.time),
            "seq": pa.array(joints.seq),
            "frame_index": pa.array(ep.frame_index),
            "leader": _vectors(joints.leader.reshape(-1, STATE_DIM), pa.float64()),
            "follower": _vectors(joints.follower.reshape(-1, STATE_DIM), pa.float64()),
        }
    )


def write_episode_files(
    root: Path,
    ep: AlignedEpisode,
    episode_index: int,
    first_index: int,
    task_index: int,
    codec: str = "libx264",
    crf: int = 18,
) -> list[Path]:
    """Write the episode's data, joints and video files (each atomically); return their paths.

    Raises:
        StorageError: a file cannot be written.
    """
    written = []
    path = layout.data_path(root, episode_index)
    write_parquet(path, data_table(ep, episode_index, first_index, task_index))
    written.append(path)
    path = layout.joints_path(root, episode_index)
    write_parquet(path, joints_table(ep))
    written.append(path)
    for key, camera in layout.CAMERA_OF.items():
        path = layout.video_path(root, key, episode_index)
        frames = ep.images[camera]
        atomic_write(path, lambda tmp, f=frames: encode_video(tmp, f, layout.FPS, codec, crf))
        written.append(path)
    return written
