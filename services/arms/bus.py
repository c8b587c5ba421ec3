"""One arm's Dynamixel bus through ROBOTIS' ``dynamixel_sdk``: its port, Protocol 2.0 packets,
a group sync read of the present state and a group sync write of goal currents.

Every failure becomes an exception whose message names the arm, the port, the motor and what
to check: :class:`~services.arms.errors.PortUnavailable` when the port cannot be opened,
:class:`~services.arms.errors.BusFault` for a lost port, a timeout or a corrupt packet,
:class:`~services.arms.errors.MotorFault` for a motor's hardware error.
"""

from __future__ import annotations

import termios
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import serial
from dynamixel_sdk import (
    COMM_RX_CORRUPT,
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PacketHandler,
    PortHandler,
)

from services.arms import table
from services.arms.errors import BusFault, MotorFault, PortUnavailable
from services.arms.settings import ARMS, ArmsSettings

BROADCAST_ID = 0xFE
PORT_ERRORS = (serial.SerialException, OSError, termios.error)
"""What pyserial raises when the adapter is gone (termios.error from a flush)."""
ALERT = 0x80
Entry = tuple[int, int]


class Port(PortHandler):
    """The SDK's port handler, waiting for a status packet ``2 x latency_ms + 2`` ms plus the
    bytes' time (the SDK's own: a module-wide 16 ms latency, an FTDI adapter's as shipped)."""

    def __init__(self, name: str, latency_ms: float = 16.0) -> None:
        super().__init__(name)
        self.latency_ms = latency_ms

    def setPacketTimeout(self, packet_length: int) -> None:  # the SDK's name
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0


class _StatusSyncRead(GroupSyncRead):
    """The SDK's sync read, keeping each status packet's error byte (its ``rxPacket`` drops
    it, and the alert bit there is how a motor says it has a hardware error)."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.errors: dict[int, int] = {}
        self.failed: int | None = None

    def rxPacket(self) -> int:  # the SDK's name
        self.last_result, self.errors, self.failed = False, {}, None
        result = COMM_SUCCESS
        for ident in self.data_dict:
            self.data_dict[ident], result, self.errors[ident] = self.ph.readRx(
                self.port, ident, self.data_length
            )
            if result != COMM_SUCCESS:
                self.failed = ident
                return result
        self.last_result = True
        return result


class ArmBus:
    """The five motors of one arm on one serial port.

    Args:
        arm: ``leader`` or ``follower`` (for messages). port: the serial device. baud: bit/s.
        ids: IDs of joint1..joint4 and the gripper. latency_ms: see :class:`Port`.
    """

    def __init__(
        self, arm: str, port: str, baud: int, ids: Sequence[int], latency_ms: float = 16.0
    ) -> None:
        self.arm, self.port_name, self.baud, self.ids = arm, port, baud, tuple(ids)
        self.port = Port(port, latency_ms)
        self.packets = PacketHandler(2.0)
        self._read = _StatusSyncRead(self.port, self.packets, *table.PRESENT_BLOCK)
        self._write = GroupSyncWrite(self.port, self.packets, *table.GOAL_CURRENT)
        for ident in self.ids:
            self._read.addParam(ident)
            self._write.addParam(ident, [0, 0])

    def open(self) -> ArmBus:
        try:
            self.port.openPort()
            if not self.port.setBaudRate(self.baud):
                raise PortUnavailable(f"{self._where()}: the port refused {self.baud} bit/s")
        except PORT_ERRORS as exc:
            raise PortUnavailable(
                f"{self._where()}: cannot open the port ({exc}); is the U2D2 plugged in, and "
                "may this user open it (the udev rule in docs/hardware.md)?"
            ) from None
        return self

    def close(self) -> None:
        if self.port.is_open:
            self.port.closePort()

    def _where(self, ident: int | None = None) -> str:
        motor = "" if ident is None else f" ID {ident} ({self.joint(ident)})"
        return f"{self.arm} arm on {self.port_name}{motor}"

    def joint(self, ident: int) -> str:
        names = ("joint1", "joint2", "joint3", "joint4", "gripper")
        return names[self.ids.index(ident)] if ident in self.ids else "not in this arm"

    # -- one motor ----------------------------------------------------------------------
    def ping(self, ident: int) -> tuple[int | None, str]:
        """(model number, "") or (None, why not)."""
        model, result, error = self._call(self.packets.ping, self.port, ident)
        if result != COMM_SUCCESS:
            return None, self.packets.getTxRxResult(result)
        return model, self.packets.getRxPacketError(error)

    def read(self, ident: int, entry: Entry, alert_ok: bool = False) -> int:
        """One register (unsigned); raises BusFault, or MotorFault on a hardware error's alert
        unless ``alert_ok``."""
        reader = {1: self.packets.read1ByteTxRx, 2: self.packets.read2ByteTxRx,
                  4: self.packets.read4ByteTxRx}[entry[1]]  # fmt: skip
        value, result, error = self._call(reader, self.port, ident, entry[0])
        self._check(ident, result, error & ~ALERT if alert_ok else error, f"reading {entry[0]}")
        return value

    def write(self, ident: int, entry: Entry, value: int) -> None:
        """One register; raises BusFault / MotorFault when it was not written."""
        writer = {1: self.packets.write1ByteTxRx, 2: self.packets.write2ByteTxRx,
                  4: self.packets.write4ByteTxRx}[entry[1]]  # fmt: skip
        result, error = self._call(writer, self.port, ident, entry[0], value % (1 << 8 * entry[1]))
        self._check(ident, result, error, f"writing {value} at address {entry[0]}")

    def write_all(self, entry: Entry, value: int) -> None:
        for ident in self.ids:
            self.write(ident, entry, value)

    def torque_off(self) -> bool:
        """Broadcast Torque Enable = 0 (reaches every motor that still listens, whatever its
        state); False when the port itself failed."""
        try:
            self.port.is_using = False  # a failed exchange may have left it set
            writer = self.packets.write1ByteTxOnly
            result = writer(self.port, BROADCAST_ID, table.TORQUE_ENABLE[0], 0)
        except (*PORT_ERRORS, AttributeError):
            return False
        return result == COMM_SUCCESS

    # -- every tick ---------------------------------------------------------------------
    def read_present(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sync read: (position counts, velocity units, current units), each (5,) int."""
        result = self._call(self._read.txRxPacket)
        self._check(self._read.failed, result, 0, "sync reading the present state")
        for ident, error in self._read.errors.items():
            self._check(ident, COMM_SUCCESS, error, "sync reading the present state")
        rows = [bytes(self._read.data_dict[i]) for i in self.ids]
        position = [int.from_bytes(r[6:10], "little", signed=True) for r in rows]
        velocity = [int.from_bytes(r[2:6], "little", signed=True) for r in rows]
        current = [int.from_bytes(r[0:2], "little", signed=True) for r in rows]
        return np.array(position), np.array(velocity), np.array(current)

    def write_currents(self, raw: Sequence[int]) -> None:
        """Sync write Goal Current (raw units, signed) to the five motors; no status comes
        back, so a motor that ignored it shows only in the next read."""
        for ident, value in zip(self.ids, raw, strict=True):
            self._write.changeParam(ident, list((int(value) % 65536).to_bytes(2, "little")))
        result = self._call(self._write.txPacket)
        self._check(None, result, 0, "sync writing goal currents")

    # -- errors -------------------------------------------------------------------------
    def _call(self, function: Callable[..., Any], *args: Any) -> Any:
        try:
            return function(*args)
        except PORT_ERRORS as exc:
            self.port.is_using = False
            raise BusFault(
                f"{self._where()}: the port failed ({exc}); unplugged, or the adapter lost power?"
            ) from None

    def _check(self, ident: int | None, result: int, error: int, doing: str) -> None:
        if result != COMM_SUCCESS:
            hint = ("no status packet in time: check the motor's power and cable, its ID and "
                    f"that it runs at {self.baud} bit/s (bivla arms check)")  # fmt: skip
            if result == COMM_RX_CORRUPT:  # a CRC or framing error
                hint = "a corrupt status packet (CRC): check the cable and connectors"
            raise BusFault(
                f"{self._where(ident)}: {doing} failed: {self.packets.getTxRxResult(result)} "
                f"-- {hint}"
            )
        if error & ALERT:
            raise MotorFault(f"{self._where(ident)}: {self._hardware_error(ident)}")
        if error:
            raise BusFault(
                f"{self._where(ident)}: {doing} refused: {self.packets.getRxPacketError(error)}"
            )

    def _hardware_error(self, ident: int | None) -> str:
        if ident is None:
            return "hardware error"
        value, result, _ = self._call(
            self.packets.read1ByteTxRx, self.port, ident, table.HARDWARE_ERROR_STATUS[0]
        )
        what = table.describe_hardware_error(value) if result == COMM_SUCCESS else "unread"
        return (
            f"hardware error: {what}; the motor turned its torque off -- remove the cause, "
            "then power-cycle the arm (or reboot the motor) and restart the robot"
        )


def arm_buses(settings: ArmsSettings) -> list[ArmBus]:
    """Unopened buses of the leader and the follower, in that order.

    Raises:
        ConfigError: a port is unset.
    """
    ports = settings.ports()
    ids = {"leader": settings.leader_ids, "follower": settings.follower_ids}
    return [ArmBus(a, ports[a], settings.baud, ids[a], settings.latency_ms) for a in ARMS]
