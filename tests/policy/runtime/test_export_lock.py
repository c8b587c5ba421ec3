"""The export lock: one process at a time builds an export or compiles into its cache."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from policy_helpers import tiny_config

from services.policy.checkpoint import save_checkpoint
from services.policy.modeling.act import BiVLAModel
from services.policy.processing import NormStats
from services.policy.runtime.export_lock import export_lock, lock_path

ROOT = Path(__file__).resolve().parents[3]
HOLD_S = 1.5
STATS = NormStats(np.zeros(15), np.ones(15), np.zeros(15), np.ones(15))

_WAITER = """
import sys, time
from pathlib import Path
from services.policy.runtime.export_lock import export_lock
print("started", time.time(), flush=True)
with export_lock(Path(sys.argv[1])):
    print("acquired", time.time(), flush=True)
"""


def test_another_process_waits_until_the_lock_is_released(tmp_path: Path) -> None:
    folder = tmp_path / "cache" / "export"
    with export_lock(folder):
        waiter = subprocess.Popen([sys.executable, "-c", _WAITER, str(folder)], cwd=ROOT,
                                  stdout=subprocess.PIPE, text=True)  # fmt: skip
        assert waiter.stdout is not None
        assert waiter.stdout.readline().startswith("started")  # it is trying now
        time.sleep(HOLD_S)
        released = time.time()
    out, _ = waiter.communicate(timeout=60)
    acquired = float(out.split()[1])
    assert acquired >= released
    assert lock_path(folder).is_file() and not folder.exists()  # beside it, not inside


def test_a_nested_lock_in_one_process_does_not_wait_for_itself(tmp_path: Path) -> None:
    folder = tmp_path / "export"
    done = threading.Event()

    def nested() -> None:
        with export_lock(folder), export_lock(folder):
            done.set()

    thread = threading.Thread(target=nested, daemon=True)
    thread.start()
    assert done.wait(timeout=10)  # a deadlock would leave it unset
    thread.join(timeout=10)
    with export_lock(folder):  # and released after the outer one
        pass


def test_a_cache_that_cannot_be_written_is_used_without_a_lock(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    folder = blocker / "export"  # its parent is a file: no lock file can be made there
    with export_lock(folder):
        assert not lock_path(folder).exists()


_OPENER = """
import logging, sys
from pathlib import Path
logging.basicConfig(level=logging.INFO)
from services.policy.inference import Policy
policy = Policy.load(sys.argv[1], runtime="openvino", cache_root=Path(sys.argv[2]))
print(policy.runtime.name)
"""


@pytest.mark.slow  # two OpenVINO conversions' worth of processes
def test_two_processes_opening_a_new_checkpoint_together_build_one_export(
    tmp_path: Path,
) -> None:
    config = tiny_config()
    save_checkpoint(tmp_path / "ckpt", BiVLAModel(config), config, STATS, step=0)
    cache = tmp_path / "cache"
    args = [sys.executable, "-c", _OPENER, str(tmp_path / "ckpt"), str(cache)]
    workers = [subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True) for _ in range(2)]  # fmt: skip
    results = [w.communicate(timeout=240) for w in workers]
    logs = "\n".join(err for _, err in results)
    assert [out.split()[-1] for out, _ in results] == ["openvino"] * 2, logs
    assert logs.count("exporting the policy for OpenVINO") == 1, logs  # the other one waited
    assert "rebuilding" not in logs and "WARNING" not in logs, logs
    assert len([p for p in cache.iterdir() if not p.name.startswith(".")]) == 1


@pytest.mark.slow  # an OpenVINO conversion
def test_a_compile_beside_an_export_being_built_does_not_deadlock(tmp_path: Path) -> None:
    """One thread builds a new export (holding its lock, then compiling under it) while
    another compiles a new batch size of a runtime already open: the two take the locks in
    one order."""
    from services.policy.inference import Policy

    cache, config = tmp_path / "cache", tiny_config()
    for seed, name in enumerate(("ready", "new")):
        torch.manual_seed(seed)  # other weights: another export
        save_checkpoint(tmp_path / name, BiVLAModel(config), config, STATS, step=0)
    ready = Policy.load(tmp_path / "ready", runtime="openvino", cache_root=cache)
    width, height = config.image_size
    inputs = (np.zeros((4, config.state_dim), np.float32),
              np.zeros((4, len(config.cameras), 3, height, width), np.float32),
              np.zeros((4, config.text_dim), np.float32))  # fmt: skip
    done: list[str] = []

    def load_new() -> None:
        policy = Policy.load(tmp_path / "new", runtime="openvino", cache_root=cache)
        done.append(policy.runtime.name)

    def run_batch_4() -> None:  # a batch size not compiled yet: a compile of its own
        done.append(str(ready.runtime.run(*inputs).shape))

    loader = threading.Thread(target=load_new, daemon=True)
    loader.start()
    time.sleep(0.3)  # converting now, under the new export's lock
    runner = threading.Thread(target=run_batch_4, daemon=True)
    runner.start()
    loader.join(timeout=60)  # a deadlock leaves both waiting: ~13 s otherwise
    runner.join(timeout=10)
    assert sorted(done) == sorted(["openvino", str((4, config.chunk_size, 15))])
