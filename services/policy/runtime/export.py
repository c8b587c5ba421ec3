"""The CPU inference export of a checkpoint: an OpenVINO model (``model.xml`` + ``model.bin``).

A checkpoint's weights are converted once (``bivla policy compile`` or the first load) into a
folder of the cache, keyed by the sha256 of ``model.safetensors`` and the model config, next to
a ``manifest.json`` that records both. A folder whose manifest names other weights is never
used. The graph is the model's own forward pass at inference (z = 0):
``(state (B, 15), images (B, N_cam, 3, H, W) in [0, 1], text (B, D)) -> chunk (B, k, 15)``,
all normalised; Bi-ACT graphs have no ``text`` input.

Processes share the cache: one at a time builds an export or compiles into it
(:mod:`services.policy.runtime.export_lock`), the others wait and use what it built.

Where the cache lies: ``$BIVLA_POLICY_CACHE``, else ``$XDG_CACHE_HOME/bivla/policy``, else
``~/.cache/bivla/policy`` (never inside the checkout).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import torch
from torch import nn

from services.policy.configuration import PolicyConfig
from services.policy.errors import PolicyError
from services.policy.modeling.act import BiVLAModel, PolicyBatch

EXPORT_FORMAT: Final = "bivla-openvino/1"
MANIFEST, GRAPH = "manifest.json", "model.xml"


class ExportError(PolicyError):
    """An export cannot be built or read: OpenVINO missing, conversion failed, files corrupt."""


class ExportMismatch(ExportError):
    """An export exists but belongs to other weights or another config, or computes other
    chunks than the torch model it claims to be."""


def default_cache_root() -> Path:
    """``$BIVLA_POLICY_CACHE``, ``$XDG_CACHE_HOME/bivla/policy`` or ``~/.cache/bivla/policy``."""
    explicit = os.environ.get("BIVLA_POLICY_CACHE")
    if explicit:
        return Path(explicit).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "bivla" / "policy"


def config_digest(config: PolicyConfig) -> str:
    """sha256 of the model config as JSON (sorted keys): what the graph's shapes depend on."""
    text = json.dumps(config.to_dict(), sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class ExportKey:
    """What an export was made from: the weights file's sha256 and the config's digest."""

    weights_sha256: str
    config_sha256: str

    def folder(self, root: Path) -> Path:
        return root / f"{self.weights_sha256[:16]}-{self.config_sha256[:8]}"

    def to_json(self) -> dict[str, str]:
        return {"weights_sha256": self.weights_sha256, "config_sha256": self.config_sha256}


class InferenceGraph(nn.Module):
    """The model's inference forward over plain tensors (what the export traces)."""

    def __init__(self, model: BiVLAModel) -> None:
        super().__init__()
        self.model = model.eval()

    def forward(
        self, state: torch.Tensor, images: torch.Tensor, text: torch.Tensor | None = None
    ) -> torch.Tensor:
        return self.model(PolicyBatch(state, images, text))[0]


def example_inputs(config: PolicyConfig, batch: int = 1, seed: int = 0) -> list[torch.Tensor]:
    """Deterministic random inputs of the graph's shapes (tracing, equivalence checks)."""
    gen = torch.Generator().manual_seed(seed)
    width, height = config.image_size
    inputs = [
        torch.randn(batch, config.state_dim, generator=gen),
        torch.rand(batch, len(config.cameras), 3, height, width, generator=gen),
    ]
    if config.use_language:
        text = torch.randn(batch, config.text_dim, generator=gen)
        inputs.append(text / text.norm(dim=-1, keepdim=True))
    return inputs


TELEMETRY_OPTOUT: Final = "OPENVINO_TELEMETRY_OPTOUT"
"""Set to ``1`` (unless the user set it) before ``import openvino``: that import sends a usage
event to Google Analytics from a thread of its own, and nothing here may use the network."""


def import_openvino() -> Any:
    """The ``openvino`` module (its telemetry off: :data:`TELEMETRY_OPTOUT`), or an
    ExportError that says how to get it."""
    os.environ.setdefault(TELEMETRY_OPTOUT, "1")
    try:
        import openvino
    except ImportError as exc:
        raise ExportError(
            "the openvino runtime needs the 'openvino' package (pip install openvino); "
            "or use --runtime torch"
        ) from exc
    return openvino


def input_shapes(config: PolicyConfig) -> list[tuple[int, ...]]:
    """Shapes of the graph's inputs, batch dimension -1 (dynamic)."""
    width, height = config.image_size
    shapes = [(-1, config.state_dim), (-1, len(config.cameras), 3, height, width)]
    if config.use_language:
        shapes.append((-1, config.text_dim))
    return shapes


def build_export(model: BiVLAModel, key: ExportKey, root: Path, replace: bool = False) -> Path:
    """Convert ``model`` to OpenVINO under ``key.folder(root)``; returns that folder.

    Written into a temporary folder beside it and renamed, so a crash leaves no half export.
    ``replace``: the export there was refused, so it is replaced; otherwise one that another
    process installed meanwhile for the same key is kept (deleting it would pull it from
    under that process, which may be loading it: two evaluation workers starting together).

    Raises:
        ExportError: OpenVINO is missing, the conversion failed, or the cache is not writable.
    """
    ov = import_openvino()
    target = key.folder(root)
    try:
        root.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=root))
    except OSError as exc:
        raise ExportError(f"cannot write the export cache {root}: {exc}") from exc
    try:
        _convert(ov, model, staging)
        manifest = {"format": EXPORT_FORMAT, **key.to_json(), "openvino": ov.get_version()}
        (staging / MANIFEST).write_text(json.dumps(manifest, indent=1))
        if replace or not _installed(target, key):
            _install(staging, target, replace)
    except OSError as exc:
        raise ExportError(f"cannot write the export {target}: {exc}") from exc
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


def _convert(ov: Any, model: BiVLAModel, folder: Path) -> None:
    graph = InferenceGraph(model)
    try:
        with torch.no_grad(), warnings.catch_warnings():
            # the backbone's "same" padding is traced as constants: right, the image size is
            # part of the config the export is keyed by
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.filterwarnings("ignore", "`torch.jit.trace", DeprecationWarning)
            converted = ov.convert_model(
                graph, example_input=tuple(example_inputs(model.config)),
                input=input_shapes(model.config),
            )  # fmt: skip
        ov.save_model(converted, str(folder / GRAPH), compress_to_fp16=False)
    except Exception as exc:  # tracing and OpenVINO raise many types; all mean no export
        raise ExportError(f"OpenVINO conversion failed: {type(exc).__name__}: {exc}") from exc


def _installed(target: Path, key: ExportKey) -> bool:
    try:
        check_manifest(target, key)
    except ExportError:
        return False
    return True


def _install(staging: Path, target: Path, replace: bool) -> None:
    """Rename ``staging`` to ``target``, replacing the export there only if ``replace`` (it
    was refused); if another process installed one meanwhile, keep it (the load checks it like
    any other)."""
    if replace and target.exists():
        shutil.rmtree(target, ignore_errors=True)
    try:
        os.replace(staging, target)
    except OSError:
        if not (target / MANIFEST).is_file():
            raise


def check_manifest(folder: Path, key: ExportKey) -> None:
    """Refuse an export folder that is not for ``key``.

    Raises:
        ExportError: no readable manifest or graph. ExportMismatch: other weights or config.
    """
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ExportError(f"export {folder}: no readable {MANIFEST}: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != EXPORT_FORMAT:
        raise ExportError(f"export {path}: format is not {EXPORT_FORMAT!r}")
    for name, expected in key.to_json().items():
        if manifest.get(name) != expected:
            raise ExportMismatch(
                f"export {path} was made from {name} {str(manifest.get(name))[:16]}..., "
                f"these weights have {expected[:16]}...: refused"
            )
    if not (folder / GRAPH).is_file() or not (folder / "model.bin").is_file():
        raise ExportError(f"export {folder}: {GRAPH} or model.bin is missing")
