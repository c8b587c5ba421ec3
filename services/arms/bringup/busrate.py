"""The loop rate a Dynamixel bus allows: computed from packet sizes at a baud rate, and
measured (``bivla arms bench``) as sync read + sync write ticks on real ports or the emulator.

One tick per arm (Protocol 2.0, ``n`` motors, ``d`` bytes read per motor):

* Sync Read instruction: 14 + n bytes (header 4, ID 1, length 2, instruction 1, address 2,
  data length 2, n IDs, CRC 2);
* n status packets: 11 + d bytes each (header 4, ID 1, length 2, instruction 1, error 1, d, CRC 2);
* Sync Write of Goal Current: 14 + 3 n bytes (n x (ID + 2 data bytes)).

Each byte is 10 bits on the wire (8N1). Not counted: the motors' Return Delay Time (set it to 0;
250 x 2 us as shipped), the USB adapter's latency (the FTDI latency timer: 16 ms as shipped, set
1 ms), the host's scheduling, and byte stuffing (rare).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from services.arms import table
from services.arms.bus import arm_buses
from services.arms.settings import ArmsSettings

BITS_PER_BYTE = 10


def tick_bytes(motors: int = 5, read_bytes: int = table.PRESENT_BLOCK[1]) -> int:
    """Bytes on one arm's wire per tick (sync read + status packets + sync write)."""
    return (14 + motors) + motors * (11 + read_bytes) + (14 + 3 * motors)


def wire_limited_rate(
    baud: int, motors: int = 5, read_bytes: int = table.PRESENT_BLOCK[1]
) -> float:
    """Ticks/s the wire allows at ``baud`` bit/s when each arm has its own bus (the arms'
    exchanges can overlap; one thread doing them in turn halves the rate)."""
    return baud / (BITS_PER_BYTE * tick_bytes(motors, read_bytes))


def bench(settings: ArmsSettings, ticks: int) -> dict[str, Any]:
    """Run ``ticks`` ticks of sync read + sync write of zero goal current on both arms, one
    after the other, with torque off (nothing moves); the figures, wall time."""
    buses = [bus.open() for bus in arm_buses(settings)]
    try:
        for bus in buses:
            bus.torque_off()
        durations = np.empty(ticks)
        for k in range(ticks):
            start = time.perf_counter()
            for bus in buses:
                bus.read_present()
                bus.write_currents([0] * 5)
            durations[k] = time.perf_counter() - start
    finally:
        for bus in buses:
            bus.close()
    return {
        "ticks": ticks,
        "rate_hz": ticks / float(durations.sum()),
        "tick_median_ms": float(np.median(durations) * 1e3),
        "tick_p99_ms": float(np.percentile(durations, 99) * 1e3),
        "wire_limited_rate_hz": wire_limited_rate(settings.baud),
        "bytes_per_arm_tick": tick_bytes(),
        "baud": settings.baud,
    }
