"""The pty emulator answers ROBOTIS' dynamixel_sdk: ping, read, write, sync read and write, CRC,
byte stuffing, the motor model; its CRC and stuffing are its own, checked against the SDK's."""

from __future__ import annotations

import random

import pytest
from arms_helpers import LATENCY_MS
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
)

from services.arms import table
from services.arms.bus import Port
from services.arms.emulator.bus import DynamixelEmulator, crc16, stuff, unstuff
from services.arms.emulator.motor import ERR_ACCESS, ERR_LIMIT, EmulatedMotor
from services.arms.units import XC330_T288


@pytest.fixture()
def bus():
    motors = [EmulatedMotor(11), EmulatedMotor(12), EmulatedMotor(15, XC330_T288)]
    with DynamixelEmulator(motors) as emulator:
        port = Port(emulator.path, latency_ms=LATENCY_MS)
        assert port.openPort() and port.setBaudRate(1_000_000)
        try:
            yield emulator, port, PacketHandler(2.0)
        finally:
            port.closePort()


def test_crc_matches_the_sdk_and_the_protocol_example() -> None:
    sdk = PacketHandler(2.0)
    rng = random.Random(1)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
        assert crc16(data) == sdk.updateCRC(0, list(data), len(data))
    # the e-manual's ping instruction to ID 1: FF FF FD 00 01 03 00 01, CRC 0x4E19
    assert crc16(bytes.fromhex("fffffd0001030001")) == 0x4E19


def test_stuffing_round_trips_and_guards_every_header() -> None:
    rng = random.Random(2)
    for _ in range(2000):
        body = bytes(rng.choice((0xFF, 0xFD, 0x00)) for _ in range(rng.randint(0, 12)))
        stuffed = stuff(body)
        assert unstuff(stuffed) == body
        headers = [i for i in range(len(stuffed) - 2) if stuffed[i : i + 3] == b"\xff\xff\xfd"]
        assert all(stuffed[i + 3 : i + 4] == b"\xfd" for i in headers), stuffed.hex()


def test_ping_and_read_give_models_and_registers(bus) -> None:
    _, port, ph = bus
    assert ph.ping(port, 11) == (1020, COMM_SUCCESS, 0)
    assert ph.ping(port, 15)[0] == 1220
    assert ph.ping(port, 13)[1] == COMM_RX_TIMEOUT  # no such motor
    assert ph.read2ByteTxRx(port, 12, table.CURRENT_LIMIT[0]) == (1193, COMM_SUCCESS, 0)
    found, result = ph.broadcastPing(port)
    assert result == COMM_SUCCESS and sorted(found) == [11, 12, 15]


def test_status_packets_are_stuffed_and_the_sdk_unstuffs_them(bus) -> None:
    emulator, port, ph = bus
    emulator.motor(12).place(-131073)  # Present Position bytes FF FF FD FF
    value, result, _ = ph.read4ByteTxRx(port, 12, table.PRESENT_POSITION[0])
    assert result == COMM_SUCCESS and value == 0xFFFDFFFF


def test_writes_obey_the_control_table(bus) -> None:
    emulator, port, ph = bus
    assert ph.write1ByteTxRx(port, 11, table.OPERATING_MODE[0], 0) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 11, table.TORQUE_ENABLE[0], 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 11, table.OPERATING_MODE[0], 3)[1] == ERR_ACCESS  # EEPROM
    assert ph.write2ByteTxRx(port, 11, table.GOAL_CURRENT[0], 2000)[1] == ERR_LIMIT
    assert ph.write1ByteTxRx(port, 11, table.MODEL_NUMBER[0], 1)[1] == ERR_ACCESS
    assert emulator.motor(11).get(table.OPERATING_MODE) == 0


def test_sync_write_steps_the_motor_model_and_sync_read_sees_it(bus) -> None:
    emulator, port, ph = bus
    for ident in (11, 12):
        ph.write1ByteTxRx(port, ident, table.OPERATING_MODE[0], 0)
        ph.write1ByteTxRx(port, ident, table.TORQUE_ENABLE[0], 1)
    write = GroupSyncWrite(port, ph, *table.GOAL_CURRENT)
    write.addParam(11, list((100).to_bytes(2, "little")))
    write.addParam(12, list((-100 % 65536).to_bytes(2, "little")))
    read = GroupSyncRead(port, ph, *table.PRESENT_BLOCK)
    read.addParam(11) and read.addParam(12)
    for _ in range(50):
        assert write.txPacket() == COMM_SUCCESS
    assert read.txRxPacket() == COMM_SUCCESS
    position = [read.getData(i, table.PRESENT_POSITION[0], 4) for i in (11, 12)]
    current = [read.getData(i, table.PRESENT_CURRENT[0], 2) for i in (11, 12)]
    assert emulator.ticks == 50
    assert position[0] > 2048 and 0 < position[1] < 2048  # + current speeds up, - slows down
    assert current == [100, 65536 - 100]


def test_a_corrupt_status_packet_fails_the_sdk_crc_check(bus) -> None:
    emulator, port, ph = bus
    emulator.corrupt_next()
    assert ph.read4ByteTxRx(port, 11, table.PRESENT_POSITION[0])[1] == COMM_RX_CORRUPT
    assert ph.read4ByteTxRx(port, 11, table.PRESENT_POSITION[0])[1] == COMM_SUCCESS


def test_another_baud_rate_gets_no_answer(bus) -> None:
    _, port, ph = bus
    port.setBaudRate(57_600)
    assert ph.ping(port, 11)[1] == COMM_RX_TIMEOUT
    port.setBaudRate(1_000_000)
    assert ph.ping(port, 11)[1] == COMM_SUCCESS


def test_a_hardware_error_sets_the_alert_bit_and_turns_torque_off(bus) -> None:
    emulator, port, ph = bus
    ph.write1ByteTxRx(port, 12, table.TORQUE_ENABLE[0], 1)
    emulator.motor(12).fail(1 << 5)
    value, result, error = ph.read1ByteTxRx(port, 12, table.TORQUE_ENABLE[0])
    assert (value, result, error & 0x80) == (0, COMM_SUCCESS, 0x80)
    assert ph.reboot(port, 12) == (COMM_SUCCESS, 0x80)
    assert ph.read1ByteTxRx(port, 12, table.HARDWARE_ERROR_STATUS[0]) == (0, COMM_SUCCESS, 0)
