"""The language service over a real Zenoh network on loopback (embedded router, real MiniLM)."""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from collections.abc import Iterator

import msgpack
import numpy as np
import pytest

from bivla import keys
from bivla.bus import BusSettings, open_session, request
from bivla.codec import SCHEMA_VERSION, decode, encode
from bivla.errors import RemoteError
from bivla.messages import EmbedReply, EmbedRequest, ErrorReply, Instruction
from services.language.cache import EmbeddingCache
from services.language.main import serve
from services.language.service import LanguageService
from services.language.settings import LanguageSettings
from services.language.validation import TextLimits

pytestmark = pytest.mark.network


@pytest.fixture(scope="module")
def client_settings(router_endpoint: str) -> BusSettings:
    return BusSettings(mode="client", connect=[router_endpoint], connect_timeout_ms=3000)


@pytest.fixture(scope="module")
def running(client_settings: BusSettings, minilm) -> Iterator[LanguageService]:
    """The service (``serve``, as ``main`` runs it) on a thread, with the shared MiniLM."""
    service = LanguageService(minilm, EmbeddingCache(64), TextLimits(max_texts=8, max_chars=64))
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(
        target=serve,
        args=(LanguageSettings(), client_settings, stop),
        kwargs={"service": service, "ready": ready},
        daemon=True,
    )
    thread.start()
    if not ready.wait(30):
        raise RuntimeError("language service did not become ready")
    time.sleep(0.2)  # let the declarations reach the router
    yield service
    stop.set()
    thread.join(5)
    if thread.is_alive():
        raise RuntimeError("language service did not stop within 5 s")


@pytest.fixture()
def client(client_settings: BusSettings, running) -> Iterator:
    with open_session(client_settings) as session:
        yield session


def raw_query(session, payload: bytes) -> ErrorReply | EmbedReply:
    for reply in session.get(keys.LANGUAGE_EMBED, payload=payload, timeout=5.0):
        if reply.ok is not None:
            return decode(reply.ok.payload.to_bytes(), EmbedReply)
        return decode(reply.err.payload.to_bytes(), ErrorReply)
    raise AssertionError("no reply")


def envelope(data: dict, kind: str = "embed_request") -> bytes:
    return msgpack.packb({"v": SCHEMA_VERSION, "type": kind, "data": data}, use_bin_type=True)


def test_the_service_announces_itself(client) -> None:
    alive = [str(r.ok.key_expr) for r in client.liveliness().get(keys.ALIVE_ALL)]
    assert [keys.service_of_alive_key(key) for key in alive] == ["language"]


def test_a_query_returns_the_encoders_vectors(client, minilm) -> None:
    texts = ["put ball upward", "open the drawer"]
    reply = request(client, keys.LANGUAGE_EMBED, EmbedRequest(texts=texts), EmbedReply, 5.0)
    assert reply.encoder == "minilm" and reply.dim == 384 and reply.vectors.shape == (2, 384)
    np.testing.assert_allclose(reply.vectors, minilm.encode(texts), atol=1e-5)
    again = request(client, keys.LANGUAGE_EMBED, EmbedRequest(texts=texts), EmbedReply, 5.0)
    assert again.compute_ms == 0.0  # both cached
    np.testing.assert_array_equal(again.vectors, reply.vectors)


BAD_REQUESTS = [
    (encode(EmbedRequest(texts=["  "])), "text 0: empty text"),
    (envelope({"texts": []}), "at least one text is needed"),
    (encode(EmbedRequest(texts=["a"] * 9)), "9 texts in one request, the limit is 8"),
    (encode(EmbedRequest(texts=["ok", "x" * 65])), "text 1: 65 characters, the limit is 64"),
    (encode(EmbedRequest(texts=["tab\there"])), "control character U+0009"),
    (encode(EmbedRequest(texts=["abc"])).replace(b"abc", b"a\xffc"), "utf-8"),
    (b"\xc1 not msgpack", "not a msgpack message"),
    (encode(Instruction(id="1", text="t", robot="r", wall_time=0)), "expected a 'embed_request'"),
    (envelope({"texts": "put ball"}), "expected list[str]"),
]


def test_bad_queries_get_error_replies_and_the_service_keeps_serving(client, running) -> None:
    for payload, reason in BAD_REQUESTS:
        reply = raw_query(client, payload)
        assert isinstance(reply, ErrorReply), reason
        assert reply.code == "bad_request", reply.message
        assert reason.lower() in reply.message.lower(), reply.message
    with pytest.raises(RemoteError, match="bad_request: text 0: empty text"):
        request(client, keys.LANGUAGE_EMBED, EmbedRequest(texts=[""]), EmbedReply, 5.0)
    ok = request(client, keys.LANGUAGE_EMBED, EmbedRequest(texts=["still here"]), EmbedReply)
    assert ok.vectors.shape == (1, 384)


def test_a_published_instruction_is_not_embedded_again(client, running) -> None:
    """The language service embeds on request only: an instruction announced on
    ``bivla/operator/instruction`` (after the gateway had it embedded) costs nothing and publishes
    nothing under ``bivla/language/``."""
    heard: list[str] = []
    subscriber = client.declare_subscriber(
        f"{keys.ROOT}/language/**", lambda s: heard.append(str(s.key_expr))
    )
    before = dataclasses.replace(running.stats)
    time.sleep(0.2)
    message = Instruction(id="i0", text="put ball sideways", robot="omx0", wall_time=time.time())
    client.put(keys.INSTRUCTION, encode(message))
    time.sleep(0.5)
    subscriber.undeclare()
    assert heard == [] and running.stats == before
    assert "put ball sideways" not in running.cache


def test_bivla_embed_via_service(client, router_endpoint, capsys) -> None:
    from bivla.cli.main import main

    argv = ["embed", "--via-service", "--connect", router_endpoint, "--json", "--similarity"]
    assert main([*argv, "put ball upward", "open the drawer"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["via"] == "service" and result["encoder"] == "minilm"
    assert result["cosine"] == pytest.approx(0.16, abs=0.05)
