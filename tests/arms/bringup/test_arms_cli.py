"""``bivla arms check / calibrate / bench`` and ``bivla robot --arms`` against the emulator."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest
from arms_helpers import LATENCY_MS

from bivla.cli.main import main
from services.arms.calibration import load
from services.arms.emulator.bus import emulated_pair
from services.arms.settings import ArmsSettings
from services.arms.units import XC330_T288


@pytest.fixture(autouse=True)
def _patient_bus(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BIVLA_ARMS_LATENCY_MS", str(LATENCY_MS))


def ports(buses) -> list[str]:
    return ["--leader-port", buses[0].path, "--follower-port", buses[1].path]


def test_check_lists_every_motor_and_passes(buses, capsys) -> None:
    assert main(["arms", "check", *ports(buses)]) == 0
    out = capsys.readouterr().out
    assert out.count("XM430-W350 fw 52 mode 3 limit 3.21 A 12.0 V") == 10
    assert "all motors answer as expected" in out


def test_check_names_a_silent_id_a_wrong_model_and_a_hardware_error(buses, capsys) -> None:
    buses[0].motor(14).silent = True
    buses[1].motor(15).units = XC330_T288
    buses[1].motor(15).set((0, 2), XC330_T288.model_number)
    buses[1].motor(12).fail(1 << 2)
    assert main(["arms", "check", *ports(buses)]) == 1
    out = capsys.readouterr().out
    assert "problem: leader joint4 ID 14: no reply" in out
    assert "problem: follower gripper ID 15: is XC330-T288, expected XM430-W350" in out
    assert "problem: follower joint2 ID 12: hardware error: overheating" in out


def test_check_finds_the_baud_rate_the_motors_run_at(capsys, monkeypatch) -> None:
    monkeypatch.setenv("BIVLA_ARMS_LATENCY_MS", "60")  # each silent ping waits 2 x this
    with emulated_pair(ArmsSettings(baud=1_000_000)) as buses:
        assert main(["arms", "check", *ports(buses), "--baud", "4000000"]) == 1
    out = capsys.readouterr().out
    assert "the motors answer at 1000000 bit/s: pass --baud 1000000" in out


def test_check_names_an_absent_port(capsys) -> None:
    assert main(["arms", "check", "--leader-port", "/dev/nope0", "--follower-port",
                 "/dev/nope1"]) == 1  # fmt: skip
    out = capsys.readouterr().out
    assert "/dev/nope0: cannot open the port" in out and "/dev/nope1" in out


def test_calibrate_reads_both_poses_and_saves(buses, tmp_path: Path, monkeypatch) -> None:
    class Hand(io.StringIO):
        """Enter at each prompt; before the second, the grippers open by 400 counts."""

        def readline(self, *args) -> str:
            self.presses = getattr(self, "presses", 0) + 1
            if self.presses == 2:
                for bus in buses:
                    bus.motor(15).place(2048 + 400)
            return "\n"

    monkeypatch.setattr("sys.stdin", Hand())
    out = tmp_path / "c.json"
    assert main(["arms", "calibrate", *ports(buses), "--out", str(out)]) == 0
    calibration = load(out)
    assert calibration.follower.zero[:4] == (2048,) * 4
    assert calibration.follower.direction[4] == 1


def test_bench_measures_the_emulated_loop_rate(buses, capsys) -> None:
    assert main(["arms", "bench", *ports(buses), "--ticks", "200", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["ticks"] == 200 and figures["rate_hz"] > 0
    assert figures["bytes_per_arm_tick"] == 153
    assert figures["wire_limited_rate_hz"] == pytest.approx(4e6 / 1530)
    buses[1].drain()
    assert buses[1].ticks == 200 and not any(m.torque_on for m in buses[1].motors.values())


def test_robot_refuses_dynamixel_arms_without_a_calibration(buses, capsys) -> None:
    assert main(["robot", "--arms", "dynamixel", *ports(buses)]) == 2
    assert "need a calibration file" in capsys.readouterr().err


def test_robot_refuses_dynamixel_arms_in_lockstep(buses, capsys) -> None:
    assert main(["robot", "--arms", "dynamixel", "--clock", "lockstep", *ports(buses)]) == 2
    assert "runs on the realtime clock" in capsys.readouterr().err
