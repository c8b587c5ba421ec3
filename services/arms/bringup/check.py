"""``bivla arms check``: ping every ID of both arms, read each motor's model, firmware, limits and
state, and say what is wrong (wrong ID, wrong baud, no power, a hardware error)."""

from __future__ import annotations

from dataclasses import dataclass, field

from bivla.errors import PlantFault
from services.arms import table
from services.arms.bus import ArmBus, arm_buses
from services.arms.errors import PortUnavailable
from services.arms.settings import ARMS, BAUD_RATES, ArmsSettings
from services.arms.units import MODELS, MotorUnits


@dataclass
class MotorReport:
    """What one motor said (``model`` None: it did not answer)."""

    arm: str
    joint: str
    ident: int
    model: str | None = None
    firmware: int | None = None
    operating_mode: int | None = None
    current_limit_a: float | None = None
    voltage_v: float | None = None
    temperature_c: int | None = None
    hardware_error: str | None = None
    problems: list[str] = field(default_factory=list)


def check_motor(bus: ArmBus, ident: int, expected: MotorUnits) -> MotorReport:
    report = MotorReport(bus.arm, bus.joint(ident), ident)
    model, why = bus.ping(ident)
    if model is None:
        report.problems.append(f"no reply ({why.strip()})")
        return report
    units = MODELS.get(model)
    report.model = units.name if units else f"model {model}"
    if units is not expected:
        report.problems.append(f"is {report.model}, expected {expected.name}")
    try:
        _read_state(bus, ident, report, units or expected)
    except PlantFault as exc:
        report.problems.append(str(exc))
    return report


def _read_state(bus: ArmBus, ident: int, report: MotorReport, units: MotorUnits) -> None:
    def read(entry: tuple[int, int]) -> int:
        return bus.read(ident, entry, alert_ok=True)

    report.firmware = read(table.FIRMWARE_VERSION)
    report.operating_mode = read(table.OPERATING_MODE)
    report.current_limit_a = units.to_amps(read(table.CURRENT_LIMIT))
    report.voltage_v = read(table.PRESENT_INPUT_VOLTAGE) * 0.1
    report.temperature_c = read(table.PRESENT_TEMPERATURE)
    minimum = read(table.MIN_VOLTAGE_LIMIT) * 0.1
    if report.voltage_v < minimum:
        report.problems.append(f"input {report.voltage_v:.1f} V is below {minimum:.1f} V: power?")
    errors = read(table.HARDWARE_ERROR_STATUS)
    report.hardware_error = table.describe_hardware_error(errors)
    if errors:
        report.problems.append(f"hardware error: {report.hardware_error} (power-cycle it)")


def diagnose_silence(bus: ArmBus) -> str:
    """Why no motor of an arm answers: other IDs, another baud rate, or no power."""
    found = bus.packets.broadcastPing(bus.port)[0]
    if found:
        return (
            f"motors answer with IDs {sorted(found)}, not {list(bus.ids)}: set "
            f"BIVLA_ARMS_{bus.arm.upper()}_IDS or change their IDs (Dynamixel Wizard)"
        )
    try:
        for baud in (b for b in BAUD_RATES if b != bus.baud):
            bus.port.setBaudRate(baud)
            if any(bus.ping(i)[0] is not None for i in bus.ids[:1]):
                return f"the motors answer at {baud} bit/s: pass --baud {baud} (or set theirs)"
    finally:
        bus.port.setBaudRate(bus.baud)
    return "nothing answers at any baud rate: is the arm powered (12 V) and the cable in?"


def check_arm(settings: ArmsSettings, arm: str) -> tuple[list[MotorReport], list[str]]:
    """Reports of one arm's five motors and the arm's problems (empty: all well)."""
    bus = arm_buses(settings)[ARMS.index(arm)]
    port, ids = bus.port_name, bus.ids
    try:
        bus.open()
    except PortUnavailable as exc:
        return [], [str(exc)]
    try:
        reports = [check_motor(bus, i, m) for i, m in zip(ids, settings.motors(), strict=True)]
        problems = [f"{arm} {r.joint} ID {r.ident}: {p}" for r in reports for p in r.problems]
        if all(r.model is None for r in reports):
            problems.append(f"{arm} arm on {port}: {diagnose_silence(bus)}")
        return reports, problems
    finally:
        bus.close()


def format_report(reports: list[MotorReport]) -> str:
    """One line a motor ("?" for what could not be read)."""

    def shown(value: object, spec: str = "") -> str:
        return "?" if value is None else format(value, spec)

    lines = []
    for r in reports:
        head = f"{r.arm:8} {r.joint:7} ID {r.ident:3}  "
        if r.model is None:
            lines.append(head + "no reply")
            continue
        lines.append(
            head + f"{r.model} fw {shown(r.firmware)} mode {shown(r.operating_mode)} "
            f"limit {shown(r.current_limit_a, '.2f')} A {shown(r.voltage_v, '.1f')} V "
            f"{shown(r.temperature_c)} C error {shown(r.hardware_error)}"
        )
    return "\n".join(lines)
