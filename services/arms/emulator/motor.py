"""One emulated X-series motor: its control table and a simple motor model (see
:mod:`services.arms.emulator.bus`, which puts motors on a pseudo-terminal bus)."""

from __future__ import annotations

from dataclasses import dataclass

from services.arms import table
from services.arms.units import (
    RAD_PER_COUNT,
    RAD_S_PER_VELOCITY_UNIT,
    XM430_W350,
    MotorUnits,
    signed,
)

ERR_RESULT, ERR_INSTRUCTION, ERR_CRC, ERR_RANGE, ERR_LENGTH, ERR_LIMIT, ERR_ACCESS = range(1, 8)
"""Protocol 2.0 error numbers of a status packet."""
READ_ONLY = {*range(0, 7), 70, *range(120, 148)}
ALERT = 0x80
"""The error byte's alert bit: the motor has a hardware error (read Hardware Error Status)."""


@dataclass
class MotorModel:
    """A damped inertia at the motor shaft: ``J * dw/dt = kt * i - b * w + external``, no
    gravity (the controller's disturbance observer takes its compensation as a disturbance).

    Attributes: inertia kg*m^2 (0.1: about the controller's nominal joint inertia, which its
    gains suit); damping N*m*s/rad.
    """

    inertia: float = 0.1
    damping: float = 0.05


class EmulatedMotor:
    """One X-series motor: a 256-byte control table and a :class:`MotorModel`.

    Args:
        ident: its ID (1..252). units: its model's figures. position: shaft angle, counts.
        baud_code: the Baud Rate (8) value it is set to (3: 1 Mbps).
    """

    def __init__(
        self,
        ident: int,
        units: MotorUnits = XM430_W350,
        position: int = 2048,
        model: MotorModel | None = None,
        baud_code: int = 3,
    ) -> None:
        self.units, self.model = units, model or MotorModel()
        self.table = bytearray(256)
        self.theta, self.omega = position * RAD_PER_COUNT, 0.0
        self.external_torque = 0.0
        self.silent = False
        self.watchdog_tripped = False
        self.rejected: list[tuple[int, int]] = []
        """(address, error) of every write the motor refused."""
        for entry, value in (
            (table.MODEL_NUMBER, units.model_number), (table.FIRMWARE_VERSION, 52),
            (table.ID, ident), (table.BAUD_RATE, baud_code),
            (table.OPERATING_MODE, 3), (table.TEMPERATURE_LIMIT, 80),
            (table.MAX_VOLTAGE_LIMIT, 160), (table.MIN_VOLTAGE_LIMIT, 95),
            (table.CURRENT_LIMIT, units.default_current_limit), (table.STATUS_RETURN_LEVEL, 2),
            (table.PRESENT_INPUT_VOLTAGE, 120), (table.PRESENT_TEMPERATURE, 31),
        ):  # fmt: skip
            self.set(entry, value)
        self._refresh()

    @property
    def ident(self) -> int:
        return self.table[table.ID[0]]

    def get(self, entry: tuple[int, int]) -> int:
        address, size = entry
        return int.from_bytes(self.table[address : address + size], "little")

    def set(self, entry: tuple[int, int], value: int) -> None:
        address, size = entry
        self.table[address : address + size] = (value % (1 << (8 * size))).to_bytes(size, "little")

    @property
    def torque_on(self) -> bool:
        return bool(self.table[table.TORQUE_ENABLE[0]])

    def driving_current(self) -> int:
        """The raw current the motor drives now (0 with torque off, an error, a tripped
        watchdog, or outside current control)."""
        if not self.torque_on or self.watchdog_tripped or self.hardware_error:
            return 0
        if self.table[table.OPERATING_MODE[0]] != table.CURRENT_CONTROL_MODE:
            return 0
        return signed(self.get(table.GOAL_CURRENT), 2)

    @property
    def hardware_error(self) -> int:
        return self.table[table.HARDWARE_ERROR_STATUS[0]]

    def fail(self, bits: int) -> None:
        """Raise Hardware Error Status ``bits``: torque goes off, as the Shutdown setting does."""
        self.table[table.HARDWARE_ERROR_STATUS[0]] |= bits
        self.table[table.TORQUE_ENABLE[0]] = 0

    def step(self, dt: float) -> None:
        """Advance the motor model ``dt`` s (semi-implicit Euler)."""
        amps = self.units.to_amps(self.driving_current())
        torque = self.units.torque_constant * amps - self.model.damping * self.omega
        self.omega += (torque + self.external_torque) / self.model.inertia * dt
        self.theta += self.omega * dt
        self._refresh()

    def place(self, counts: int) -> None:
        """Put the shaft at ``counts``, at rest (a hand moving the arm, torque off)."""
        self.theta, self.omega = counts * RAD_PER_COUNT, 0.0
        self._refresh()

    def _refresh(self) -> None:
        self.set(table.PRESENT_POSITION, round(self.theta / RAD_PER_COUNT))
        self.set(table.PRESENT_VELOCITY, round(self.omega / RAD_S_PER_VELOCITY_UNIT))
        self.set(table.PRESENT_CURRENT, self.driving_current())

    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if address + length > len(self.table) or length == 0:
            return ERR_ACCESS, b""
        return 0, bytes(self.table[address : address + length])

    def write(self, address: int, data: bytes) -> int:
        """Apply a write; returns the error number (0: done). Refusals change nothing."""
        error = self._refusal(address, data)
        if error:
            self.rejected.append((address, error))
            return error
        if address == table.BUS_WATCHDOG[0] and data[0] == 0:
            self.watchdog_tripped = False
        self.table[address : address + len(data)] = data
        self._refresh()
        return 0

    def _refusal(self, address: int, data: bytes) -> int:
        end = address + len(data)
        if not data or end > len(self.table) or READ_ONLY.intersection(range(address, end)):
            return ERR_ACCESS
        if address < table.EEPROM_END and self.torque_on:
            return ERR_ACCESS  # EEPROM is writable with torque off only
        if address == table.TORQUE_ENABLE[0] and data[0] and self.hardware_error:
            return ERR_RESULT
        goal = table.GOAL_CURRENT[0]
        if address <= goal < end and end >= goal + 2:
            if self.watchdog_tripped:
                return ERR_RANGE
            raw = signed(int.from_bytes(data[goal - address : goal - address + 2], "little"), 2)
            if abs(raw) > self.get(table.CURRENT_LIMIT):
                return ERR_LIMIT
        return 0

    def reboot(self) -> None:
        """Clear hardware errors and start again with torque off."""
        self.table[table.HARDWARE_ERROR_STATUS[0]] = 0
        self.table[table.TORQUE_ENABLE[0]] = 0
        self.set(table.GOAL_CURRENT, 0)
        self.watchdog_tripped = False
        self._refresh()

    def check_watchdog(self, idle_s: float) -> None:
        """Trip the Bus Watchdog after ``idle_s`` s without an instruction: the motor stops
        driving and the register reads 255 until 0 is written."""
        period = self.table[table.BUS_WATCHDOG[0]]
        if 0 < period < 255 and idle_s > period * table.BUS_WATCHDOG_UNIT_S:
            self.watchdog_tripped = True
            self.table[table.BUS_WATCHDOG[0]] = 255
            self._refresh()
