"""The Dynamixel arm pair against two emulated buses, through dynamixel_sdk's packets: setup,
conversions, limits, and every fault giving a specific error with the follower's torque off."""

from __future__ import annotations

import contextlib
import time

import numpy as np
import pytest
from arms_helpers import Buses, settings_for

from services.arms import table
from services.arms.calibration import ArmCalibration, Calibration
from services.arms.dynamixel import DynamixelPair, open_pair
from services.arms.emulator.bus import emulated_calibration, emulated_pair
from services.arms.errors import BusFault, LimitFault, MotorFault, PortUnavailable
from services.arms.settings import ArmsSettings
from services.arms.units import XC330_T288, XM430_W350
from services.simulator.motor import XL430_W250_SLIDE


def follower_stopped(buses: Buses) -> bool:
    """Every follower motor has torque off (or a tripped watchdog) and drives no current."""
    buses[1].drain()
    return all(m.driving_current() == 0 and (not m.torque_on or m.watchdog_tripped)
               for m in buses[1].motors.values())  # fmt: skip


def positions(bus) -> list[float]:
    return [m.theta for m in bus.motors.values()]


@contextlib.contextmanager
def pair_on(buses: Buses, settings: ArmsSettings, calibration: Calibration | None = None):
    with open_pair(settings, calibration or emulated_calibration()) as pair:
        yield pair


def test_start_sets_current_control_watchdog_and_torque(buses, settings) -> None:
    with pair_on(buses, settings) as pair:
        np.testing.assert_allclose(pair.read_angles(), 0.0)
        for bus in buses:
            for motor in bus.motors.values():
                assert motor.get(table.OPERATING_MODE) == table.CURRENT_CONTROL_MODE
                assert motor.get(table.BUS_WATCHDOG) == 50 and motor.torque_on
    for bus in buses:
        bus.drain()  # the broadcast torque off has no status packet to wait for
    assert not any(m.torque_on for bus in buses for m in bus.motors.values())  # off on exit


def test_calibration_maps_counts_to_angles_and_currents_to_raw_units(buses, settings) -> None:
    arm = ArmCalibration(zero=(2000, 2048, 2048, 2048, 2048), direction=(-1, 1, 1, 1, 1))
    with pair_on(buses, settings, Calibration(leader=arm, follower=arm)) as pair:
        angles = pair.read_angles()
        np.testing.assert_allclose(angles[:, 0], -48 * 2 * np.pi / 4096)
        pair.write_currents(np.array([[0.5, 0, 0, 0, 0.7], [0, 0, 0, 0, 0]]))
        buses[0].drain()
        leader = buses[0].motors
        assert leader[11].driving_current() == round(-0.5 / XM430_W350.amp_per_unit)
        gripper_amps = 0.7 * XL430_W250_SLIDE.kt * 0.015 / XM430_W350.torque_constant
        assert leader[15].driving_current() == round(gripper_amps / XM430_W350.amp_per_unit)


def test_currents_move_the_follower_and_are_clipped(buses, settings) -> None:
    with pair_on(buses, settings) as pair:
        for _ in range(20):
            pair.read_angles()
            pair.write_currents(np.array([[0.0] * 5, [1.0, -1.0, 0, 0, 0]]))
        angles = pair.read_angles()
        assert angles[1, 0] > 0 > angles[1, 1] and np.all(angles[0] == 0)
        assert pair.velocity[1, 0] > 0 > pair.velocity[1, 1] and pair.current[1, 0] > 0
        pair.write_currents(np.full((2, 5), 50.0))
        buses[1].drain()
        limit = round(2.3 / XM430_W350.amp_per_unit)
        assert buses[1].motor(11).driving_current() == limit
        assert not buses[1].motor(11).rejected


def test_an_absent_port_names_itself(settings) -> None:
    bad = settings.model_copy(update={"leader_port": "/dev/ttyNOPE"})
    with pytest.raises(PortUnavailable, match=r"/dev/ttyNOPE.*cannot open the port"):
        open_pair(bad, emulated_calibration()).__enter__()


def run_until_fault(pair: DynamixelPair, error: type[Exception], match: str) -> None:
    """Ticks with a follower command until the pair raises ``error``; then more ticks: the pair
    keeps raising (or drops the command) and the follower does not move."""
    command = np.array([[0.0] * 5, [1.0] * 5])
    with pytest.raises(error, match=match):
        for _ in range(5):
            pair.read_angles()
            pair.write_currents(command)
    for _ in range(3):
        with contextlib.suppress(error):
            pair.read_angles()
        pair.write_currents(command)


@pytest.mark.parametrize("arm", [0, 1])
def test_unplugged_mid_run(buses, arm) -> None:
    with pair_on(buses, settings_for(buses, bus_watchdog_ms=100)) as pair:
        pair.read_angles()
        buses[arm].unplug()
        name = ("leader", "follower")[arm]
        run_until_fault(pair, BusFault, f"{name} arm on .*the port failed.*unplugged")
        if arm == 0:
            assert follower_stopped(buses)
        else:  # nothing reaches the follower now but its watchdog (100 ms) stops it
            deadline = time.monotonic() + 2.0
            while not follower_stopped(buses) and time.monotonic() < deadline:
                time.sleep(0.01)
            assert follower_stopped(buses)


def test_a_silent_motor_times_out(buses, settings) -> None:
    with pair_on(buses, settings) as pair:
        before = positions(buses[1])
        buses[0].motor(14).silent = True
        run_until_fault(pair, BusFault, r"leader arm .* ID 14 \(joint4\).*no status packet")
        assert follower_stopped(buses) and positions(buses[1]) == before


def test_a_corrupt_status_packet_is_a_crc_fault(buses, settings) -> None:
    with pair_on(buses, settings) as pair:
        buses[1].corrupt_next()
        run_until_fault(pair, BusFault, r"follower arm .*ID 11 \(joint1\).*corrupt.*CRC")
        assert follower_stopped(buses)


def test_a_hardware_error_is_a_motor_fault_with_its_cause(buses, settings) -> None:
    with pair_on(buses, settings) as pair:
        buses[1].motor(12).fail(1 << 5)
        run_until_fault(pair, MotorFault, r"follower .*ID 12 \(joint2\): hardware error: overload")
        assert follower_stopped(buses)
        with pytest.raises(MotorFault, match="restart the robot"):
            pair.resume()


def test_a_joint_beyond_its_range_turns_torque_off_until_moved_back(buses, settings) -> None:
    with pair_on(buses, settings) as pair:
        buses[1].motor(13).place(2048 + 1100)  # joint3 at 1.69 rad > 1.5
        run_until_fault(pair, LimitFault, r"follower joint3 at 1\.687 is outside")
        assert follower_stopped(buses)
        with pytest.raises(LimitFault):
            pair.resume()
        buses[1].motor(13).place(2048)
        pair.resume()
        assert all(m.torque_on for m in buses[1].motors.values())


def test_halt_and_resume_switch_torque(buses, settings) -> None:
    with pair_on(buses, settings) as pair:
        pair.halt()
        pair.write_currents(np.ones((2, 5)))
        assert follower_stopped(buses)
        pair.read_angles()  # reads go on while halted
        pair.resume()
        pair.write_currents(np.ones((2, 5)))
        buses[1].drain()
        assert buses[1].motor(11).driving_current() > 0


def test_a_long_gap_rearms_the_watchdog(buses) -> None:
    with pair_on(buses, settings_for(buses, bus_watchdog_ms=100)) as pair:
        time.sleep(0.25)  # > 100 ms: the emulated watchdogs trip
        assert buses[1].motor(11).watchdog_tripped
        pair.read_angles()
        pair.write_currents(np.ones((2, 5)))
        buses[1].drain()
        assert buses[1].motor(11).driving_current() > 0


def test_an_xc330_gripper_gets_its_own_current_units() -> None:
    with emulated_pair(ArmsSettings(gripper_model="xc330-t288")) as buses:
        settings = settings_for(buses, gripper_model="xc330-t288")
        with pair_on(buses, settings) as pair:
            pair.write_currents(np.array([[0, 0, 0, 0, 0.7], [0, 0, 0, 0, 0]]))
            buses[0].drain()
            amps = 0.7 * XL430_W250_SLIDE.kt * 0.015 / XC330_T288.torque_constant
            assert buses[0].motor(15).driving_current() == round(amps / 1e-3)
