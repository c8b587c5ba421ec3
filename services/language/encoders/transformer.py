"""One text encoder for every Hugging Face model here: tokenize -> forward -> pool -> normalise.

The encoder modules (:mod:`.siglip`, :mod:`.minilm`, :mod:`.distilbert`) only say which
classes, tokenizer arguments and pooling to use.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from services.language.encoders.base import EncoderOptions, l2_normalise
from services.language.errors import EncoderLoadError

Pooling = Callable[[Any, dict[str, torch.Tensor]], torch.Tensor]
"""``pool(model_output, batch) -> (N, D)`` tensor."""


def mean_pool(output: Any, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """Mean of ``last_hidden_state`` ``(N, T, D)`` over real tokens (attention mask 1)."""
    mask = batch["attention_mask"].unsqueeze(-1).to(output.last_hidden_state.dtype)
    summed = (output.last_hidden_state * mask).sum(dim=1)
    return summed / mask.sum(dim=1).clamp(min=1e-9)


def pooler_output(output: Any, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """The model's own pooled output ``(N, D)`` (SigLIP: head of the last token)."""
    return output.pooler_output


@dataclass
class TransformerEncoder:
    """A loaded tokenizer + model pair behind the :class:`~.base.Encoder` interface.

    Attributes:
        name: registry name. model: hub id or folder the weights came from. dim: D.
        tokenizer, network: the Hugging Face objects (``network`` in eval mode on ``device``).
        tokenize: keyword arguments of the tokenizer call (padding, max_length, ...).
        inputs: batch entries passed to the network (SigLIP gets ``input_ids`` only).
        pool: how to reduce the network output to ``(N, D)``.
        device: torch device.
    """

    name: str
    model: str
    dim: int
    tokenizer: Any
    network: torch.nn.Module
    tokenize: dict[str, Any]
    inputs: tuple[str, ...]
    pool: Pooling
    device: torch.device
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        """``(N, D)`` float32 unit rows for ``texts`` (thread-safe; one forward pass at a time)."""
        batch = self.tokenizer(list(texts), return_tensors="pt", **self.tokenize)
        batch = {k: v.to(self.device) for k, v in batch.items()}
        with self._lock, torch.inference_mode():
            output = self.network(**{k: batch[k] for k in self.inputs if k in batch})
            pooled = self.pool(output, batch)
        return l2_normalise(pooled.float().cpu().numpy())


def prepare_torch(options: EncoderOptions) -> torch.device:
    """Apply ``options.torch_threads`` and return the torch device (quiet transformers logs)."""
    import transformers

    transformers.utils.logging.set_verbosity_error()
    transformers.utils.logging.disable_progress_bar()
    if torch.get_num_threads() != options.torch_threads:
        torch.set_num_threads(options.torch_threads)
    return torch.device(options.device)


def load_network(model_class: Any, folder: Path, encoder: str, device: torch.device) -> Any:
    """``model_class.from_pretrained(folder)`` offline, in eval mode on ``device``.

    Raises:
        EncoderLoadError: loading failed, or some of the model's weights were missing from the
            checkpoint (they would be random: never acceptable silently).
    """
    try:
        network, info = model_class.from_pretrained(
            str(folder), local_files_only=True, output_loading_info=True
        )
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        raise EncoderLoadError(f"encoder {encoder!r}: cannot load {folder}: {exc}") from None
    missing = sorted(info.get("missing_keys") or ())
    if missing:
        shown = ", ".join(missing[:5]) + (" ..." if len(missing) > 5 else "")
        raise EncoderLoadError(
            f"encoder {encoder!r}: {folder} lacks {len(missing)} weights of "
            f"{model_class.__name__} ({shown}); is it the right model?"
        )
    return network.eval().to(device)


def load_tokenizer(tokenizer_class: Any, folder: Path, encoder: str) -> Any:
    """``tokenizer_class.from_pretrained(folder)`` offline.

    Raises:
        EncoderLoadError: the tokenizer files are missing or unreadable.
    """
    try:
        return tokenizer_class.from_pretrained(str(folder), local_files_only=True)
    except (OSError, ValueError, KeyError, RuntimeError, ImportError) as exc:
        raise EncoderLoadError(
            f"encoder {encoder!r}: cannot load the tokenizer from {folder}: {exc}"
        ) from None
