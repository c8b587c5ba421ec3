"""The calibration file: measured from two poses, saved, validated on load."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from services.arms.calibration import (
    GRIPPER_CLOSED_M,
    GRIPPER_OPEN_M,
    ArmCalibration,
    Calibration,
    load,
    measure,
    save,
)
from services.arms.errors import CalibrationError


@pytest.mark.parametrize("travel", [400, -400])
def test_measure_maps_the_zero_pose_and_both_gripper_ends(travel: int) -> None:
    zero_pose = (2100, 2000, 2048, 1990, 3000)
    arm = measure(zero_pose, 3000 + travel, (1, -1, 1, 1, 1))
    np.testing.assert_allclose(arm.angles(np.array(zero_pose))[:4], 0.0)
    assert arm.angles(np.array(zero_pose))[4] == pytest.approx(GRIPPER_CLOSED_M, abs=1e-4)
    opened = np.array((*zero_pose[:4], 3000 + travel))
    assert arm.angles(opened)[4] == pytest.approx(GRIPPER_OPEN_M, abs=1e-4)
    assert arm.direction[1] == -1 and arm.direction[4] == (1 if travel > 0 else -1)
    np.testing.assert_array_equal(arm.counts(arm.angles(opened)), opened)


def test_a_gripper_that_did_not_move_is_refused() -> None:
    with pytest.raises(CalibrationError, match="gripper moved 10 counts"):
        measure((2048,) * 5, 2058, (1, 1, 1, 1, 1))


def test_save_then_load_round_trips(tmp_path: Path) -> None:
    arm = ArmCalibration(zero=(1, 2, 3, 4, 5), direction=(1, -1, 1, -1, 1))
    calibration = Calibration(leader=arm, follower=arm)
    save(calibration, tmp_path / "sub" / "c.json")
    assert load(tmp_path / "sub" / "c.json") == calibration


ZERO = {"zero": [0] * 5}
INVALID = [
    ("{not json", "is not JSON"),
    (json.dumps({"leader": {"zero": [1, 2, 3]}}), r"leader\.zero"),
    (json.dumps({"leader": {**ZERO, "direction": [2, 1, 1, 1, 1]}, "follower": ZERO}),
     r"leader\.direction\.0"),
    (json.dumps({"version": 2, "leader": ZERO, "follower": ZERO}), "version"),
    (" " * 70_000, "64 KiB"),
]  # fmt: skip


@pytest.mark.parametrize(("content", "message"), INVALID)
def test_invalid_files_name_the_field(tmp_path: Path, content: str, message: str) -> None:
    path = tmp_path / "c.json"
    path.write_text(content)
    with pytest.raises(CalibrationError, match=message):
        load(path)


def test_a_missing_file_says_how_to_make_one(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match="bivla arms calibrate"):
        load(tmp_path / "nope.json")
