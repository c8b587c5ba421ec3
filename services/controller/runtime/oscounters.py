"""What the OS did to the 1 kHz loop while it ran: page faults and context switches of its
thread, and the time the hypervisor took the CPUs away (steal).

A late tick has one of a few causes, and these counters tell them apart: an *involuntary*
switch means another thread was run on the loop's CPU; a *voluntary* one that the loop waited
(for the GIL, say); a *minor fault* that a tick touched a page for the first time; *steal* that
the host ran something else on the virtual CPU. Read from ``/proc`` (Linux); elsewhere the
readers return ``None``. The parsers are pure functions of the file text.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

PROC = Path("/proc")


@dataclass(frozen=True)
class ThreadCounters:
    """Cumulative counters of one thread."""

    minor_faults: int
    major_faults: int
    voluntary_switches: int
    involuntary_switches: int

    def since(self, earlier: ThreadCounters) -> ThreadCounters:
        """The counts between ``earlier`` and this reading."""
        return ThreadCounters(
            *(getattr(self, f.name) - getattr(earlier, f.name) for f in dataclasses.fields(self))
        )

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


def parse_thread_counters(stat: str, status: str) -> ThreadCounters:
    """Counters from a thread's ``/proc/.../stat`` and ``status`` texts.

    ``stat`` fields after the ``(comm)`` (which may hold spaces and parentheses): state is the
    first, minflt the 8th, majflt the 10th (``man 5 proc``).
    """
    fields = stat[stat.rindex(")") + 2 :].split()
    switches = {}
    for line in status.splitlines():
        name, _, value = line.partition(":")
        if name in ("voluntary_ctxt_switches", "nonvoluntary_ctxt_switches"):
            switches[name] = int(value)
    return ThreadCounters(
        minor_faults=int(fields[7]),
        major_faults=int(fields[9]),
        voluntary_switches=switches["voluntary_ctxt_switches"],
        involuntary_switches=switches["nonvoluntary_ctxt_switches"],
    )


def read_thread_counters(tid: int, proc: Path = PROC) -> ThreadCounters | None:
    """Counters of thread ``tid`` of this process, or ``None`` where ``/proc`` cannot say."""
    task = proc / "self" / "task" / str(tid)
    try:
        return parse_thread_counters((task / "stat").read_text(), (task / "status").read_text())
    except (OSError, ValueError, IndexError, KeyError):
        return None


def parse_cpu_times(stat: str) -> dict[str, tuple[int, int]]:
    """``cpuN`` -> (steal, total) clock ticks from the text of ``/proc/stat``."""
    times = {}
    for line in stat.splitlines():
        name, *values = line.split()
        if name.startswith("cpu") and name != "cpu" and len(values) >= 8:
            ticks = [int(v) for v in values[:8]]  # user .. steal; guest time is inside user
            times[name] = (ticks[7], sum(ticks))
    return times


def read_cpu_times(proc: Path = PROC) -> dict[str, tuple[int, int]] | None:
    """Per-CPU (steal, total) clock ticks now, or ``None`` where ``/proc/stat`` is missing."""
    try:
        return parse_cpu_times((proc / "stat").read_text())
    except (OSError, ValueError):
        return None


def steal_shares(
    before: dict[str, tuple[int, int]], after: dict[str, tuple[int, int]]
) -> dict[str, float]:
    """Share of each CPU's time the hypervisor stole between two readings (0..1)."""
    shares = {}
    for cpu, (steal, total) in after.items():
        if cpu in before and total > before[cpu][1]:
            shares[cpu] = (steal - before[cpu][0]) / (total - before[cpu][1])
    return shares
