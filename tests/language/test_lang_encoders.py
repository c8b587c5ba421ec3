"""The encoders' real loading paths, offline: tiny SigLIP / DistilBERT in a temporary Hugging
Face cache and in a folder, the missing-weights error, and real MiniLM embeddings."""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from lang_fixtures import PROBES, TinyModel

from services.language.encoders import EncoderOptions, create_encoder
from services.language.errors import EncoderLoadError, MissingWeightsError, UnknownEncoderError

ENCODER_MODELS = ("siglip", "distilbert")


@pytest.fixture()
def tiny(request: pytest.FixtureRequest) -> TinyModel:
    return request.getfixturevalue(f"tiny_{request.param}")


@pytest.mark.parametrize("tiny", ENCODER_MODELS, indirect=True)
def test_loads_from_the_hf_cache_offline_like_the_model_itself(tiny, monkeypatch) -> None:
    monkeypatch.setenv("HF_HOME", str(tiny.hf_home))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    name = "siglip" if "siglip" in tiny.repo_id else "distilbert"
    encoder = create_encoder(name)
    vectors = encoder.encode(list(PROBES))
    assert encoder.name == name and encoder.model == tiny.repo_id and encoder.dim == 32
    assert vectors.dtype == np.float32 and vectors.shape == (len(PROBES), 32)
    np.testing.assert_allclose(vectors, tiny.expected, atol=1e-5)


@pytest.mark.parametrize("tiny", ENCODER_MODELS, indirect=True)
def test_loads_from_a_plain_folder(tiny, monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("HF_HOME", str(tmp_path / "empty"))  # the cache must not be used
    name = "siglip" if "siglip" in tiny.repo_id else "distilbert"
    encoder = create_encoder(name, EncoderOptions(model=str(tiny.folder)))
    assert encoder.model == str(tiny.folder)
    np.testing.assert_allclose(encoder.encode(list(PROBES)), tiny.expected, atol=1e-5)


def test_siglip_pads_to_64_tokens_so_batching_does_not_change_a_vector(tiny_siglip) -> None:
    encoder = create_encoder("siglip", EncoderOptions(model=str(tiny_siglip.folder)))
    alone = encoder.encode(["put ball upward"])[0]
    batched = encoder.encode(["put ball upward", "put the red ball in the upper box " * 3])[0]
    np.testing.assert_allclose(alone, batched, atol=1e-6)
    batch = encoder.tokenizer(["a"], return_tensors="pt", **encoder.tokenize)
    assert tuple(batch["input_ids"].shape) == (1, 64)


def test_missing_siglip_weights_name_every_place_looked_and_how_to_get_them(
    monkeypatch, tmp_path
) -> None:
    monkeypatch.setenv("HF_HOME", str(tmp_path / "home"))
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hubcache"))
    with pytest.raises(MissingWeightsError) as caught:
        create_encoder("siglip")
    message = str(caught.value)
    repo = "models--google--siglip-base-patch16-224"
    assert f"{tmp_path / 'hubcache' / repo}: not in the Hugging Face cache" in message
    assert f"{tmp_path / 'home' / 'hub' / repo}: not in the Hugging Face cache" in message
    assert "`hf download google/siglip-base-patch16-224`" in message
    assert "`huggingface-cli download google/siglip-base-patch16-224`" in message
    assert "BIVLA_LANGUAGE_MODEL" in message and "BIVLA_LANGUAGE_ALLOW_DOWNLOAD=1" in message
    assert "downloading is off" in message and "minilm" in message


def test_missing_distilbert_weights_also_look_under_the_canonical_id(monkeypatch, tmp_path):
    monkeypatch.setenv("HF_HOME", str(tmp_path))
    with pytest.raises(MissingWeightsError, match="models--distilbert--distilbert-base-uncased"):
        create_encoder("distilbert")


def test_a_missing_or_incomplete_folder_is_named(tiny_siglip, tmp_path) -> None:
    with pytest.raises(
        MissingWeightsError, match=re.escape(f"{tmp_path / 'nope'}: no such folder")
    ):
        create_encoder("siglip", EncoderOptions(model=str(tmp_path / "nope")))
    partial = tmp_path / "partial"
    partial.mkdir()
    shutil.copy(tiny_siglip.folder / "config.json", partial)
    with pytest.raises(
        MissingWeightsError, match=re.escape("incomplete, lacks model.safetensors or")
    ):
        create_encoder("siglip", EncoderOptions(model=str(partial)))


def test_a_snapshot_without_weights_is_reported(tiny_siglip, monkeypatch, tmp_path) -> None:
    hub = tmp_path / "hf"
    shutil.copytree(tiny_siglip.hf_home, hub)
    snapshot = next((hub / "hub").glob("models--*/snapshots/*"))
    (snapshot / "model.safetensors").unlink()
    monkeypatch.setenv("HF_HOME", str(hub))
    with pytest.raises(MissingWeightsError, match=re.escape(f"{snapshot}: incomplete")):
        create_encoder("siglip")


def test_allowing_downloads_still_respects_hf_hub_offline(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("HF_HOME", str(tmp_path))
    with pytest.raises(MissingWeightsError, match="skipped, HF_HUB_OFFLINE is set"):
        create_encoder("siglip", EncoderOptions(allow_download=True))


def test_weights_of_another_architecture_are_an_error_not_random_vectors(
    tiny_siglip, tiny_distilbert, tmp_path
) -> None:
    mixed = tmp_path / "mixed"
    shutil.copytree(tiny_distilbert.folder, mixed)
    shutil.copy(tiny_siglip.folder / "spiece.model", mixed)
    with pytest.raises(EncoderLoadError, match="encoder 'siglip'"):
        create_encoder("siglip", EncoderOptions(model=str(mixed)))


def test_an_unknown_encoder_names_the_known_ones() -> None:
    with pytest.raises(UnknownEncoderError, match="known encoders: distilbert, minilm, siglip"):
        create_encoder("clip")


def test_minilm_gives_real_sentence_embeddings(minilm) -> None:
    vectors = minilm.encode(["put ball upward", "put ball downward", "open the drawer"])
    assert minilm.name == "minilm" and minilm.dim == 384 and vectors.shape == (3, 384)
    np.testing.assert_allclose(np.linalg.norm(vectors, axis=1), 1.0, atol=1e-5)
    up_down, up_drawer = float(vectors[0] @ vectors[1]), float(vectors[0] @ vectors[2])
    assert up_down > up_drawer + 0.3
    assert up_down == pytest.approx(0.94, abs=0.02)  # the figure in DESIGN section 5


def test_minilm_vectors_do_not_depend_on_the_batch(minilm) -> None:
    alone = minilm.encode(["put ball upward"])[0]
    batched = minilm.encode(["a much longer sentence about a drawer", "put ball upward"])[1]
    np.testing.assert_allclose(alone, batched, atol=1e-5)
