"""Typed settings of the recorder service (environment prefix ``BIVLA_RECORDER_``)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from bivla.keys import DEFAULT_ROBOT


class RecorderSettings(BaseSettings):
    """What the recorder records and where.

    Attributes:
        root: folder of the recorder's output: ``root/raw/*.mcap`` (raw logs) and
            ``root/dataset/`` (LeRobotDataset v3.0, every episode whatever its outcome).
        dataset_dir, raw_dir: override ``root/dataset`` and ``root/raw``.
        robot: robot id whose keys are recorded.
        only_success: append only successful episodes to the dataset (raw logs are always kept).
        mcap_compression: chunk compression of the raw log.
        mcap_chunk_kb: MCAP chunk size, KiB; a SIGKILL loses at most the open chunk of the
            running episode (which is discarded anyway).
        video_codec: PyAV encoder of the dataset videos (``libx264`` = h264).
        video_crf: constant rate factor of the encoder (lower = better, bigger).
        grace_s: after ``episode_ended`` wait this long for stragglers of the episode, s.
        max_episode_s: an episode without an end event is abandoned after this much wall time, s.
        idle_timeout_s: ... or after this long without any of its messages, s.
        queue_capacity: messages buffered between zenoh and the recorder's worker.
    """

    model_config = SettingsConfigDict(env_prefix="BIVLA_RECORDER_", extra="forbid")

    root: Path = Path("recordings")
    dataset_dir: Path | None = None
    raw_dir: Path | None = None
    robot: str = DEFAULT_ROBOT
    only_success: bool = False
    mcap_compression: Literal["zstd", "lz4", "none"] = "zstd"
    mcap_chunk_kb: int = Field(256, ge=16, le=65536)
    video_codec: str = "libx264"
    video_crf: int = Field(18, ge=0, le=51)
    grace_s: float = Field(0.3, ge=0.0, le=10.0)
    max_episode_s: float = Field(600.0, gt=0.0)
    idle_timeout_s: float = Field(30.0, gt=0.0)
    queue_capacity: int = Field(32768, ge=1024)

    @property
    def dataset_path(self) -> Path:
        return self.dataset_dir or self.root / "dataset"

    @property
    def raw_path(self) -> Path:
        return self.raw_dir or self.root / "raw"
