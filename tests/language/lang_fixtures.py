"""Builders for the language tests: tiny random SigLIP and DistilBERT models saved the way the
Hugging Face hub cache and a plain folder hold them, and a fake counting encoder."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SENTENCES = (
    "put ball upward",
    "put ball downward",
    "put the red ball in the upper box",
    "put the blue ball in the lower box",
    "pick up the ball and place it on the left",
    "open the drawer",
    "close the drawer slowly",
    "move the arm to the right side",
    "grasp the green cube gently",
    "push the button twice",
)
PROBES = ("put ball upward", "open the drawer", "grasp the cube", "a text with unseen words zq")
REVISION = "0123456789abcdef0123456789abcdef01234567"


@dataclass(frozen=True)
class TinyModel:
    """A tiny random model saved twice.

    Attributes:
        hf_home: an ``HF_HOME`` whose ``hub/`` holds the model under ``repo_id``.
        folder: a plain folder with the same files.
        repo_id: the hub id it is cached under.
        expected: ``(len(PROBES), D)`` unit vectors of :data:`PROBES`, computed by calling the
            tiny model directly (not through the project's loader).
    """

    hf_home: Path
    folder: Path
    repo_id: str
    expected: np.ndarray


def _save_in_cache(hf_home: Path, repo_id: str, save: Callable[[Path], None]) -> None:
    repo = hf_home / "hub" / f"models--{repo_id.replace('/', '--')}"
    save(repo / "snapshots" / REVISION)
    (repo / "refs").mkdir(parents=True)
    (repo / "refs" / "main").write_text(REVISION)


def _unit(rows: np.ndarray) -> np.ndarray:
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


def build_tiny_siglip(root: Path) -> TinyModel:
    """A ``SiglipModel`` (text 2 layers x 32, vision 1 layer) with a sentencepiece vocabulary
    trained on :data:`SENTENCES`; expected vectors from ``get_text_features`` on
    ``padding="max_length"`` input ids."""
    import sentencepiece as spm
    import torch
    from transformers import SiglipConfig, SiglipModel, SiglipTokenizer

    root.mkdir(parents=True, exist_ok=True)
    spm.SentencePieceTrainer.train(
        sentence_iterator=iter(SENTENCES * 4), model_prefix=str(root / "spiece"),
        vocab_size=80, hard_vocab_limit=False, model_type="unigram", pad_id=0, eos_id=1,
        unk_id=2, bos_id=-1, pad_piece="<pad>", eos_piece="</s>", unk_piece="<unk>",
        minloglevel=2,
    )  # fmt: skip
    tokenizer = SiglipTokenizer(vocab_file=str(root / "spiece.model"), model_max_length=64)
    text = dict(vocab_size=tokenizer.vocab_size, hidden_size=32, intermediate_size=64,
                num_hidden_layers=2, num_attention_heads=2, max_position_embeddings=64,
                pad_token_id=1, bos_token_id=None, eos_token_id=1)  # fmt: skip
    vision = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=1,
                  num_attention_heads=2, image_size=32, patch_size=16)  # fmt: skip
    torch.manual_seed(0)
    model = SiglipModel(SiglipConfig(text_config=text, vision_config=vision)).eval()

    def save(folder: Path) -> None:
        model.save_pretrained(folder)
        tokenizer.save_pretrained(folder)

    ids = tokenizer(list(PROBES), padding="max_length", max_length=64, return_tensors="pt")
    with torch.inference_mode():
        features = model.get_text_features(input_ids=ids["input_ids"]).pooler_output
    repo_id = "google/siglip-base-patch16-224"
    save(root / "folder")
    _save_in_cache(root / "hf", repo_id, save)
    return TinyModel(root / "hf", root / "folder", repo_id, _unit(features.numpy()))


def build_tiny_distilbert(root: Path) -> TinyModel:
    """A 2-layer x 32 ``DistilBertModel`` with a word vocabulary of :data:`SENTENCES`;
    expected vectors: mean of the last hidden states over real tokens."""
    import torch
    from transformers import DistilBertConfig, DistilBertModel, DistilBertTokenizer

    words = sorted({w for s in SENTENCES for w in s.split()})
    specials = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"]
    vocab = {token: i for i, token in enumerate(specials + words)}
    tokenizer = DistilBertTokenizer(vocab=vocab)
    config = DistilBertConfig(vocab_size=len(vocab), dim=32, n_layers=2, n_heads=2,
                              hidden_dim=64, max_position_embeddings=128)  # fmt: skip
    torch.manual_seed(1)
    model = DistilBertModel(config).eval()

    def save(folder: Path) -> None:
        model.save_pretrained(folder)
        tokenizer.save_pretrained(folder)

    batch = tokenizer(list(PROBES), padding=True, return_tensors="pt")
    with torch.inference_mode():
        hidden = model(**batch).last_hidden_state.numpy()
    mask = batch["attention_mask"].numpy()[..., None]
    mean = (hidden * mask).sum(axis=1) / mask.sum(axis=1)
    repo_id = "distilbert-base-uncased"
    save(root / "folder")
    _save_in_cache(root / "hf", repo_id, save)
    return TinyModel(root / "hf", root / "folder", repo_id, _unit(mean))


class CountingEncoder:
    """A fake encoder: vector of text = one-hot-ish by length; counts the texts it encodes."""

    name = "counting"
    model = "fake"
    dim = 4

    def __init__(self) -> None:
        self.calls: list[list[str]] = []

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        self.calls.append(list(texts))
        rows = np.array([[len(t), 1.0, t.count(" "), 2.0] for t in texts], np.float32)
        return _unit(rows).astype(np.float32)
