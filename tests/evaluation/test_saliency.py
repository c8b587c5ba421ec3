"""Occlusion saliency: the maps' logic on a synthetic policy, and `bivla saliency` end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from services.evaluation.errors import EvaluationError
from services.evaluation.saliency import (
    OcclusionMap,
    ball_effects,
    chunk_change,
    occlusion_map,
    origins,
)
from services.evaluation.trials.results import TrialSpec
from services.evaluation.trials.trial import TrialRunner

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "checkpoints" / "bi-vla-default"
H, W = 18, 32
WATCHED = (slice(4, 8), slice(20, 24))  # rows, columns of camera 1 the fake policy reads


def bivla(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bivla.cli.main", *args], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)  # fmt: skip


def fake_run(state: np.ndarray, images: np.ndarray, text: np.ndarray | None) -> np.ndarray:
    """A policy whose chunk is the mean of one 4 x 4 region of camera 1, times the text's sum."""
    rows, cols = WATCHED
    seen = images[:, 1, :, rows, cols].mean(axis=(1, 2, 3))
    gain = 1.0 if text is None else text.sum(axis=1)
    return np.repeat((seen * gain)[:, None, None], 15, axis=2).repeat(10, axis=1)


def test_patches_cover_every_pixel_the_last_flush_with_the_edge() -> None:
    assert origins(32, 8, 8) == (0, 8, 16, 24)
    assert origins(18, 8, 8) == (0, 8, 10)
    assert origins(8, 8, 4) == (0,)
    with pytest.raises(EvaluationError, match="patch 20"):
        origins(18, 20, 8)


def test_the_map_lights_up_where_the_policy_looks_and_nowhere_else() -> None:
    rng = np.random.default_rng(0)
    images = rng.uniform(0, 1, size=(2, 3, H, W)).astype(np.float32)
    images[1, :, WATCHED[0], WATCHED[1]] = 1.0  # far from the image's mean: occluding it counts
    state, text = np.zeros(15, np.float32), np.ones(4, np.float32)
    looked = occlusion_map(fake_run, state, images, text, camera=1, patch=4, stride=4, batch=3)
    assert looked.effect.shape == (len(origins(H, 4, 4)), len(origins(W, 4, 4)))
    effect, x, y = looked.peak()
    assert effect > 0 and (x, y) == (22.0, 6.0)  # the centre of the watched region
    assert looked.at(21, 5) == effect and looked.at(2, 2) == 0.0
    assert np.count_nonzero(looked.effect) == 1  # only that patch moves the chunk
    ignored = occlusion_map(fake_run, state, images, text, camera=0, patch=4, stride=4)
    assert not ignored.effect.any()  # camera 0 is never read
    assert ball_effects(looked, {"ball": (22.0, 6.0), "gone": None}) == {
        "ball": round(effect, 4), "gone": None,
    }  # fmt: skip


def test_the_change_is_the_mean_norm_over_the_angle_columns() -> None:
    base = np.zeros((1, 2, 15))
    chunks = np.zeros((1, 2, 15))
    chunks[0, 0, :2] = (3.0, 4.0)  # row 0 moves by 5, row 1 not: mean 2.5
    chunks[0, :, 5:] = 100.0  # velocities and torques do not count
    assert chunk_change(chunks, base) == pytest.approx([2.5])


def test_pixels_average_the_patches_that_cover_them() -> None:
    occlusion = OcclusionMap(np.array([[1.0, 3.0]]), xs=(0, 2), ys=(0,), patch=4)
    pixels = occlusion.pixels(6, 4)
    assert pixels[0, 0] == 1.0 and pixels[0, 3] == 2.0 and pixels[0, 5] == 3.0


@pytest.mark.slow  # loads the shipped checkpoint and resets a real scene
def test_saliency_maps_the_shipped_policy_on_a_three_ball_scene(tmp_path: Path) -> None:
    out = tmp_path / "maps"
    result = bivla("saliency", "--policy", str(SHIPPED), "--task", "three-ball",
                   "--condition", "up", "--seed", "3", "--patch", "45", "--stride", "45",
                   "--out", str(out))  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads((out / "saliency.json").read_text())
    assert len(report["maps"]) == 4  # 2 instructions x 2 cameras
    assert sorted(p.name for p in out.glob("*.png")) == [
        "pick-ball-downward-gripper.png", "pick-ball-downward-overhead.png",
        "pick-ball-upward-gripper.png", "pick-ball-upward-overhead.png",
    ]  # fmt: skip
    overhead = report["ball_pixels"]["overhead"]
    assert set(overhead) == {"ball", "distractor1", "distractor2"}
    assert all(p is not None for p in overhead.values())  # the overhead camera sees every ball
    up = overhead["ball"][1] < overhead["distractor1"][1]  # Up's ball on the upper source
    assert up
    assert "overhead: peak" in result.stdout and "distractor1" in result.stdout
    later = bivla("saliency", "--policy", str(SHIPPED), "--task", "three-ball", "--condition",
                  "up", "--seed", "3", "--at", "0.5", "--patch", "45", "--stride", "45",
                  "--out", str(tmp_path / "later"))  # fmt: skip
    assert later.returncode == 0, later.stderr[-3000:]
    moved = json.loads((tmp_path / "later" / "saliency.json").read_text())
    assert (report["at_s"], moved["at_s"]) == (0.0, 0.5)
    assert moved["ball_pixels"]["gripper"] != report["ball_pixels"]["gripper"]  # the arm moved
    bad = bivla("saliency", "--policy", str(SHIPPED), "--task", "three-ball", "--condition",
                "up", "--patch", "0", "--out", str(out))  # fmt: skip
    assert bad.returncode == 2 and "--patch and --stride must be >= 1" in bad.stderr
    unknown = bivla("saliency", "--policy", str(SHIPPED), "--task", "three-ball", "--condition",
                    "sideways", "--out", str(out))  # fmt: skip
    assert unknown.returncode == 1 and "has no condition 'sideways'" in unknown.stderr


@pytest.mark.slow  # a real scene and robot
def test_a_moment_after_the_episode_ended_is_refused(tiny_bi_act: Path) -> None:
    runner = TrialRunner(tiny_bi_act, "two-target", time_limit=0.2)
    try:
        with pytest.raises(EvaluationError, match=r"the episode ended .* before 1 s"):
            runner.observe_at(TrialSpec("up", 0, "put ball upward"), 1.0)
        first = runner.observe_at(TrialSpec("up", 0, "put ball upward"), 0.0)
        assert first.time == 0.0 and first.overhead.data  # the scene as reset, framed
    finally:
        runner.close()
