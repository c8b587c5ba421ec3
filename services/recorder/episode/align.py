"""Turn an episode's 1 kHz joints and 100 Hz frames into dataset rows (one row per frame).

Row ``i`` is frame ``i`` of every camera (frames matched by simulation time);
``observation.state`` is the follower and ``action`` the leader at that same time.
The 1 kHz record is trimmed to the frames' span so that 1 kHz index ``j`` pairs with frame
``frame_index[j]`` (``= j // 10`` when nothing was lost).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bivla.keys import CAMERAS
from bivla.messages import Frame
from services.recorder.episode.buffer import EpisodeInfo, JointRecord
from services.recorder.episode.images import frame_to_rgb
from services.recorder.errors import EpisodeError

TIME_TOLERANCE = 5e-7
"""Two times closer than this (s) are the same instant."""
FRAME_PERIOD = 0.01
"""Camera period in simulation time, s (100 Hz)."""


@dataclass
class AlignedEpisode:
    """An episode ready to be written.

    Attributes:
        info: episode facts.
        frame_time: ``(F,)`` simulation time of each row, s.
        state: ``(F, 15)`` follower state at each row (float64).
        action: ``(F, 15)`` leader state at each row (float64).
        images: camera -> ``(F, H, W, 3)`` uint8 RGB.
        joints: the 1 kHz record from the first frame to 10 ms after the last.
        frame_index: ``(N,)`` int64, the row each 1 kHz sample pairs with.
        missing_joints: rows whose time had no joint sample (the previous one was used).
    """

    info: EpisodeInfo
    frame_time: np.ndarray
    state: np.ndarray
    action: np.ndarray
    images: dict[str, np.ndarray]
    joints: JointRecord
    frame_index: np.ndarray
    missing_joints: int = 0

    @property
    def length(self) -> int:
        return len(self.frame_time)


def _time_keys(times: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(times) / TIME_TOLERANCE / 2).astype(np.int64)


def common_frames(frames: dict[str, list[Frame]]) -> dict[str, list[Frame]]:
    """Keep, for every camera, the frames whose time every camera has (sorted by time)."""
    missing = [c for c in CAMERAS if not frames.get(c)]
    if missing:
        raise EpisodeError(f"no frames from camera(s) {', '.join(missing)}")
    common = set.intersection(*(set(_time_keys([f.time for f in frames[c]])) for c in CAMERAS))
    if not common:
        raise EpisodeError("the cameras share no frame time")
    result = {}
    for camera in CAMERAS:
        chosen = {
            int(k): f
            for k, f in zip(
                _time_keys([f.time for f in frames[camera]]), frames[camera], strict=True
            )
            if int(k) in common
        }
        result[camera] = [chosen[k] for k in sorted(chosen)]
    return result


def joint_rows(joints: JointRecord, times: np.ndarray) -> tuple[np.ndarray, int]:
    """Index of the joint sample at each of ``times`` (the latest one before it when none is
    at that time) and how many times had no sample of their own."""
    if len(joints) == 0:
        raise EpisodeError("the episode has no joint samples")
    idx = np.searchsorted(joints.time, times - TIME_TOLERANCE)
    idx = np.clip(idx, 0, len(joints) - 1)
    exact = np.abs(joints.time[idx] - times) <= TIME_TOLERANCE
    before = np.clip(np.searchsorted(joints.time, times, side="right") - 1, 0, len(joints) - 1)
    return np.where(exact, idx, before), int(np.count_nonzero(~exact))


def trim_joints(joints: JointRecord, frame_time: np.ndarray) -> tuple[JointRecord, np.ndarray]:
    """The 1 kHz samples in ``[t_first_frame, t_last_frame + 10 ms)`` and their row index."""
    start = frame_time[0] - TIME_TOLERANCE
    stop = frame_time[-1] + FRAME_PERIOD - TIME_TOLERANCE
    keep = (joints.time >= start) & (joints.time < stop)
    trimmed = JointRecord(
        joints.time[keep], joints.seq[keep], joints.leader[keep], joints.follower[keep]
    )
    rows = np.searchsorted(frame_time - TIME_TOLERANCE, trimmed.time, side="right") - 1
    return trimmed, rows.astype(np.int64)


def align(info: EpisodeInfo, joints: JointRecord, frames: dict[str, list[Frame]]) -> AlignedEpisode:
    """Build the rows of an episode.

    Raises:
        EpisodeError: a camera sent no frame, the cameras share no time, or no joints came.
    """
    matched = common_frames(frames)
    frame_time = np.array([f.time for f in matched[CAMERAS[0]]], dtype=np.float64)
    rows, missing = joint_rows(joints, frame_time)
    images = {c: np.stack([frame_to_rgb(f) for f in matched[c]]) for c in CAMERAS}
    trimmed, frame_index = trim_joints(joints, frame_time)
    return AlignedEpisode(
        info=info,
        frame_time=frame_time,
        state=joints.follower[rows],
        action=joints.leader[rows],
        images=images,
        joints=trimmed,
        frame_index=frame_index,
        missing_joints=missing,
    )
