"""The model's kinematics and inertials match the ROBOTIS reference; analytic FK/IK agree.

Reference numbers were computed once with MuJoCo from
``../shared/reference/open_manipulator_x/open_manipulator_x.xml`` (meshes stripped): body
positions (m) in the base frame and the gravity torque ``qfrc_bias`` of joints 1-4 (N*m) at
joint configurations (joint1..joint4, gripper). The project does not read ``../shared``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.simulator import kinematics
from services.simulator.errors import UnreachableError
from services.simulator.tasks import make_task
from services.simulator.workcell import Workcell

REFERENCE = [
    (
        [0, 0, 0, 0, 0],
        {
            "link4": (0.0360000, 0.0000000, 0.2045000),
            "link5": (0.1600000, 0.0000000, 0.2045000),
            "gripper_left": (0.2417000, 0.0210000, 0.2045000),
            "gripper_right": (0.2417000, -0.0210000, 0.2045000),
        },
        (0.0000000, -0.4383070, -0.3588428, -0.0637373),
    ),
    (
        [0.5, -0.4, 0.3, 0.6, 0.01],
        {
            "link4": (-0.0123442, -0.0132993, 0.2037418),
            "link5": (0.0959324, 0.0458525, 0.2161212),
            "gripper_left": (0.1439915, 0.1074316, 0.1769521),
            "gripper_right": (0.1737159, 0.0530215, 0.1769521),
        },
        (0.0000000, -0.2389728, -0.3555436, -0.0619416),
    ),
    (
        [-1.0, 0.8, -0.6, -0.9, -0.005],
        {
            "link4": (0.0706458, -0.0913354, 0.1484619),
            "link5": (0.1363078, -0.1935979, 0.1238269),
            "gripper_left": (0.1835335, -0.2375346, 0.1764595),
            "gripper_right": (0.1566064, -0.2548242, 0.1764595),
        },
        (0.0000000, -0.7348869, -0.3299584, -0.0406774),
    ),
    (
        [2.0, 0.3, 0.9, -1.2, 0.019],
        {
            "link4": (-0.0132829, 0.0552441, 0.1916906),
            "link5": (-0.0319813, 0.0961009, 0.0761177),
            "gripper_left": (-0.1023524, 0.1537447, 0.0761177),
            "gripper_right": (-0.0296086, 0.1870364, 0.0761177),
        },
        (0.0000000, -0.3908642, -0.1709431, -0.0637373),
    ),
]


@pytest.fixture(scope="module")
def cell() -> Workcell:
    return make_task("two-target").build_workcell()


@pytest.mark.parametrize(("angles", "bodies", "gravity"), REFERENCE)
def test_forward_kinematics_and_gravity_match_reference(
    cell: Workcell,
    angles: list[float],
    bodies: dict[str, tuple[float, float, float]],
    gravity: tuple[float, ...],
) -> None:
    cell.follower.set_state(np.array(angles, dtype=float))
    cell.forward()
    base = cell.follower.base_position()
    for body, expected in bodies.items():
        actual = cell.data.body(f"follower/{body}").xpos - base
        np.testing.assert_allclose(actual, expected, atol=1e-3, err_msg=body)
    np.testing.assert_allclose(cell.follower.gravity_torque()[:4], gravity, atol=1e-4)


@pytest.mark.parametrize("angles", [row[0] for row in REFERENCE] + [[0.3, 0.2, 0.4, 0.9, 0.0]])
def test_analytic_forward_matches_mujoco_tcp(cell: Workcell, angles: list[float]) -> None:
    cell.follower.set_state(np.array(angles, dtype=float))
    cell.forward()
    position, pitch = kinematics.forward(np.array(angles))
    tcp = cell.follower.tcp_position() - cell.follower.base_position()
    np.testing.assert_allclose(position, tcp, atol=1e-9)
    assert pitch == pytest.approx(sum(angles[1:4]))


@pytest.mark.parametrize(
    ("xyz", "pitch"),
    [((0.22, 0.0, 0.022), math.pi / 2), ((0.14, 0.12, 0.1), math.pi / 2), ((0.2, -0.1, 0.15), 0.8)],
)
def test_inverse_kinematics_round_trip(xyz: tuple[float, float, float], pitch: float) -> None:
    q = kinematics.inverse(np.array(xyz), pitch)
    position, achieved = kinematics.forward(q)
    np.testing.assert_allclose(position, xyz, atol=1e-9)
    assert achieved == pytest.approx(pitch)


def test_inverse_kinematics_rejects_unreachable_points() -> None:
    with pytest.raises(UnreachableError, match="out of reach"):
        kinematics.inverse(np.array([0.6, 0.0, 0.05]), 0.0)
    with pytest.raises(UnreachableError, match="joint limits"):
        kinematics.inverse(np.array([0.22, 0.0, 0.09]), math.pi / 2)
