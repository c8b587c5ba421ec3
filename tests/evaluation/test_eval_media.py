"""Evaluation media: a trial's mp4 and the joint-trajectory figure."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from bivla.messages import Frame, FrameEncoding
from services.evaluation.media import render_joints, write_joint_plot, write_trial_video
from services.recorder.dataset.video import probe_video


def frame(camera: str, seq: int, jpeg: bool) -> Frame:
    image = np.full((126, 224, 3), 40 * seq % 255, np.uint8)
    data = cv2.imencode(".jpg", image)[1].tobytes() if jpeg else image.tobytes()
    encoding = FrameEncoding.JPEG if jpeg else FrameEncoding.RAW
    return Frame(
        time=seq * 0.04,
        seq=seq,
        camera=camera,
        encoding=encoding,
        width=224,
        height=126,
        data=data,
        episode="e",
    )


@pytest.mark.parametrize("jpeg", [True, False])
def test_a_trial_video_puts_both_cameras_side_by_side(tmp_path: Path, jpeg: bool) -> None:
    frames = [frame(c, s, jpeg) for s in range(6) for c in ("gripper", "overhead")]
    frames.append(frame("overhead", 6, jpeg))  # an incomplete capture is left out
    path = write_trial_video(tmp_path / "v" / "t.mp4", frames, "two-target up seed 0")
    info = probe_video(path)
    assert (info["codec"], info["width"], info["frames"], info["fps"]) == ("h264", 448, 6, 25.0)
    with pytest.raises(ValueError, match="no complete camera capture"):
        write_trial_video(tmp_path / "none.mp4", frames[-1:], "x")


def test_the_joint_plot_draws_every_trial(tmp_path: Path) -> None:
    t = np.linspace(0.0, 2.0, 40)
    angles = np.stack([np.sin(t + i) for i in range(5)], axis=1)
    curves = [
        ("up", t, angles, angles),
        ("down", t, -angles, -angles),
        ("up", t[:1], angles[:1], angles[:1]),
    ]
    image = render_joints(curves, "title")
    assert image.shape == (40 + 170 * 5 + 20, 1100, 3)
    assert (image == (40, 40, 220)).all(axis=2).any()  # red Up
    assert (image == (220, 90, 30)).all(axis=2).any()  # blue Down
    assert cv2.imread(str(write_joint_plot(tmp_path / "j.png", curves, "t"))).shape == image.shape
    with pytest.raises(ValueError, match="no trial"):
        render_joints(curves[2:], "nothing to plot")
