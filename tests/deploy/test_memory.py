"""``bivla bench memory``'s sampling (the end-to-end run is `bivla bench memory` itself)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from bivla.deploy.memory import Sampler, tree_rss_mb


def test_tree_rss_counts_children_and_is_zero_for_a_gone_process() -> None:
    alone = tree_rss_mb(os.getpid())
    child = subprocess.Popen(
        [sys.executable, "-c", "import time; x = bytearray(60 << 20); time.sleep(30)"]
    )
    try:
        time.sleep(1.0)
        assert tree_rss_mb(os.getpid()) > alone + 50
    finally:
        child.kill()
        child.wait()
    assert tree_rss_mb(child.pid) == 0.0


def test_sampler_splits_samples_by_phase() -> None:
    with Sampler({"me": os.getpid()}, interval=0.05) as sampler:
        time.sleep(0.3)
        sampler.phase = "episode"
        time.sleep(0.3)
    summary = sampler.summary()["me"]
    assert set(summary) == {"idle", "episode"}
    assert 0 < summary["idle"]["median_mb"] <= summary["idle"]["max_mb"]
