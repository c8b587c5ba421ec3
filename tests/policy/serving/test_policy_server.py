"""The policy server over a real loopback Zenoh network, and checkpoint export."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from policy_helpers import TEXT_DIM, fake_embeddings, observation, trained_tiny_checkpoint

from bivla import keys
from bivla.bus import open_session, request
from bivla.errors import RemoteError
from bivla.messages import ActionChunk
from services.policy.checkpoint import export_checkpoint
from services.policy.inference import Policy

pytestmark = pytest.mark.network


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return trained_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny")


def _serve(checkpoint: Path, endpoint: str, instance: str) -> subprocess.Popen:
    env = {**os.environ, "BIVLA_ZENOH_CONNECT": endpoint, "BIVLA_ZENOH_MODE": "client"}
    return subprocess.Popen(
        [sys.executable, "-m", "services.policy", "--checkpoint", str(checkpoint),
         "--instance", instance], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True,
    )  # fmt: skip


def _tokens(session) -> set[str]:
    return {str(r.ok.key_expr) for r in session.liveliness().get(keys.alive_any("policy"))
            if r.ok is not None}  # fmt: skip


def _wait_tokens(session, count: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while len(_tokens(session)) < count:
        if time.monotonic() > deadline:
            raise TimeoutError(f"fewer than {count} policy tokens after {timeout} s")
        time.sleep(0.2)


@contextlib.contextmanager
def _because(case: str):
    """Name the case in the failure message."""
    try:
        yield
    except BaseException as exc:
        raise AssertionError(f"{case}: {exc}") from exc


def _embedding() -> np.ndarray:
    return fake_embeddings(["put ball upward"])["put ball upward"]


@pytest.mark.slow
def test_replicas_answer_refuse_bad_observations_and_survive_each_other(
    checkpoint: Path, bus, router_endpoint: str
) -> None:
    replicas = [_serve(checkpoint, router_endpoint, name) for name in ("a", "b")]
    try:
        with open_session(bus) as session:
            _wait_tokens(session, 2)
            good = observation(_embedding(), "fake")
            chunk = request(session, keys.POLICY_CHUNK, good, ActionChunk, timeout=10)
            assert chunk.actions.shape == (5, 15) and chunk.seq == good.seq
            assert chunk.encoder == "fake" and chunk.model_id.startswith("tiny-")
            bad = {
                "no embedding": observation(None, None),
                "wrong dimension": observation(np.ones(TEXT_DIM + 1, np.float32), "fake"),
                "wrong encoder": observation(_embedding(), "siglip"),
            }
            for name, obs in bad.items():
                with _because(name), pytest.raises(RemoteError, match="bad_request"):
                    request(session, keys.POLICY_CHUNK, obs, ActionChunk, timeout=10)
            replies = session.get(keys.POLICY_CHUNK, payload=b"\x01garbage", timeout=10)
            assert all(r.err is not None for r in replies), "garbage must get an error reply"
            replicas[0].send_signal(signal.SIGKILL)
            replicas[0].wait()
            # failover once the network has noticed: the dead replica's token is gone
            deadline = time.monotonic() + 30
            while "bivla/alive/policy/a" in _tokens(session) and time.monotonic() < deadline:
                time.sleep(0.1)
            for _ in range(3):  # the survivor answers
                again = request(session, keys.POLICY_CHUNK, good, ActionChunk, timeout=10)
                assert again.actions.shape == (5, 15)
    finally:
        for process in replicas:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                process.wait(10)
    assert replicas[1].returncode == 0, replicas[1].stdout.read()


def test_exported_half_precision_checkpoint_predicts_nearly_the_same(
    checkpoint: Path, tmp_path: Path
) -> None:
    weights = export_checkpoint(checkpoint, tmp_path / "shipped")
    assert weights.stat().st_size < (checkpoint / "model.safetensors").stat().st_size * 0.6
    assert not (tmp_path / "shipped" / "training_state.json").exists()
    obs = observation(_embedding(), "fake")
    full = Policy.load(checkpoint).predict(obs).actions
    half = Policy.load(tmp_path / "shipped").predict(obs).actions
    scale = np.abs(full).max()
    assert np.abs(full - half).max() <= 1e-2 * scale
