"""Embeddings kept on disk between processes, so that a process that only needs a few known
instructions (an evaluation worker) does not load the encoder (~5 s of CPU for MiniLM:
transformers' import and the weights).

One JSON file per encoder and weights, under :func:`default_root`: ``{"encoder", "identity",
"dim", "vectors": {text: [D floats]}}``. The identity is a digest of the encoder's name, its
weight files (name, size, mtime) and the versions of torch, transformers and tokenizers, so
other weights or libraries start a file of their own. A stored vector is the float32 row the
encoder gave, bit for bit (float32 -> JSON double -> float32 is exact). An unreadable or foreign
file is ignored with a warning and rewritten; a file is written beside and renamed, so a crash
leaves the old one.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import tempfile
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Final

import numpy as np

from services.language.encoders.base import Encoder, EncoderOptions, find_weights

log = logging.getLogger(__name__)

MAX_TEXTS: Final = 4096
"""Most texts one file keeps (an evaluation has a handful); past it, new ones are not stored."""
MAX_TEXT_CHARS: Final = 2000
"""Longer texts are encoded every time, never stored."""
LIBRARIES: Final = ("torch", "transformers", "tokenizers")


def default_root() -> Path:
    """``$BIVLA_EMBEDDING_CACHE``, ``$XDG_CACHE_HOME/bivla/embeddings`` or
    ``~/.cache/bivla/embeddings``."""
    explicit = os.environ.get("BIVLA_EMBEDDING_CACHE")
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "bivla" / "embeddings"


def identity(name: str, options: EncoderOptions | None = None) -> str:
    """Digest (hex) of encoder ``name``, its weight files and the libraries that run it.

    Raises:
        UnknownEncoderError, MissingWeightsError: as :func:`find_weights`.
    """
    folder = find_weights(name, options)
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    parts: list[object] = [name]
    parts += [(str(p.relative_to(folder)), p.stat().st_size, p.stat().st_mtime_ns) for p in files]
    parts += [(lib, _version(lib)) for lib in LIBRARIES]
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


def _version(library: str) -> str:
    try:
        return metadata.version(library)
    except metadata.PackageNotFoundError:
        return "absent"


class StoredEmbeddings:
    """The stored vectors of one encoder identity in ``root``.

    Args:
        name: encoder name. ident: its :func:`identity`. root: the cache folder.
    """

    def __init__(self, name: str, ident: str, root: Path) -> None:
        self.name, self.ident = name, ident
        self.path = root / f"{name}-{ident[:16]}.json"
        self.vectors: dict[str, np.ndarray] = {}
        self.dim = 0
        self._read()

    def _read(self) -> None:
        if not self.path.exists():
            return
        try:
            data = json.loads(self.path.read_text())
            if data.get("encoder") != self.name or data.get("identity") != self.ident:
                raise ValueError("another encoder's or weights' file")
            dim = int(data["dim"])
            vectors = {str(t): np.asarray(v, dtype=np.float32) for t, v in data["vectors"].items()}
            if any(v.shape != (dim,) for v in vectors.values()):
                raise ValueError(f"a vector is not {dim}-d")
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            log.warning("ignoring the stored embeddings %s (%s); they will be rewritten",
                        self.path, exc)  # fmt: skip
            return
        self.dim, self.vectors = dim, vectors

    def add(self, texts: Sequence[str], rows: np.ndarray) -> None:
        """Store ``rows`` (N, D) float32 for ``texts`` and write the file (a failure to write
        is a warning: the cache only saves time)."""
        for text, row in zip(texts, rows, strict=True):
            if len(text) <= MAX_TEXT_CHARS and len(self.vectors) < MAX_TEXTS:
                self.vectors[text] = np.asarray(row, dtype=np.float32)
        self.dim = int(rows.shape[1])
        data = {"encoder": self.name, "identity": self.ident, "dim": self.dim,
                "vectors": {t: [float(x) for x in v] for t, v in self.vectors.items()}}  # fmt: skip
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd, staging = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=self.path.parent)
            with os.fdopen(fd, "w") as out:
                json.dump(data, out)
            os.replace(staging, self.path)
        except OSError as exc:
            log.warning("cannot store embeddings in %s: %s", self.path, exc)


def embed_stored(
    name: str,
    texts: Sequence[str],
    load: Callable[[], Encoder],
    root: Path | None = None,
    options: EncoderOptions | None = None,
) -> np.ndarray:
    """``(N, D)`` float32 embeddings of ``texts`` by encoder ``name``: the stored ones as they
    are, the others encoded by ``load()`` (called only when one is missing) and stored.

    Raises:
        UnknownEncoderError, MissingWeightsError: no such encoder or no weights here; and what
            ``load`` raises.
    """
    store = StoredEmbeddings(name, identity(name, options), root or default_root())
    missing = list(dict.fromkeys(t for t in texts if t not in store.vectors))
    fresh: dict[str, np.ndarray] = {}
    if missing:
        rows = np.asarray(load().encode(missing), dtype=np.float32)
        fresh = dict(zip(missing, rows, strict=True))
        store.add(missing, rows)
    return np.stack([store.vectors.get(t, fresh.get(t)) for t in texts])
