"""The LeRobotDataset v3.0 layout this project writes: paths, features and ``info.json``.

Layout (``c`` = chunk index, ``f`` = file index)::

    README.md                                     the dataset card (Hub front matter)
    meta/info.json  meta/stats.json  meta/tasks.parquet
    meta/episodes/chunk-000/file-000.parquet      one row per episode
    data/chunk-{c:03d}/file-{f:03d}.parquet       frames at 100 Hz
    videos/observation.images.{cam}/chunk-{c:03d}/file-{f:03d}.mp4
    joints_1khz/chunk-{c:03d}/episode_{e:06d}.parquet   (this project: the 1 kHz record, DABI)

v3.0 lets any number of episodes share a file (``meta/episodes`` says which file and which
rows / time span hold each episode). This writer gives every episode its own data and video
file (file index = episode index within its chunk of 1000), so appending an episode only ever
creates new files and never rewrites an earlier episode's bytes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Final

from bivla.joints import STATE_NAMES
from bivla.keys import CAMERAS

CODEBASE_VERSION: Final = "v3.0"
FPS: Final = 100
CHUNKS_SIZE: Final = 1000
DATA_PATH: Final = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH: Final = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH: Final = "meta/episodes/chunk-000/file-000.parquet"
JOINTS_PATH: Final = "joints_1khz/chunk-{chunk_index:03d}/episode_{episode_index:06d}.parquet"
INFO_PATH: Final = "meta/info.json"
STATS_PATH: Final = "meta/stats.json"
TASKS_PATH: Final = "meta/tasks.parquet"
CARD_PATH: Final = "README.md"
STATE_KEY: Final = "observation.state"
ACTION_KEY: Final = "action"
IMAGE_KEYS: Final = tuple(f"observation.images.{camera}" for camera in CAMERAS)
CAMERA_OF: Final = dict(zip(IMAGE_KEYS, CAMERAS, strict=True))
INDEX_FEATURES: Final = ("timestamp", "frame_index", "episode_index", "index", "task_index")
STATS_FEATURES: Final = (STATE_KEY, ACTION_KEY, *IMAGE_KEYS, *INDEX_FEATURES)
"""Features with stats: every numeric one, LeRobot's default features (``timestamp``, ...) too."""


def chunk_file(episode_index: int) -> tuple[int, int]:
    """``(chunk_index, file_index)`` of an episode's own data and video files."""
    return divmod(episode_index, CHUNKS_SIZE)


def data_path(root: Path, episode_index: int) -> Path:
    c, f = chunk_file(episode_index)
    return root / DATA_PATH.format(chunk_index=c, file_index=f)


def video_path(root: Path, video_key: str, episode_index: int) -> Path:
    c, f = chunk_file(episode_index)
    return root / VIDEO_PATH.format(video_key=video_key, chunk_index=c, file_index=f)


def joints_path(root: Path, episode_index: int) -> Path:
    c, _ = chunk_file(episode_index)
    return root / JOINTS_PATH.format(chunk_index=c, episode_index=episode_index)


def video_feature(width: int, height: int, codec: str) -> dict[str, Any]:
    return {
        "dtype": "video",
        "shape": [height, width, 3],
        "names": ["height", "width", "channels"],
        "info": {
            "video.height": height,
            "video.width": width,
            "video.codec": codec,
            "video.pix_fmt": "yuv420p",
            "video.is_depth_map": False,  # lerobot <= 0.4 reads this key
            "is_depth_map": False,  # ... lerobot HEAD this one (configs.video.is_depth_map)
            "video.fps": FPS,
            "video.channels": 3,
            "has_audio": False,
        },
    }


def features(image_sizes: dict[str, tuple[int, int]], codec: str = "h264") -> dict[str, Any]:
    """The ``features`` map of ``info.json``; ``image_sizes``: video key -> ``(W, H)``."""
    state = {"dtype": "float32", "shape": [len(STATE_NAMES)], "names": list(STATE_NAMES)}
    result: dict[str, Any] = {STATE_KEY: state, ACTION_KEY: dict(state)}
    for key in IMAGE_KEYS:
        result[key] = video_feature(*image_sizes[key], codec)
    result["timestamp"] = {"dtype": "float32", "shape": [1], "names": None}
    for name in INDEX_FEATURES[1:]:
        result[name] = {"dtype": "int64", "shape": [1], "names": None}
    return result


def info_json(
    total_episodes: int,
    total_frames: int,
    total_tasks: int,
    feature_map: dict[str, Any],
    robot_type: str = "openmanipulator_x_bilateral",
) -> dict[str, Any]:
    """The content of ``meta/info.json``."""
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": total_episodes,
        "total_frames": total_frames,
        "total_tasks": total_tasks,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500,
        "fps": FPS,
        "splits": {"train": f"0:{total_episodes}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH,
        "features": feature_map,
        "joints_1khz_path": JOINTS_PATH,
    }
