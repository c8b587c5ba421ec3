"""``bivla dataset info|validate|plot``."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from rec_helpers import write_dataset

from bivla.cli.main import main


@pytest.fixture(scope="module")
def root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("cli") / "dataset", ("up", "down"), ticks=300)


def test_info_lists_episodes_tasks_and_outcomes(root: Path, capsys) -> None:
    assert main(["dataset", "info", str(root)]) == 0
    out = capsys.readouterr().out
    assert "2 episodes, 60 frames" in out and "'put ball downward'" in out
    assert main(["dataset", "info", str(root), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["conditions"] == {"up": 1, "down": 1} and data["outcomes"] == {"success": 2}
    assert data["episode_rows"][1]["joints_1khz/length"] == 300


def test_validate_exit_code_and_json(root: Path, tmp_path: Path, capsys) -> None:
    assert main(["dataset", "validate", str(root)]) == 0
    assert "valid LeRobotDataset v3.0 (2 episodes, 60 frames)" in capsys.readouterr().out
    assert main(["dataset", "validate", str(tmp_path), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert not report["ok"] and "not a dataset" in report["problems"][0]


def test_plot_draws_up_red_and_down_blue(root: Path, tmp_path: Path) -> None:
    out = tmp_path / "plot.png"
    assert main(["dataset", "plot", str(root), "--out", str(out)]) == 0
    image = cv2.imread(str(out))
    assert image is not None and image.shape[1] == 1100
    b, g, r = (image[:, :, i].astype(int) for i in range(3))
    red = np.count_nonzero((r - b > 80) & (r - g > 80))
    blue = np.count_nonzero((b - r > 80) & (b - g > 40))
    assert red > 100 and blue > 100


def test_info_on_a_missing_folder_is_a_one_line_error(tmp_path: Path, capsys) -> None:
    assert main(["dataset", "info", str(tmp_path / "nope")]) == 2
    assert "not a dataset" in capsys.readouterr().err
