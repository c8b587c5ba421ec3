"""A Dynamixel Protocol 2.0 bus on a pseudo-terminal: emulated X-series motors for tests and
for trying ``bivla arms check`` / ``bivla robot --arms dynamixel`` without hardware.

:class:`DynamixelEmulator` opens a pty pair and answers on the master side; give its
:attr:`~DynamixelEmulator.path` (the slave) to anything that opens a serial port. It handles
ping (also broadcast), read, write, reboot, sync read and sync write; status packets carry the
Protocol 2.0 CRC-16 and byte stuffing (both written here from the protocol's description, not
taken from the SDK, so a test against the SDK checks one against the other). Each
:class:`EmulatedMotor` has a control table and a simple motor model: current -> torque ->
acceleration -> velocity -> position. Emulated time advances one period (``dt``) per sync write
of Goal Current, so the same commands give the same positions whatever the wall time.

What is not emulated: the wire's timing (no baud-rate delays, no return delay), bulk and fast
sync instructions, indirect addresses, position/velocity control modes, and any physics beyond
a damped inertia (no gravity, friction or backlash).
"""

from __future__ import annotations

import contextlib
import os
import select
import sys
import termios
import threading
import time
import tty
from collections.abc import Iterator, Sequence
from pathlib import Path

from services.arms import table
from services.arms.calibration import ArmCalibration, Calibration, save
from services.arms.emulator.motor import ALERT, ERR_CRC, ERR_INSTRUCTION, ERR_LENGTH, EmulatedMotor
from services.arms.settings import ArmsSettings

HEADER = b"\xff\xff\xfd\x00"
BROADCAST = 0xFE
PING, READ, WRITE, REBOOT, STATUS = 0x01, 0x02, 0x03, 0x08, 0x55
SYNC_READ, SYNC_WRITE = 0x82, 0x83
MAX_PACKET = 1024
SWITCH_INTERVAL_S = 1e-4


def _crc_table() -> list[int]:
    """CRC-16 of Protocol 2.0: polynomial 0x8005, not reflected, initial value 0."""
    out = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        out.append(crc & 0xFFFF)
    return out


CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray) -> int:
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD in ``body`` (instruction/error and parameters) so no
    header appears inside a packet; the two bytes before ``body`` (the length) never are FF."""
    out = bytearray()
    for i, byte in enumerate(body):
        out.append(byte)
        if byte == 0xFD and i >= 2 and body[i - 1] == 0xFF and body[i - 2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Remove the 0xFD that :func:`stuff` put after each FF FF FD."""
    out, stuffed = bytearray(), False
    for byte in body:
        if stuffed and byte == 0xFD:
            stuffed = False
            continue
        out.append(byte)
        stuffed = out[-3:] == b"\xff\xff\xfd"
    return bytes(out)


def packet(ident: int, instruction: int, params: bytes) -> bytes:
    """A whole packet: header, ID, length, stuffed instruction + parameters, CRC."""
    body = stuff(bytes([instruction]) + params)
    head = HEADER + bytes([ident]) + (len(body) + 2).to_bytes(2, "little")
    crc = crc16(head + body)
    return head + body + crc.to_bytes(2, "little")


class DynamixelEmulator:
    """Emulated motors behind one pseudo-terminal: a U2D2 with one arm's chain on it.

    Args:
        motors: the motors on the bus (distinct IDs).
        baud: the bus's bit rate; a host whose port is set to another rate gets no answer
            (its bytes are noise to the motors), as on a real bus.
        dt: emulated time per sync write of Goal Current, s.

    Use as a context manager (or :meth:`start` / :meth:`close`). Faults to inject:
    :meth:`unplug`, :meth:`corrupt_next`, ``motor(id).silent = True`` (no status: power or ID),
    ``motor(id).fail(bits)`` (hardware error), ``motor(id).place(counts)``.
    """

    def __init__(self, motors: Sequence[EmulatedMotor], baud: int = 1_000_000, dt: float = 1e-3):
        self.motors = {m.ident: m for m in motors}
        if len(self.motors) != len(motors):
            raise ValueError("emulated motors need distinct IDs")
        self.dt, self.baud = dt, baud
        self.ticks = 0
        self.instructions = 0
        self._speed = getattr(termios, f"B{baud}")
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self._corrupt = 0
        self._buffer = bytearray()
        self._last_seen = time.monotonic()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="dxl-emulator", daemon=True)
        self._plugged = True

    def motor(self, ident: int) -> EmulatedMotor:
        return self.motors[ident]

    def __enter__(self) -> DynamixelEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> DynamixelEmulator:
        # The bus thread shares the GIL with the host's busy-polling SDK: at the default 5 ms
        # hand-over a reply can miss the SDK's 34 ms timeout. 0.1 ms, as the robot service uses.
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, SWITCH_INTERVAL_S))
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
            sys.setswitchinterval(self._switch)
        self.unplug()
        os.close(self._slave)

    def unplug(self) -> None:
        """Pull the adapter: the host's next read or write on the port fails."""
        with self._lock:
            if self._plugged:
                self._plugged = False
                os.close(self._master)

    def corrupt_next(self, packets: int = 1) -> None:
        """Send the next ``packets`` status packets with a wrong CRC."""
        with self._lock:
            self._corrupt += packets

    # -- the bus thread ------------------------------------------------------------------
    def drain(self, timeout: float = 2.0) -> None:
        """Wait until every byte the host sent has been handled (a write without a status
        packet, e.g. a broadcast, returns on the host before the motors act on it)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if not self._plugged or not select.select([self._master], [], [], 0)[0]:
                    return
            time.sleep(0.001)

    def _serve(self) -> None:
        """Answer packets; check the motors' watchdogs every 5 ms, plugged in or not."""
        while not self._stop.is_set():
            try:
                ready = self._plugged and select.select([self._master], [], [], 0.005)[0]
            except (OSError, ValueError):  # unplugged meanwhile
                ready = False
            if not self._plugged:
                self._stop.wait(0.005)
            with self._lock:
                if ready and self._plugged:
                    self._receive(os.read(self._master, 4096))
                idle = time.monotonic() - self._last_seen
                for motor in self.motors.values():
                    motor.check_watchdog(idle)

    def _receive(self, data: bytes) -> None:
        if termios.tcgetattr(self._slave)[4] != self._speed:
            return  # the host runs another baud rate: noise to the motors
        self._buffer += data
        while True:
            start = self._buffer.find(HEADER)
            if start < 0:
                del self._buffer[: max(0, len(self._buffer) - 3)]
                return
            del self._buffer[:start]
            if len(self._buffer) < 7:
                return
            length = int.from_bytes(self._buffer[5:7], "little")
            if length > MAX_PACKET:
                del self._buffer[:4]
                continue
            if len(self._buffer) < 7 + length:
                return
            raw = bytes(self._buffer[: 7 + length])
            del self._buffer[: 7 + length]
            self._packet(raw)

    def _packet(self, raw: bytes) -> None:
        ident, crc = raw[4], int.from_bytes(raw[-2:], "little")
        if crc16(raw[:-2]) != crc:
            if ident in self.motors:
                self._reply(self.motors[ident], ERR_CRC)
            return
        self._last_seen = time.monotonic()
        self.instructions += 1
        body = unstuff(raw[7:-2])
        instruction, params = body[0], body[1:]
        if instruction == SYNC_READ:
            self._sync_read(params)
        elif instruction == SYNC_WRITE:
            self._sync_write(params)
        elif ident == BROADCAST:
            self._broadcast(instruction, params)
        elif ident in self.motors:
            self._direct(self.motors[ident], instruction, params)

    def _direct(self, motor: EmulatedMotor, instruction: int, params: bytes) -> None:
        if instruction == PING:
            self._reply(motor, 0, self._ping_params(motor))
        elif instruction == READ and len(params) == 4:
            address, length = (int.from_bytes(params[i : i + 2], "little") for i in (0, 2))
            error, data = motor.read(address, length)
            self._reply(motor, error, data)
        elif instruction == WRITE and len(params) > 2:
            address = int.from_bytes(params[:2], "little")
            self._reply(motor, motor.write(address, bytes(params[2:])))
        elif instruction == REBOOT:
            self._reply(motor, 0)
            motor.reboot()
        elif instruction in (READ, WRITE):
            self._reply(motor, ERR_LENGTH)
        else:
            self._reply(motor, ERR_INSTRUCTION)

    def _broadcast(self, instruction: int, params: bytes) -> None:
        for motor in sorted(self.motors.values(), key=lambda m: m.ident):
            if instruction == PING:
                self._reply(motor, 0, self._ping_params(motor))
            elif instruction == WRITE and len(params) > 2:
                motor.write(int.from_bytes(params[:2], "little"), bytes(params[2:]))

    @staticmethod
    def _ping_params(motor: EmulatedMotor) -> bytes:
        model = motor.get(table.MODEL_NUMBER).to_bytes(2, "little")
        return model + bytes([motor.get(table.FIRMWARE_VERSION)])

    def _sync_read(self, params: bytes) -> None:
        address, length = (int.from_bytes(params[i : i + 2], "little") for i in (0, 2))
        for ident in params[4:]:
            if ident in self.motors:
                error, data = self.motors[ident].read(address, length)
                self._reply(self.motors[ident], error, data)

    def _sync_write(self, params: bytes) -> None:
        address, length = (int.from_bytes(params[i : i + 2], "little") for i in (0, 2))
        rows = params[4:]
        for i in range(0, len(rows) - length, length + 1):
            motor = self.motors.get(rows[i])
            if motor is not None:
                motor.write(address, bytes(rows[i + 1 : i + 1 + length]))
        if address == table.GOAL_CURRENT[0]:
            self.ticks += 1
            for motor in self.motors.values():
                motor.step(self.dt)

    def _reply(self, motor: EmulatedMotor, error: int, params: bytes = b"") -> None:
        if motor.silent:
            return
        alert = ALERT if motor.hardware_error else 0
        reply = bytearray(packet(motor.ident, STATUS, bytes([error | alert]) + params))
        if self._corrupt:
            self._corrupt -= 1
            reply[-1] ^= 0xFF
        os.write(self._master, reply)


def emulated_calibration() -> Calibration:
    """The calibration of :func:`emulated_pair`'s arms: every motor's 2048 counts is the
    simulator's zero, directions +1, gripper 0.015 m/rad."""
    arm = ArmCalibration(zero=(2048,) * 5)
    return Calibration(leader=arm, follower=arm)


@contextlib.contextmanager
def emulated_pair(
    settings: ArmsSettings, calibration_out: Path | None = None
) -> Iterator[tuple[DynamixelEmulator, DynamixelEmulator]]:
    """Leader and follower buses with ``settings``' IDs, models and baud, every motor at the
    zero pose; writes :func:`emulated_calibration` to ``calibration_out`` when given."""
    if calibration_out is not None:
        save(emulated_calibration(), calibration_out)
    baud_code = {v: k for k, v in table.BAUD_CODES.items()}[settings.baud]
    with contextlib.ExitStack() as stack:
        buses = []
        for ids in (settings.leader_ids, settings.follower_ids):
            motors = [EmulatedMotor(i, u, baud_code=baud_code)
                      for i, u in zip(ids, settings.motors(), strict=True)]  # fmt: skip
            buses.append(stack.enter_context(DynamixelEmulator(motors, settings.baud)))
        yield buses[0], buses[1]
