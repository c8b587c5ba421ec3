"""``python -m services.language`` as a real process: ready token, queries, clean signal exit."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import pytest

from bivla import keys
from bivla.bus import BusSettings, open_session, request
from bivla.messages import EmbedReply, EmbedRequest

pytestmark = pytest.mark.network


def start_service(env: dict[str, str], *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "services.language", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_the_service_serves_then_exits_within_2_s_of_a_signal(bus: BusSettings, bus_env, signum):
    with open_session(bus) as session:
        up = threading.Event()
        token = session.liveliness().declare_subscriber(
            keys.alive_any("language"), lambda sample: up.set()
        )
        process = start_service(bus_env)
        try:
            assert up.wait(60), process.stderr.read() if process.poll() is not None else ""
            reply = request(
                session, keys.LANGUAGE_EMBED, EmbedRequest(texts=["put ball up"]), EmbedReply, 5
            )
            assert reply.encoder == "minilm" and reply.vectors.shape == (1, 384)
            process.send_signal(signum)
            start = time.monotonic()
            _, err = process.communicate(timeout=10)
            elapsed = time.monotonic() - start
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
        token.undeclare()
    assert process.returncode == 0, err
    assert elapsed < 2.0, f"took {elapsed:.2f} s to exit"
    assert "serving encoder minilm" in err


def test_missing_weights_stop_start_up_with_the_reason(bus_env, tmp_path) -> None:
    env = {**bus_env, "HF_HOME": str(tmp_path), "BIVLA_LANGUAGE_ENCODER": "siglip"}
    process = start_service(env)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 2
    assert "weights of google/siglip-base-patch16-224 not found" in err
    assert "hf download google/siglip-base-patch16-224" in err
    assert "Traceback" not in err


def test_an_unknown_encoder_is_a_settings_error(bus_env) -> None:
    process = start_service({**bus_env, "BIVLA_LANGUAGE_ENCODER": "clip"})
    _, err = process.communicate(timeout=30)
    assert process.returncode == 2
    assert "BIVLA_LANGUAGE_ENCODER='clip'" in err and "known encoders: distilbert, minilm" in err
