"""``bivla sim check|scripted|snapshot`` through the real entry point."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from bivla.cli.main import main


def test_sim_check_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "check", "--json", "--frames", "3"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] is True
    assert set(report["scenes"]) == {"two-target", "two-source", "three-ball"}
    assert report["render_ms"]["native"]["size"] == [360, 640]
    assert report["render_ms"]["policy"]["overhead"] > 0
    assert report["speed"]["physics_x_realtime"] > 1.0


def test_sim_scripted_json(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "sim",
            "scripted",
            "--task",
            "two-target",
            "--condition",
            "down",
            "--seeds",
            "1",
            "--first-seed",
            "4",
            "--json",
        ]
    )
    assert code == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["task"] == "two-target" and row["condition"] == "down"
    assert row["rates"] == {"pick": 1.0, "move": 1.0, "place": 1.0, "success": 1.0}
    assert row["trials"][0]["seed"] == 4
    assert row["trials"][0]["outcome"] == "success"


def test_sim_snapshot_writes_both_cameras(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        main(
            [
                "sim",
                "snapshot",
                "--task",
                "three-ball",
                "--condition",
                "down",
                "--size",
                "90x160",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    for role in ("overhead", "gripper"):
        image = cv2.imread(str(tmp_path / f"three-ball_down_{role}.png"))
        assert image is not None and image.shape == (90, 160, 3)
    assert "three-ball_down_overhead.png" in capsys.readouterr().out


def test_bad_size_is_a_usage_error() -> None:
    with pytest.raises(SystemExit):
        main(["sim", "snapshot", "--task", "two-target", "--size", "big", "--out", "x"])


def test_bad_seed_count_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "scripted", "--seeds", "0"]) == 2
    assert "--seeds" in capsys.readouterr().err


def test_sim_snapshot_during_the_scripted_demo(tmp_path: Path) -> None:
    assert (
        main(
            [
                "sim",
                "snapshot",
                "--task",
                "two-target",
                "--at",
                "5.5",
                "--size",
                "36x64",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert (tmp_path / "two-target_up_t5500ms_gripper.png").is_file()
    assert (
        main(
            [
                "sim",
                "snapshot",
                "--task",
                "two-target",
                "--at",
                "99",
                "--size",
                "36x64",
                "--out",
                str(tmp_path),
            ]
        )
        == 2
    )
