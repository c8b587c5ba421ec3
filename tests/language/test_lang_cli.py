"""``bivla embed`` and ``bivla language serve --help`` (in-process, MiniLM shared)."""

from __future__ import annotations

import json

import pytest

from bivla.cli.main import main
from services.language import main as language_main
from services.language.cache import EmbeddingCache
from services.language.service import LanguageService
from services.language.validation import TextLimits


@pytest.fixture()
def local_minilm(monkeypatch, minilm) -> None:
    """``bivla embed`` loads the encoder through ``build_service``: reuse the session's."""

    def build(settings) -> LanguageService:
        assert settings.encoder == "minilm"
        return LanguageService(minilm, EmbeddingCache(8), TextLimits())

    monkeypatch.setattr(language_main, "build_service", build)


def test_embed_similarity_prints_the_cosine_and_the_encoder(local_minilm, capsys) -> None:
    assert main(["embed", "--similarity", "put ball upward", "put ball downward", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["encoder"] == "minilm" and result["dim"] == 384 and result["via"] == "local"
    assert result["cosine"] == pytest.approx(0.94, abs=0.02)


def test_embed_prints_vectors(local_minilm, capsys) -> None:
    assert main(["embed", "put ball upward", "open the drawer", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["texts"] == ["put ball upward", "open the drawer"]
    assert [len(v) for v in result["vectors"]] == [384, 384]
    assert main(["embed", "put ball upward"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("encoder minilm, all-MiniLM-L6-v2, 384-d, via local")
    assert "'put ball upward': [" in text and "norm 1.000" in text


@pytest.mark.parametrize(
    ("argv", "reason"),
    [
        (["embed", "--similarity", "only one"], "--similarity needs exactly 2 texts, got 1"),
        (["embed", "ring\x07bell"], "control character U+0007"),
        (["embed", "  "], "empty text"),
    ],
)
def test_embed_refuses_bad_input_in_one_line(argv, reason, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert reason in err and err.startswith("bivla embed: error:")


def test_serve_help_documents_both_entry_points_and_the_settings(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["language", "serve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "python -m services.language" in text and "BIVLA_LANGUAGE_*" in text
    assert "bivla/language/embed" in text and "--encoder" in text


def test_the_bench_target_is_registered(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["bench", "language", "--help"])
    text = capsys.readouterr().out
    assert "skipped: weights not found" in text and "--model ENCODER=ID_OR_FOLDER" in text
    with pytest.raises(SystemExit):
        main(["bench", "language", "--model", "clip=/x"])
    assert "expected ENCODER=ID_OR_FOLDER" in capsys.readouterr().err
