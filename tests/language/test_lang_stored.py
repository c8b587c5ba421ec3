"""Embeddings stored on disk: the encoder loaded only for new texts, the rows bit for bit."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pytest
from lang_fixtures import CountingEncoder

from services.language import stored
from services.language.stored import StoredEmbeddings, embed_stored, identity

TEXTS = ["pick up the ball and place it up", "pick up the ball and place it down"]


def _loader(encoder: CountingEncoder) -> tuple[list[int], object]:
    loads: list[int] = []

    def load() -> CountingEncoder:
        loads.append(1)
        return encoder

    return loads, load


def test_a_second_process_reads_the_rows_without_loading_the_encoder(tmp_path: Path) -> None:
    encoder = CountingEncoder()
    loads, load = _loader(encoder)
    first = embed_stored("minilm", TEXTS + TEXTS[:1], load, tmp_path)
    assert loads == [1] and encoder.calls == [TEXTS]  # duplicates encoded once
    again = embed_stored("minilm", TEXTS[::-1], load, tmp_path)  # a new store: read from disk
    assert loads == [1]
    assert again.dtype == np.float32 and np.array_equal(again, first[1::-1])
    embed_stored("minilm", ["a new instruction", TEXTS[0]], load, tmp_path)
    assert encoder.calls[-1] == ["a new instruction"]  # only the new one


def test_other_weights_or_libraries_get_a_file_of_their_own(tmp_path: Path, monkeypatch) -> None:
    before = identity("minilm")
    monkeypatch.setattr(stored, "_version", lambda library: "0.0-other")
    assert identity("minilm") != before
    assert (
        StoredEmbeddings("minilm", before, tmp_path).path
        != StoredEmbeddings("minilm", identity("minilm"), tmp_path).path
    )


@pytest.mark.parametrize(
    "content",
    [
        "{not json",
        json.dumps({"encoder": "minilm", "identity": "x", "dim": 4, "vectors": {}}),
        "[1, 2]",
    ],
)
def test_a_corrupt_or_foreign_file_is_ignored_and_rewritten(
    tmp_path: Path, caplog, content: str
) -> None:
    path = StoredEmbeddings("minilm", identity("minilm"), tmp_path).path
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(content)
    encoder = CountingEncoder()
    with caplog.at_level(logging.WARNING):
        rows = embed_stored("minilm", TEXTS, _loader(encoder)[1], tmp_path)
    assert "ignoring the stored embeddings" in caplog.text and encoder.calls == [TEXTS]
    vectors = StoredEmbeddings("minilm", identity("minilm"), tmp_path).vectors
    assert np.array_equal(vectors[TEXTS[1]], rows[1])


def test_a_vector_of_the_wrong_size_refuses_the_file(tmp_path: Path, caplog) -> None:
    ident = identity("minilm")
    store = StoredEmbeddings("minilm", ident, tmp_path)
    store.add(TEXTS, np.ones((2, 4), np.float32))
    data = json.loads(store.path.read_text())
    data["vectors"][TEXTS[0]] = [1.0, 2.0]
    store.path.write_text(json.dumps(data))
    with caplog.at_level(logging.WARNING):
        assert StoredEmbeddings("minilm", ident, tmp_path).vectors == {}
    assert "not 4-d" in caplog.text


def test_long_texts_are_encoded_every_time_never_stored(tmp_path: Path) -> None:
    encoder = CountingEncoder()
    long = "x" * (stored.MAX_TEXT_CHARS + 1)
    embed_stored("minilm", [long], _loader(encoder)[1], tmp_path)
    embed_stored("minilm", [long], _loader(encoder)[1], tmp_path)
    assert encoder.calls == [[long], [long]]


def test_an_unwritable_cache_only_warns(tmp_path: Path, caplog) -> None:
    blocked = tmp_path / "a-file"
    blocked.write_text("where the cache folder would go")
    with caplog.at_level(logging.WARNING):
        rows = embed_stored("minilm", TEXTS, _loader(CountingEncoder())[1], blocked)
    assert rows.shape == (2, 4) and "cannot store embeddings" in caplog.text


def test_stored_minilm_rows_are_the_encoders_bit_for_bit(tmp_path: Path, minilm) -> None:
    embed_stored("minilm", TEXTS, lambda: minilm, tmp_path)
    read = embed_stored("minilm", TEXTS, lambda: pytest.fail("loaded again"), tmp_path)
    assert np.array_equal(read, minilm.encode(TEXTS))
