"""What the OS did to the loop: /proc parsing (pure), the counters of a real thread, and the
page faults the loop's own memory no longer takes inside ticks."""

from __future__ import annotations

import mmap
import sys
import threading
from multiprocessing import shared_memory

import numpy as np
import pytest

from services.controller.runtime.looptimer import LoopTimer
from services.controller.runtime.oscounters import (
    ThreadCounters,
    parse_cpu_times,
    parse_thread_counters,
    read_cpu_times,
    read_thread_counters,
    steal_shares,
)
from services.controller.streaming.shared_state import RECORD, Layout, SharedState

# A comm with spaces and a parenthesis: the fields are counted from the last ")".
STAT = "4242 (py (loop) x) R 1 2 3 4 5 6 17 8 3 10 11 12 13 14 15 16 17 18 19 20"
STATUS = "Name:\tpython\nvoluntary_ctxt_switches:\t96\nnonvoluntary_ctxt_switches:\t2185\n"
PROC_STAT = """cpu  10 0 5 100 0 0 0 4 0 0
cpu0 5 0 2 50 0 0 0 1 0 0
cpu1 5 0 3 50 0 0 0 3 0 0
intr 12345
"""

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def test_thread_counters_are_read_after_the_command_name() -> None:
    counters = parse_thread_counters(STAT, STATUS)
    assert counters == ThreadCounters(
        minor_faults=17, major_faults=3, voluntary_switches=96, involuntary_switches=2185
    )


def test_counters_since_an_earlier_reading_are_differences() -> None:
    early = ThreadCounters(1, 0, 10, 20)
    late = ThreadCounters(4, 0, 11, 95)
    assert late.since(early).as_dict() == {
        "minor_faults": 3,
        "major_faults": 0,
        "voluntary_switches": 1,
        "involuntary_switches": 75,
    }


def test_steal_share_per_cpu_between_two_readings() -> None:
    before = parse_cpu_times(PROC_STAT)
    assert before == {"cpu0": (1, 58), "cpu1": (3, 61)}  # the all-CPU line is left out
    after = {"cpu0": (1 + 5, 58 + 100), "cpu1": (3, 61 + 100), "cpu2": (0, 10)}
    assert steal_shares(before, after) == {"cpu0": 0.05, "cpu1": 0.0}


def test_without_proc_the_readers_say_nothing(tmp_path) -> None:
    assert read_thread_counters(123, proc=tmp_path) is None
    assert read_cpu_times(proc=tmp_path) is None
    (tmp_path / "self" / "task" / "7").mkdir(parents=True)
    (tmp_path / "self" / "task" / "7" / "stat").write_text("7 (x) R 1")  # truncated
    (tmp_path / "self" / "task" / "7" / "status").write_text(STATUS)
    assert read_thread_counters(7, proc=tmp_path) is None


@linux_only
def test_a_thread_that_touches_fresh_pages_shows_minor_faults() -> None:
    tid = threading.get_native_id()
    before = read_thread_counters(tid)
    with mmap.mmap(-1, 4096 * 512) as fresh:  # 2 MiB, mapped but not yet touched
        np.frombuffer(fresh, np.uint8)[::4096] = 1
        after = read_thread_counters(tid)
    assert before is not None and after is not None
    assert after.since(before).minor_faults >= 100
    assert read_cpu_times() and "cpu0" in read_cpu_times()


@linux_only
def test_recording_ticks_takes_no_page_fault() -> None:
    """The timer's history is written before the first tick: np.zeros would fault a page every
    512 ticks per array (measured on the VM: a 2 ms stall every 512 ms)."""
    timer = LoopTimer("lockstep", capacity=100_000)
    tid = threading.get_native_id()
    before = read_thread_counters(tid)
    timer.start()
    for _ in range(100_000):
        timer.wait()
        timer.done()
    faults = read_thread_counters(tid).since(before).minor_faults
    assert faults < 30, f"{faults} page faults in 100,000 ticks (a lazily mapped history: ~460)"


@linux_only
def test_a_new_shared_block_is_written_through_before_the_loop_uses_it() -> None:
    layout = Layout(16_384, 4096, 2)
    shm = shared_memory.SharedMemory(create=True, size=layout.size)
    try:
        state = SharedState(shm.buf, layout, create=True)
        tid = threading.get_native_id()
        before = read_thread_counters(tid)
        record = np.zeros(RECORD)
        for seq in range(layout.capacity):
            record[1] = seq
            state.push(record)
        faults = read_thread_counters(tid).since(before).minor_faults
        state.release()
    finally:
        shm.close()
        shm.unlink()
    assert faults < 30, f"{faults} page faults in one pass of the ring (an untouched block: ~1100)"
