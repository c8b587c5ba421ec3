"""Fixtures of the evaluation tests: one torch thread, a tiny checkpoint trained in seconds."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from eval_helpers import tiny_checkpoint


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def tiny_bi_act(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny Bi-ACT checkpoint trained 3 steps on synthetic samples (its trials end at once,
    in a fault: that is all the machinery tests need)."""
    return tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny-bi-act")
